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
    # learning sub-steps: 3 episodes x (10 s - 3 s paused) x 100 steps x 10 sub-steps
    assert s["rehearsal_weight_updates"] == 3 * 700 * 10
    assert s["weight_updates_live"] == 1000 * 10  # taught at every step until the cut
    assert s["weight_updates"] == s["rehearsal_weight_updates"] + s["weight_updates_live"]
    assert s["synapse_updates"] == s["weight_updates"] * s["N"] * s["n_basis"]
    # network.eta = 0 stops the live run's learning only: the rehearsal still learned
    s0 = rehearsed_eta0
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
