"""The engine: wiring (:mod:`~neuroedge.sim.assembly`), the closed loop, teaching, metrics and
results. Studies, peers and benchmarks build their runs through :func:`assemble` and
:func:`run`. The names below are imported on first use: importing one module of the engine
(e.g. :mod:`neuroedge.sim.monitor`) does not import all of it."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

#: each public name and the module it lives in
_PUBLIC = {"System": "neuroedge.sim.assembly", "assemble": "neuroedge.sim.assembly",
           "RunResult": "neuroedge.sim.result", "write_result": "neuroedge.sim.result",
           "run": "neuroedge.sim.runner"}
__all__ = ["RunResult", "System", "assemble", "run", "write_result"]

if TYPE_CHECKING:
    from neuroedge.sim.assembly import System, assemble  # noqa: F401
    from neuroedge.sim.result import RunResult, write_result  # noqa: F401
    from neuroedge.sim.runner import run  # noqa: F401


def __getattr__(name: str):
    """A public name, imported from its module the first time it is looked up (PEP 562)."""
    module = _PUBLIC.get(name)
    if module is None:  # a submodule not imported yet (``neuroedge.sim.loop``), or nothing
        try:
            return importlib.import_module(f"neuroedge.sim.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"neuroedge.sim.{name}":
                raise
        raise AttributeError(f"module 'neuroedge.sim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_PUBLIC})
