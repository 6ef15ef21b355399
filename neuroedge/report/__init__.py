"""Reports: datasets in, figures and reports out. Imports the engine's results, never a study."""

from __future__ import annotations

from pathlib import Path

from neuroedge.report.figures import run_figures
from neuroedge.sim.result import RunResult, write_result

__all__ = ["run_figures", "write_run"]


def write_run(res: RunResult, out: str | Path) -> Path:
    """Write a run with its figures: ``result.nc``, the figures, then ``summary.json`` last.

    Parameters
    ----------
    res : RunResult
        What :func:`neuroedge.run` returned.
    out : str or Path
        Output folder (created).

    Returns
    -------
    Path
        ``out``.
    """
    return write_result(res, out, extra=lambda ds, where: run_figures(ds, Path(where)))
