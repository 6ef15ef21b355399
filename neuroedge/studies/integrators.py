"""The event-driven integrator against the sub-stepped kernel (front-page section).

:func:`compare` runs one state-basis scenario with the sub-stepped kernel at several sub-steps
and with ``network.integrator = "event"``; the front page's section shows the sub-stepped runs
converging to the event run on ``linear-autonomy`` (a few tenths of a second of compute).
``benchmarks/bench_integrators.py`` runs the same comparison on ``rendezvous-autonomy`` too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neuroedge.sim.runner import run
from neuroedge.studies.frontpage import Section, register


def compare(scenario: str = "linear-autonomy", substeps=(10, 100, 1000)) -> list[dict]:
    """One row per integrator: spikes, errors and the learned weights' distance to the event
    run.

    Parameters
    ----------
    scenario : str
        A built-in scenario with the state basis.
    substeps : sequence of int
        Sub-steps per control step of the sub-stepped runs.

    Returns
    -------
    list of dict
        Rows with ``integrator``, ``h_ms``, ``spikes``, ``spikes_diff_pct``,
        ``normalized_control_error``, ``weights_distance``, ``wall_s`` (the event run last).
    """
    runs = [(f"substep {s}", {"network.substeps": int(s)}) for s in substeps]
    runs.append(("event", {"network.integrator": "event"}))
    for _, ov in (runs[0], runs[-1]):  # each kernel compiled (or loaded) before its run is timed:
        run(scenario, overrides={**ov, "simulation.duration": 0.2})  # a fresh install's first
        # report showed the event kernel's compilation as its wall, 5 s against 0.002 s
    res = {label: run(scenario, overrides=ov) for label, ov in runs}
    ev = res["event"]
    w_ev = ev.dataset["omega_s"].values
    rows = []
    for (label, _), s in zip(runs, (*substeps, None), strict=True):
        r = res[label]
        sp, sp_ev = r.summary["spikes"], ev.summary["spikes"]
        rows.append({
            "integrator": label,
            "h_ms": None if s is None else 1e3 * r.scenario.dt / s,
            "spikes": sp,
            "spikes_diff_pct": 100.0 * (sp - sp_ev) / sp_ev if sp_ev else float("nan"),
            "normalized_control_error": r.summary["normalized_control_error"],
            "weights_distance": float(np.linalg.norm(r.dataset["omega_s"].values - w_ev)
                                      / max(np.linalg.norm(w_ev), 1e-300)),
            "wall_s": r.summary["wall_s"],
        })
    return rows


@register("integrators", order=60)
def integrators_section(out: Path, quick: bool) -> Section:
    """Front-page section: the sub-stepped kernel converging to the event-driven integrator.

    Parameters
    ----------
    out : Path
        The section's folder.
    quick : bool
        Unused (the comparison is quick).

    Returns
    -------
    Section
    """
    from neuroedge.report.integrators_figures import convergence_figure

    rows = compare("linear-autonomy")
    sub = [r for r in rows if r["h_ms"] is not None]
    fig = convergence_figure([r["h_ms"] for r in sub], [r["weights_distance"] for r in sub],
                             [r["spikes_diff_pct"] for r in sub],
                             Path(out) / "integrators_convergence.png")
    table = [{**r, "h_ms": "-" if r["h_ms"] is None else f"{r['h_ms']:g}",
              "spikes_diff_pct": f"{r['spikes_diff_pct']:+.2f}",
              "normalized_control_error": f"{r['normalized_control_error']:.4f}",
              "weights_distance": f"{r['weights_distance']:.2e}",
              "wall_s": f"{r['wall_s']:.3f}"} for r in rows]
    return Section(
        title="Event-driven integrator (network.integrator = \"event\")",
        text=("linear-autonomy (state basis, N = 50, 10 s): the sub-stepped kernel at h = 1, "
              "0.1, 0.01 ms against the event-driven integrator, which is exact between spikes "
              "and fires each spike at its threshold-crossing time. The learned weights and "
              "the spike count converge to the event run as h shrinks; the default (1 ms) is "
              "not converged here. substep stays the default: the event integrator changes the "
              "built-in scenarios' figures and has no form for the seed's rate basis. Walls "
              "are of one run each on a shared machine."),
        columns=["integrator", "h_ms", "spikes", "spikes_diff_pct", "normalized_control_error",
                 "weights_distance", "wall_s"],
        rows=table,
        figures={"distance to the event run against the sub-step": fig},
        command=".venv/bin/python benchmarks/bench_integrators.py",
    )
