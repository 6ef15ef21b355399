"""``neuroedge attack``: the study runs its attacks over a live zenoh pair and says, per attack,
whether the link held; its CLI writes the table as JSON."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("zenoh")

from neuroedge.cli.main import main  # noqa: E402
from neuroedge.studies.attack import _holds  # noqa: E402

pytestmark = pytest.mark.xdist_group("zenoh-attack")
SETS = ["--set", "simulation.duration=1.0", "--set", "link.schedule='teach:0.5'",
        "--set", "network.k_anneal=[0.25, 0.5]"]


def test_attack_cli_runs_the_attacks_and_every_one_holds(tmp_path, monkeypatch):
    monkeypatch.delenv("NEUROEDGE_LINK_KEY", raising=False)  # the command makes one
    assert main(["attack", "linear-autonomy", "--attacks", "forgery,malformed,impersonation",
                 *SETS, "--out", str(tmp_path / "a")]) == 0
    rows = json.loads((tmp_path / "a" / "attack.json").read_text())["rows"]
    assert [r["attack"] for r in rows] == ["none", "forgery", "malformed", "impersonation"]
    base = rows[0]
    assert base["counted"] == {} and base["sent_up"] == base["sent_down"] == 0
    for r in rows[1:]:
        assert r["holds"] and r["all_counted"] and not r["crashed"], r
        assert r["sent_up"] > 0 and r["sent_down"] > 0
        assert r["verdict"] == base["verdict"]
        assert r["error_after_cut"] == base["error_after_cut"]  # lock-step: exactly
        assert r["messages_down"] == base["messages_down"]  # forgeries are not traffic
        assert r["counted_total"] >= r["reached_edge"] + r["reached_cloud"] - 2
    assert set(rows[1]["counted"]) == {"edge:bad_mac", "cloud:bad_mac"}
    assert "edge:malformed" in rows[2]["counted"] and "cloud:malformed" in rows[2]["counted"]


def test_an_unknown_attack_is_a_one_line_error(tmp_path, capsys):
    assert main(["attack", "linear-autonomy", "--attacks", "forgery,telepathy", "--out",
                 str(tmp_path / "a")]) == 2
    assert "unknown attack 'telepathy'" in capsys.readouterr().err


def test_holds_is_false_when_the_attack_changes_the_outcome():
    base = {"attack": "none", "verdict": "ok", "error_after_cut": 0.10, "all_counted": True,
            "crashed": None, "min_clearance_m": 2.0}
    same = dict(base, attack="forgery")
    assert _holds(same, base)
    assert not _holds(dict(same, error_after_cut=0.99), base)
    assert not _holds(dict(same, verdict="degraded"), base)
    assert not _holds(dict(same, all_counted=False), base)
    assert not _holds(dict(same, crashed="struct.error"), base)
    assert not _holds(dict(same, min_clearance_m=-0.5), base)
    assert _holds(dict(same, attack="flood", error_after_cut=0.19), base)  # within 2x
