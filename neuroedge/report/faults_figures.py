"""Figures of a fault grid (``neuroedge faults``): each metric against each fault axis."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neuroedge.io import save_figure

#: metric -> axis label
METRICS = {
    "normalized_control_error_after_cut": "normalized control error after the cut",
    "normalized_control_error": "normalized control error",
    "final_position_error_m": "final position error (m)",
    "min_obstacle_distance_plant": "closest approach to an obstacle (m)",
}
AXES = {"loss": "loss probability", "latency_steps": "latency (control steps)",
        "outage": "outage window", "silence": "fraction of the neurons silenced",
        "burst": "burst loss (share of the time : mean length : loss inside)",
        "duplicate": "duplication probability", "reorder": "reordering probability"}
#: an axis's value in a row that has none (a grid without that axis, or rows written before
#: it existed)
DEFAULTS = {"silence": 0.0, "burst": None, "duplicate": 0.0, "reorder": 0.0}


def _name(v):
    """A window or burst setting as a category (``none``, ``1:2``, ``0.1:20:1``)."""
    return "none" if v is None else ":".join(f"{x:g}" for x in v)


def fault_figures(rows: list[dict], out: str | Path, scenario: str) -> list[Path]:
    """One PNG per (metric, fault axis with several values): median over seeds, min-max band,
    one line per combination of the other axes.

    Parameters
    ----------
    rows : list of dict
        The rows of :func:`neuroedge.studies.faults.faults`.
    out : str or Path
    scenario : str

    Returns
    -------
    list of Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    written = []
    key = {"outage": _name, "burst": _name}
    rows = [{**DEFAULTS, **r} for r in rows]
    for axis, alabel in AXES.items():
        values = sorted({key.get(axis, lambda v: v)(r[axis]) for r in rows},
                        key=lambda v: (isinstance(v, str), v))
        if len(values) < 2:
            continue
        others = [a for a in AXES if a != axis]
        for metric, mlabel in METRICS.items():
            if not any(metric in r for r in rows):
                continue
            fig, ax = plt.subplots(figsize=(5.5, 3.6))
            groups = sorted({tuple(key.get(a, lambda v: v)(r[a]) for a in others)
                             for r in rows}, key=str)
            for g in groups:
                xs, med, lo, hi = [], [], [], []
                for i, v in enumerate(values):
                    vals = [r[metric] for r in rows if metric in r
                            and key.get(axis, lambda v: v)(r[axis]) == v
                            and tuple(key.get(a, lambda v: v)(r[a]) for a in others) == g]
                    if vals:
                        xs.append(i if isinstance(v, str) else v)
                        med.append(np.median(vals))
                        lo.append(np.min(vals))
                        hi.append(np.max(vals))
                lab = ", ".join(f"{a}={v}" for a, v in zip(others, g, strict=True))
                ax.plot(xs, med, "o-", label=lab)
                ax.fill_between(xs, lo, hi, alpha=0.2)
            if isinstance(values[0], str):
                ax.set_xticks(range(len(values)), values)
            ax.set_xlabel(alabel)
            ax.set_ylabel(mlabel)
            n_seeds = len({r["seed"] for r in rows})
            ax.set_title(f"{scenario}: median and range over {n_seeds} seeds", fontsize=9)
            if len(groups) > 1:
                ax.legend(fontsize=7)
            fig.tight_layout()
            p = out / f"faults_{metric}_vs_{axis}.png"
            written.append(save_figure(fig, p, dpi=110, tight=False))  # PNG and SVG
    return written
