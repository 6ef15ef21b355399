"""The look shared by the report's figures: the non-interactive backend, the line styles of
the cloud and of the plant under the edge, the size of legends, and how a figure is saved.

A figure module starts with ``from neuroedge.report.style import plt`` (matplotlib with the
Agg backend, chosen before pyplot is imported) and saves with :func:`save`.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no window: before pyplot is imported
import matplotlib.pyplot as plt  # noqa: E402

from neuroedge.io import save_figure  # noqa: E402
from neuroedge.report.axes import LEGEND_OUT, honest_ylim  # noqa: E402

__all__ = ["CLOUD", "DPI", "EDGE", "LEGEND", "LEGEND_OUT", "UNTAUGHT", "figure", "honest_ylim",
           "plt", "save"]

#: the cloud's reference (its states, its u)
CLOUD = dict(color="tab:blue", lw=1.6, label="cloud")
#: the plant under the edge network's u_hat
EDGE = dict(color="tab:red", lw=1.2, ls="--", label="plant (SNN)")
#: the shading of the steps the edge ran on its own
UNTAUGHT = dict(color="0.9", lw=0, zorder=0)
#: legends
LEGEND = dict(fontsize=8, loc="best")
#: resolution of every PNG
DPI = 120


def figure(*args, **kwargs):
    """``plt.subplots(*args, **kwargs)`` laid out by matplotlib's constrained layout, so that
    :func:`save` needs no second drawing pass to fit the labels.

    Parameters
    ----------
    *args, **kwargs
        As for ``matplotlib.pyplot.subplots``.

    Returns
    -------
    tuple
        The figure and its axes.
    """
    kwargs.setdefault("layout", "constrained")
    return plt.subplots(*args, **kwargs)


def save(fig, path: str | Path) -> Path:
    """Save ``fig`` as a PNG, with an SVG beside it, atomically
    (:func:`neuroedge.io.save_figure`) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path

    Returns
    -------
    Path
    """
    return save_figure(fig, path, dpi=DPI, tight=False)

