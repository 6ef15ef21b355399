"""The engine: wiring (:mod:`~neuroedge.sim.assembly`), the closed loop, teaching, metrics and
results. Studies, peers and benchmarks build their runs through :func:`assemble` and
:func:`run`."""

from neuroedge.sim.assembly import System, assemble
from neuroedge.sim.result import RunResult, write_result
from neuroedge.sim.runner import run

__all__ = ["RunResult", "System", "assemble", "run", "write_result"]
