"""Verdicts that say why: a handful of quick runs, each with its verdict and every reason for it
(a front-page section, computed live in a few seconds).

Each case is one :func:`neuroedge.sim.run` of a built-in scenario with a few keys changed, the
call ``neuroedge run SCENARIO --set KEY=VALUE ...`` makes. The cases are chosen to meet each rule
of the verdict once (:func:`neuroedge.sim.verdict.judge`, its rules in ``docs/verdicts.md``);
the verdicts are whatever the runs give.
"""

from __future__ import annotations

from pathlib import Path

from neuroedge.config.scenario import toml_value
from neuroedge.studies.frontpage import Section, register

__all__ = ["CASES", "verdict_cases"]

#: a plant the input hardly moves (fast, stable, small B): its path is the cloud's whatever the
#: edge does
_DEAF = {"plant.A": [[-2.0, 0.0], [0.0, -3.0]], "plant.B": [[0.01], [0.01]],
         "plant.x0": [1.0, 1.0], "simulation.duration": 2.0}

#: ``(what, scenario, overrides)``
CASES = [
    ("taught 3 s, then on its own", "linear-autonomy", {}),
    ("the seed's schedule on the workbench", "linear", {}),
    ("never taught, on a plant the input hardly moves", "linear",
     {**_DEAF, "link.schedule": "cut:0", "safety.monitor": False}),
    ("the same plant, taught at every step", "linear", {**_DEAF, "link.schedule": "always"}),
    ("a teacher beyond the link's bound (x0 = [2000, 1000])", "linear",
     {"link.schedule": "always", "plant.x0": [2000.0, 1000.0], "simulation.duration": 1.0}),
    ("an unstable plant, never taught, monitor off", "linear",
     {"plant.A": [[0.5, 1.0], [0.0, 0.5]], "link.schedule": "cut:0", "safety.monitor": False}),
    ("half the link's messages lost, 3 s of teaching", "linear-autonomy",
     {"link.loss": 0.5, "network.seed": 2}),
]


def _command(scenario: str, overrides: dict) -> str:
    sets = " ".join(f"--set '{k}={toml_value(v)}'" for k, v in overrides.items())
    return f"neuroedge run {scenario} {sets}".strip()


def verdict_cases() -> list[dict]:
    """Run every case of :data:`CASES`.

    Returns
    -------
    list of dict
        ``case``, ``command``, ``verdict`` and ``reasons`` (joined by "; "; "-" for none).
    """
    from neuroedge.sim import run

    rows = []
    for what, scenario, overrides in CASES:
        s = run(scenario, overrides=overrides, compare_free=False).summary
        rows.append({"case": what, "command": _command(scenario, overrides),
                     "verdict": s["verdict"],
                     "reasons": "; ".join(s["verdict_reasons"]) or "-"})
    return rows


@register("verdicts", order=15)
def verdicts_section(out: Path, quick: bool) -> Section:
    """The front page's verdict table.

    Parameters
    ----------
    out : Path
        The section's folder (unused: no file is written).
    quick : bool
        Unused: the section is quick either way.

    Returns
    -------
    Section
    """
    rows = verdict_cases()
    bad = sum(r["verdict"] != "ok" for r in rows)
    return Section(
        title="Verdicts that say why",
        text=(f"{len(rows)} short runs, {bad} of them not ok; every verdict but ok lists its "
              "reasons with their numbers (summary.json's verdict_reasons, printed under the "
              "verdict). Meeting the deviation target is not enough: after a cut the edge must "
              "keep the plant closer to the cloud's path than no input at all would, while taught "
              "its output must be closer to the cloud's u than no output, and a "
              "link that refused the teacher's values, lost the teacher or ended lost makes a "
              "run degraded too."),
        columns=["case", "verdict", "reasons", "command"],
        rows=rows,
        command="python -c 'from neuroedge.studies.verdicts import verdict_cases; "
                "print(verdict_cases())'")
