"""Axis ranges and legends that do not mislead, without importing pyplot (a figure module that
imports pyplot only when it draws can use them)."""

from __future__ import annotations

__all__ = ["LEGEND_OUT", "honest_ylim"]


#: a legend beside the axes, on the right, where it cannot cover data
LEGEND_OUT = dict(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def honest_ylim(ax, values, min_span: float = 0.1) -> None:
    """Widen a linear y-axis whose data vary by less than ``min_span`` of their magnitude to
    include 0, so that a 0.1 % wobble is not drawn as a trend across the whole axis.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    values : array_like
        Everything drawn on ``ax`` (non-finite values are ignored).
    min_span : float
        The smallest (max - min) / max |value| drawn at full height.
    """
    import numpy as np

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0 or ax.get_yscale() != "linear":
        return
    lo, hi = float(v.min()), float(v.max())
    mag = max(abs(lo), abs(hi))
    if mag == 0 or (hi - lo) >= min_span * mag:
        return
    if lo >= 0:  # headroom for the labels a figure puts along the top
        ax.set_ylim(0, hi * 1.15)
    elif hi <= 0:
        ax.set_ylim(lo * 1.15, 0)
