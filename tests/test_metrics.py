"""Honest accounting (issue 11): the rehearsal is counted in the weight updates, the link duty
cycle and every energy model; ``--no-plasticity`` means no learning anywhere."""

from __future__ import annotations

import json

import pytest

import neuroedge as ne
from neuroedge.cli.main import main
from neuroedge.energy import EnergyModel

#: a short rehearsed rendezvous: 3 episodes of 10 s, a 20 s live run cut at 10 s
SHORT_REHEARSAL = {"teaching.episodes": 3, "teaching.episode_duration": 10.0,
                   "simulation.duration": 20.0, "link.schedule": "teach:10.0",
                   "network.k_anneal": [5.0, 10.0]}


@pytest.fixture(scope="module")
def rehearsed():
    return ne.run("rendezvous-autonomy", overrides=SHORT_REHEARSAL).summary


@pytest.fixture(scope="module")
def rehearsed_eta0():
    return ne.run("rendezvous-autonomy",
                  overrides={**SHORT_REHEARSAL, "network.eta": 0.0}).summary


def test_weight_updates_count_the_rehearsal(rehearsed, rehearsed_eta0):
    s = rehearsed
    # learning sub-steps, by hand: the rehearsal's 3 episodes x (10 s - 3 s paused) x 100 steps
    # x 10 sub-steps, and the live run's 1,000 taught steps x 10 sub-steps
    assert s["weight_updates"] == 3 * 700 * 10 + 1000 * 10
    assert s["rehearsal_weight_updates"] == 3 * 700 * 10
    assert s["weight_updates_live"] == 1000 * 10  # taught at every step until the cut
    assert s["weight_updates"] == s["rehearsal_weight_updates"] + s["weight_updates_live"]
    assert s["synapse_updates"] == s["weight_updates"] * s["N"] * s["n_basis"]
    # network.eta = 0 stops the live run's learning only: the rehearsal still learned
    s0 = rehearsed_eta0
    assert s0["weight_updates"] == 3 * 700 * 10  # not 0: the rehearsal learned
    assert s0["weight_updates_live"] == 0
    assert s0["weight_updates"] == s0["rehearsal_weight_updates"] == 3 * 700 * 10


def test_duty_cycle_total_covers_the_rehearsal(rehearsed):
    s = rehearsed
    n, nr = s["steps"], s["rehearsal_steps"]
    assert nr == 3 * 1000
    assert s["link_duty_cycle_live"] == s["link_duty_cycle"] == pytest.approx(0.5)
    # one timeline: every rehearsal step runs on the cloud's streamed samples
    assert s["link_duty_cycle_total"] == pytest.approx((0.5 * n + nr) / (n + nr))


def test_every_energy_model_with_and_without_the_rehearsal(rehearsed):
    s, em = rehearsed, EnergyModel()
    # the totals hold the rehearsal: its synaptic updates, counted by hand (3 episodes x 700
    # steps x 10 sub-steps, each updating N x Nb weights), are in the Loihi op-level energy,
    # and its spikes in the spike energy
    reh_syn_updates = 3 * 700 * 10 * s["N"] * s["n_basis"]
    assert s["energy_loihi_ops_pJ"] > reh_syn_updates * em.loihi_syn_update
    assert s["energy_pJ"] == pytest.approx(em.pJ_per_spike * s["spikes"])
    assert s["spikes"] > s["rehearsal_spikes"] > 0
    for k in ("energy_pJ", "energy_loihi_ops_pJ", "energy_conventional_pJ",
              "loihi_synaptic_updates", "conventional_macs"):
        assert s[k] == pytest.approx(s[f"{k}_live"] + s[f"{k}_rehearsal"], rel=1e-12)
        assert s[f"{k}_rehearsal"] > 0
    assert s["energy_pJ_rehearsal"] == pytest.approx(em.pJ_per_spike * s["rehearsal_spikes"])
    assert s["energy_pJ"] == pytest.approx(em.pJ_per_spike * s["spikes"])
    # the rehearsal's synaptic updates, counted by hand, are in the Loihi total
    reh_updates = s["rehearsal_weight_updates"] * s["N"] * s["n_basis"]
    assert s["loihi_synaptic_updates_rehearsal"] == reh_updates
    assert s["energy_loihi_ops_pJ"] >= (s["weight_updates"] * s["N"] * s["n_basis"]
                                        * em.loihi_syn_update)


def test_no_rehearsal_no_split():
    s = ne.run("linear", overrides={"simulation.duration": 1.0}).summary
    assert s["link_duty_cycle_total"] == s["link_duty_cycle_live"] == s["link_duty_cycle"]
    assert s["weight_updates"] == s["weight_updates_live"]
    assert "energy_loihi_ops_pJ_rehearsal" not in s


def test_cli_no_plasticity_learns_nowhere(tmp_path, capsys):
    out = tmp_path / "r"
    ov = [a for k, v in SHORT_REHEARSAL.items()
          for a in ("--set", f"{k}={json.dumps(v)}")]
    rc = main(["run", "rendezvous-autonomy", *ov, "--no-plasticity", "--no-figures",
               "--out", str(out)])
    assert rc in (0, 3)
    s = json.loads((out / "summary.json").read_text())
    assert s["weight_updates"] == 0 and s["rehearsal_weight_updates"] == 0
    assert s["eta"] == 0 and s["rehearsal_eta"] == 0
    text = capsys.readouterr().out
    assert "rehearsal included" in text and "causal" in text


def test_cli_summary_shows_both_errors(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "linear", "--set", "simulation.duration=1.0", "--no-figures",
                 "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    text = capsys.readouterr().out
    for key, label in (("normalized_control_error", "(end of step)"),
                       ("normalized_control_error_applied", "(causal)")):
        line = next(ln for ln in text.splitlines() if label in ln)
        assert f"{s[key]:.4f}" in line, line


#: README tables that still show one error (a ratchet: the test fails when one gains the causal
#: column, until it leaves this set): none left since the peers table of `make bench` has both
README_TABLES_WITHOUT_CAUSAL: set[str] = set()


def test_readme_tables_show_both_errors():
    """Every results table (README and the docs' results pages) with a column of the control
    error has the causal one beside it."""
    from pathlib import Path

    root = Path(__file__).parents[1]
    readme = "\n".join(p.read_text() for p in [root / "README.md",
                                                *sorted((root / "docs").glob("results-*.md"))])
    words = ("norm. error", "control error", "normalized error", "error after cut")
    headers = [ln for ln in readme.splitlines()
               if ln.startswith("| ") and any(w in ln.lower() for w in words)]
    assert len(headers) >= 3
    without = {h.split("|")[1].strip() for h in headers if "causal" not in h.lower()}
    assert without == README_TABLES_WITHOUT_CAUSAL


def test_cli_eta_help_says_what_it_does(capsys):
    try:
        main(["run", "--help"])
    except SystemExit:
        pass
    text = " ".join(capsys.readouterr().out.split())
    assert "--no-plasticity" in text and "teaching.rehearsal_eta" in text


def test_autonomy_table_says_when_the_nengo_rows_are_absent(monkeypatch):
    from neuroedge.peers import nengo_pes
    from neuroedge.studies import autonomy

    monkeypatch.setattr(nengo_pes, "available", lambda: False)
    records, _ = autonomy.compare("linear", 3.0, designs=("live",), seeds=[0], nengo=True)
    rows = autonomy.table(records)
    nengo = [r for r in rows if r["controller"] == "nengo-pes"]
    assert len(nengo) == 1 and "not installed" in nengo[0]["design"]
    assert nengo[0]["seeds"] == 0
    others = [r for r in rows if r["controller"] != "nengo-pes"]
    assert others and all(r["seeds"] == 1 for r in others)
    # both errors after the cut in every row; the cloud-only plant holds what it outputs
    for r in others:
        for k in ("normalized_control_error_after_cut",
                  "normalized_control_error_applied_after_cut"):
            assert r[f"{k}_median"] == r[f"{k}_median"]  # not nan
    cloud = next(r for r in records if r["controller"] == "cloud-only")
    assert cloud["normalized_control_error_applied_after_cut"] == \
        cloud["normalized_control_error_after_cut"]


def test_cut_metrics_causal_error_by_hand():
    import numpy as np

    from neuroedge.sim.metrics import cut_metrics

    # 4 steps of a 1-input plant, cut at step 2: only steps 2 and 3 count after the cut
    u = np.array([[100.0], [-50.0], [3.0], [4.0]])  # |u[2:]| = 5
    u_hat = np.array([[0.0], [0.0], [3.0], [3.5]])  # end of step: |(0, 0.5)| / 5 = 0.1
    u_applied = np.array([[9.0], [9.0], [3.0], [1.0]])  # held: |(0, 3)| / 5 = 0.6
    x = np.zeros((5, 2))
    s = cut_metrics(x, x, u, u_hat, 2, u_applied=u_applied)
    assert s["normalized_control_error_after_cut"] == pytest.approx(0.1, rel=1e-12)
    assert s["normalized_control_error_applied_after_cut"] == pytest.approx(0.6, rel=1e-12)
    # without a held u (no sub-steps: cloud-only, Nengo) the output is what the plant held
    s = cut_metrics(x, x, u, u_hat, 2)
    assert s["normalized_control_error_applied_after_cut"] == pytest.approx(0.1, rel=1e-12)
    # no cut, no after-cut keys
    assert "normalized_control_error_applied_after_cut" not in cut_metrics(x, x, u, u_hat, 4)


def test_run_reports_the_causal_error_after_the_cut():
    import numpy as np

    res = ne.run("linear-autonomy", overrides={"simulation.duration": 1.0,
                                                "link.schedule": "teach:0.5"})
    s, ds = res.summary, res.dataset
    cut = int(round(0.5 / s["dt"]))
    u, u_applied = ds.u.values[cut:], ds.u_applied.values[cut:]
    assert s["normalized_control_error_applied_after_cut"] == pytest.approx(
        np.linalg.norm(u - u_applied) / np.linalg.norm(u), rel=1e-9)
    # after the cut no feedback pulls u_hat toward u within a step, so the two errors nearly
    # agree; they still differ, so the check above tells u_applied from u_hat
    assert s["normalized_control_error_applied_after_cut"] != pytest.approx(
        s["normalized_control_error_after_cut"], rel=1e-6)
