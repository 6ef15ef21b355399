"""neuroedge: neuromorphic cloud-edge control.

A cloud controller teaches a spiking edge network (an efficient balanced network with the
local plasticity rule of Alemi et al. 2018) that sits on the plant; the network learns online,
then controls the plant on its own and calls the cloud only when its error crosses a threshold.

The public names below are imported on first use (``neuroedge.run`` imports the engine, and
numba with it, the first time it is looked up): ``import neuroedge`` itself is quick.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

#: each public name and the module it lives in
_PUBLIC = {
    "Scenario": "neuroedge.config", "builtin_names": "neuroedge.config",
    "load_scenario": "neuroedge.config",
    "LQRController": "neuroedge.control", "lqr": "neuroedge.control",
    "NeuroedgeError": "neuroedge.errors",
    "InProcessLink": "neuroedge.link", "LinkFaults": "neuroedge.link",
    "Schedule": "neuroedge.link",
    "LTIPlant": "neuroedge.plants",
    "RunResult": "neuroedge.sim", "System": "neuroedge.sim", "assemble": "neuroedge.sim",
    "run": "neuroedge.sim",
    "EdgeNetwork": "neuroedge.snn", "NetworkParams": "neuroedge.snn",
    "sweep": "neuroedge.studies.sweep",
}
__all__ = sorted(_PUBLIC, key=str.lower)

if TYPE_CHECKING:  # what linters and IDEs see; nothing is imported at run time
    from neuroedge.config import Scenario, builtin_names, load_scenario  # noqa: F401
    from neuroedge.control import LQRController, lqr  # noqa: F401
    from neuroedge.errors import NeuroedgeError  # noqa: F401
    from neuroedge.link import InProcessLink, LinkFaults, Schedule  # noqa: F401
    from neuroedge.plants import LTIPlant  # noqa: F401
    from neuroedge.sim import RunResult, System, assemble, run  # noqa: F401
    from neuroedge.snn import EdgeNetwork, NetworkParams  # noqa: F401
    from neuroedge.studies.sweep import sweep  # noqa: F401


def __getattr__(name: str):
    """A public name, imported from its module the first time it is looked up (PEP 562)."""
    module = _PUBLIC.get(name)
    if module is None:  # a submodule not imported yet (``neuroedge.sim``), or nothing
        try:
            return importlib.import_module(f"neuroedge.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"neuroedge.{name}":
                raise
        raise AttributeError(f"module 'neuroedge' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # looked up once
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_PUBLIC})
