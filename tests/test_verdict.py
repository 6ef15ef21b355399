"""Verdicts a control engineer can trust: exit codes, units, references, bounded errors.

Purpose-built plants through the public API (``ne.run`` with a plant, a cloud model and a
controller of our own): no false ``ok``, no false ``diverged``, and every verdict's reason
names its cause.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from neuroedge.cli.main import main
from neuroedge.errors import NeuroedgeError
from neuroedge.sim import verdict as vd

DOCS = Path(__file__).parents[1] / "docs"


# -- the exit codes --------------------------------------------------------------------------

def test_the_docs_page_is_generated_from_the_code():
    assert (DOCS / "verdicts.md").read_text() == vd.verdicts_markdown(), (
        "regenerate docs/verdicts.md (neuroedge.sim.verdict.verdicts_markdown)")


def test_the_page_s_table_holds_every_code_of_the_code():
    text = (DOCS / "verdicts.md").read_text()
    for v, code in vd.EXIT_CODES.items():
        assert f"| {code} | {v} |" in text
    codes = [*vd.EXIT_CODES.values(), vd.EXIT_BAD_INPUT, vd.EXIT_INTERRUPTED]
    assert len(set(codes)) == len(codes)  # distinct
    assert set(vd.EXIT_CODES) == set(vd.SEVERITY)


@pytest.mark.parametrize("verdicts, fail_on, code", [
    (["ok"], "", 0),
    (["degraded", "not-ready", "ok"], "", 0),
    (["degraded"], "degraded", 6),
    (["not-ready", "degraded"], "not-ready", 5),
    (["not-ready", "degraded"], "degraded,not-ready", 5),  # the most severe first
    (["ok", "keepout-entered", "degraded"], "", 4),
    (["keepout-entered", "diverged"], "", 3),
    (["error", "ok"], "", 0),  # a run that raised is not a verdict
])
def test_the_exit_code_is_that_of_the_worst_failing_verdict(verdicts, fail_on, code):
    assert vd.exit_code(verdicts, vd.parse_fail_on(fail_on)) == code


def test_a_bad_fail_on_is_one_line_error_before_anything_runs(tmp_path, capsys):
    with pytest.raises(NeuroedgeError, match="--fail-on takes degraded, not-ready"):
        vd.parse_fail_on("degraded,diverged")
    rc = main(["run", "linear", "--fail-on", "bogus", "--no-figures", "--out",
               str(tmp_path / "x")])
    assert rc == 2 and not (tmp_path / "x").exists()
    assert "--fail-on takes" in capsys.readouterr().err


def test_a_run_into_the_keepout_zone_exits_4_after_writing(tmp_path):
    """The moving obstacle with the link out from 20 s to 40 s and the edge shield off: the
    plant enters the sphere (it exited 0)."""
    out = tmp_path / "k"
    rc = main(["run", "rendezvous-moving", "--set", "link.outages=[[20,40]]", "--set",
               "simulation.duration=60", "--set", "shield.enabled=false", "--no-figures",
               "--out", str(out)])
    s = json.loads((out / "summary.json").read_text())
    assert s["verdict"] == "keepout-entered" and rc == vd.EXIT_KEEPOUT == 4
    assert s["min_obstacle_clearance_plant"] < 0
    assert s["verdict_reasons"][0].startswith("keepout-entered")


def test_degraded_exits_0_unless_asked(tmp_path):
    args = ["run", "linear", "--set", "simulation.duration=2", "--no-figures"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["verdict"] == "degraded"
    assert main([*args, "--out", str(tmp_path / "b"), "--fail-on", "degraded"]) == 6
