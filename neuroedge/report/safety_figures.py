"""Figures of the edge shield: clearance to the keep-out sphere over time."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from neuroedge.io import save_figure  # noqa: E402


def clearance_figure(traces: dict, path: Path) -> Path:
    """Clearance (distance to the centre minus the keep-out radius) against time.

    Parameters
    ----------
    traces : dict
        ``panel title -> {label: (t, clearance)}``; one panel per entry.
    path : Path
        Where the PNG goes.

    Returns
    -------
    Path
    """
    fig, axes = plt.subplots(1, len(traces), figsize=(5.2 * len(traces), 3.4), squeeze=False)
    for ax, (title, lines) in zip(axes[0], traces.items(), strict=True):
        low = -1.0
        for label, (t, c) in lines.items():
            ax.plot(t, c, lw=1.3, label=label)
            low = min(low, float(c.min()) - 1.0)
        ax.axhline(0.0, color="k", lw=1)
        ax.axhspan(low, 0.0, color="tab:red", alpha=0.12, lw=0)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylim(low, 20.0)
        ax.set_ylabel("clearance to the keep-out sphere (m)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, Path(path))
