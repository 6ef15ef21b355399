"""The autonomy comparison's figure: u against each controller's output, and the deviation."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from neuroedge.io import save_figure  # noqa: E402


def figure(examples: dict, cut: float, path: Path) -> Path:
    """u against u_hat and the plant's path against the cloud's, the cut marked (seed 0).

    Parameters
    ----------
    examples : dict
        ``controller -> trajectories`` of the first seed
        (:func:`neuroedge.studies.autonomy.compare`).
    cut : float
        Time of the cut (s).
    path : Path
        The PNG to write.

    Returns
    -------
    Path
    """
    names = list(examples)
    fig, axes = plt.subplots(len(names), 2, figsize=(11, 2.3 * len(names) + 0.6),
                             squeeze=False)
    for row, name in enumerate(names):
        e = examples[name]
        t = e["t"]
        ax = axes[row, 0]
        ax.plot(t, e["u"][:, 0], color="tab:blue", lw=1.4, label="u (cloud)")
        ax.plot(t, e["u_hat"][:, 0], color="tab:red", lw=1, ls="--", label="u_hat")
        ax.axvline(cut, color="k", ls=":", lw=1)
        ax.set_ylabel(name, fontsize=8)
        ax2 = axes[row, 1]
        dev = np.linalg.norm(e["x"] - e["x_ref"], axis=1)
        ax2.semilogy(t, np.maximum(dev, 1e-6), color="k", lw=1)
        ax2.axvline(cut, color="k", ls=":", lw=1)
        ax2.set_ylabel("|x - x_cloud|", fontsize=8)
    axes[0, 0].legend(fontsize=7)
    axes[0, 0].set_title("first control input: cloud u against the controller's (cut dotted)")
    axes[0, 1].set_title("plant's deviation from the cloud's path")
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 1].set_xlabel("time (s)")
    return save_figure(fig, Path(path))
