"""The spiking edge learner: EBN of LIF neurons with local plasticity (seed eq. 1-10)."""

from neuroedge.snn.network import EdgeNetwork, NetworkParams

__all__ = ["EdgeNetwork", "NetworkParams"]
