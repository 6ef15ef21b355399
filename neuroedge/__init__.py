"""neuroedge: neuromorphic cloud-edge control.

A cloud controller teaches a spiking edge network (an efficient balanced network with the
local plasticity rule of Alemi et al. 2018) that sits on the plant; the network learns online,
then controls the plant on its own and calls the cloud only when its error crosses a threshold.
"""

from neuroedge.control import LQRController, lqr
from neuroedge.errors import NeuroedgeError
from neuroedge.experiments import RunResult, Scenario, builtin_names, load_scenario, run
from neuroedge.experiments.sweep import sweep
from neuroedge.link import InProcessLink, LinkFaults, Schedule
from neuroedge.plants import LTIPlant
from neuroedge.snn import EdgeNetwork, NetworkParams

__version__ = "0.1.0"
__all__ = [
    "EdgeNetwork", "InProcessLink", "LQRController", "LTIPlant", "LinkFaults", "NetworkParams",
    "NeuroedgeError", "RunResult", "Scenario", "Schedule", "builtin_names", "load_scenario",
    "lqr", "run", "sweep",
]
