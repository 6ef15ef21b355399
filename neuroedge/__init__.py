"""neuroedge: neuromorphic cloud-edge control.

A cloud controller teaches a spiking edge network (an efficient balanced network with the
local plasticity rule of Alemi et al. 2018) that sits on the plant; the network learns online,
then controls the plant on its own and calls the cloud only when its error crosses a threshold.
"""

from neuroedge.config import Scenario, builtin_names, load_scenario
from neuroedge.control import LQRController, lqr
from neuroedge.errors import NeuroedgeError
from neuroedge.link import InProcessLink, LinkFaults, Schedule
from neuroedge.plants import LTIPlant
from neuroedge.sim import RunResult, System, assemble, run
from neuroedge.snn import EdgeNetwork, NetworkParams
from neuroedge.studies.sweep import sweep

__version__ = "0.1.0"
__all__ = [
    "EdgeNetwork", "InProcessLink", "LQRController", "LTIPlant", "LinkFaults", "NetworkParams",
    "NeuroedgeError", "RunResult", "Scenario", "Schedule", "System", "assemble", "builtin_names",
    "load_scenario", "lqr", "run", "sweep",
]
