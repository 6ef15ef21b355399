"""Peer baselines: other people's spiking controllers, run on neuroedge's scenarios.

* :mod:`neuroedge.peers.nengo_pes`: Nengo's PES-learned controller, an
  ensemble of LIF neurons encoding the plant's scaled state whose decoders are learned online
  from the cloud's teacher ``u``. Needs ``nengo`` (``pip install 'neuroedge[peers]'``).

Nothing here is imported by the rest of the package; importing this module does not import
nengo.
"""

from neuroedge.peers.nengo_pes import available, run_pes

__all__ = ["available", "run_pes"]
