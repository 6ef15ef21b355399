"""The plant zoo's figure: how far each plant's edge strays once it is on its own."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from neuroedge.io import save_figure  # noqa: E402

COLORS = {"ok": "tab:green", "degraded": "tab:orange", "not-ready": "tab:gray",
          "diverged": "tab:red"}


def fig_zoo(rows: list[dict], path: Path, target: float = 0.05) -> Path:
    """Worst deviation from the cloud after the handover, per zoo plant (log scale), coloured
    by the verdict most seeds got, with the ``ok`` target.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`neuroedge.studies.zoo.zoo_table`.
    path : Path
        PNG to write.
    target : float
        The verdict's target (fraction of ``|x0|``), drawn as a line.

    Returns
    -------
    Path
    """
    fig, ax = plt.subplots(figsize=(7, 3.2))
    names = [r["plant"] for r in rows]
    vals = [max(r["deviation_rel_after_handover_max"] or 1e-4, 1e-4) for r in rows]
    cols = [COLORS.get(max(r["verdicts"], key=r["verdicts"].get), "k") for r in rows]
    ax.bar(names, vals, color=cols)
    ax.axhline(target, color="k", ls="--", lw=1, label=f"target {target:.0%} of |x0|")
    for i, r in enumerate(rows):
        ax.text(i, vals[i] * 1.15, ", ".join(f"{k} {v}/{r['seeds']}"
                                             for k, v in r["verdicts"].items()),
                ha="center", fontsize=7)
    ax.set_yscale("log")
    ax.set_ylim(top=max(vals + [target]) * 4)  # room for the labels above the tallest bar
    ax.set_ylabel("max deviation after handover / |x0|\n(worst seed)")
    ax.set_title("the auto scenario on plants nobody tuned it for")
    ax.legend(loc="upper right", fontsize=8)
    return save_figure(fig, path)
