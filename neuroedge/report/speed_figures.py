"""Figure of the speed section (:mod:`neuroedge.studies.speed`), from plain numbers."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from neuroedge.io import save_figure  # noqa: E402


def growth_figure(growth: dict, path: Path) -> Path:
    """CPU time per control step against N, one line per case, with slope-1 and slope-2
    guides through the largest N.

    Parameters
    ----------
    growth : dict
        As :func:`neuroedge.studies.speed.growth` returns it.
    path : Path
        Where to write the PNG.

    Returns
    -------
    Path
        ``path``.
    """
    fig, ax = plt.subplots(figsize=(5.6, 3.8))
    top = 0.0
    for label, rows in growth["N"].items():
        Ns = np.array([r["N"] for r in rows], float)
        us = np.array([r["s_per_step"] for r in rows]) * 1e6
        top = max(top, us[-1])
        ax.loglog(Ns, us, "o-", label=f"{label} (slope {growth['slopes'][label]:.2f})")
    ax.loglog(Ns, top * Ns / Ns[-1], "k:", lw=1, label="slope 1: O(m (N + Nb)), expected")
    ax.loglog(Ns, top * (Ns / Ns[-1]) ** 2, "k--", lw=1, label="slope 2: dense N x Nb weights")
    ax.set_xlabel("N (= Nb)")
    ax.set_ylabel("CPU time per control step (us)")
    ax.legend(fontsize=7)
    return save_figure(fig, path)
