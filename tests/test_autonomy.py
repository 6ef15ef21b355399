"""Edge autonomy: teaching designs, the cut, the comparison command."""

import json

import numpy as np
import pytest

import neuroedge as ne
from neuroedge.cli.main import main
from neuroedge.link.messages import Kind
from neuroedge.studies import autonomy as au

SHORT = {"simulation.duration": 4.0}


def test_the_network_never_reads_the_controller_gain_or_model():
    """An opaque controller (a closure: no K, A or B to read) gives the same edge behaviour as
    an LQR object (K, A, B there for anyone to read) with the same u. Both are called step by
    step (a plain LQRController takes the cloud's faster paths, whose u may be a few ulp
    apart)."""

    class Readable(ne.LQRController):
        def __call__(self, x, t=0.0):
            return -self.K @ x

    lqr = Readable([[0, 1], [-2, 0]], [[0], [1]], np.eye(2), np.eye(1))
    K = lqr.K.copy()

    def opaque(x, t):
        return -(K @ x)

    a = ne.run("linear-autonomy", controller=lqr, overrides=SHORT)
    b = ne.run("linear-autonomy", controller=opaque, overrides=SHORT)
    np.testing.assert_allclose(a.records.u_hat, b.records.u_hat, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a.records.spikes, b.records.spikes)


def test_rehearsal_episodes_are_messages_and_the_cut_stops_all_traffic():
    ov = {**SHORT, "teaching.design": "rehearsal", "teaching.episodes": 3,
          "teaching.episode_duration": 5.0, "teaching.sample_hz": 2.0,
          "link.schedule": "teach:2.0", "network.k_anneal": [1.0, 2.0]}
    links = []

    def make_link(c, f, seed):
        links.append(ne.link.InProcessLink(c, f, seed=seed))
        return links[-1]

    res = ne.run("linear-autonomy", overrides=ov, link=make_link)
    s = res.summary
    assert s["rehearsal_messages"] == 3 * 11  # 0..5 s at 2 Hz, both ends
    assert s["rehearsal_samples_delivered"] == 33 and s["rehearsal_complete"]
    assert s["rehearsal_spikes"] > 0 and s["spikes"] == s["spikes_live"] + s["rehearsal_spikes"]
    assert s["energy_pJ"] == pytest.approx(23.6 * s["spikes"])
    # the rehearsal is downloaded before the manoeuvre, on the same clock (one sample a step)
    log = links[0].log.table()
    rh = log[log["kind"] == ne.link.Kind.REHEARSAL]
    assert rh["step"].max() < 0 and s["rehearsal_start_s"] <= rh["t"].min()
    np.testing.assert_array_equal(np.diff(rh["step"]), 1)
    # the live stream (a u per step) stops at the cut (step 200)
    ctl = log[log["kind"] == ne.link.Kind.CONTROL]
    np.testing.assert_array_equal(ctl["step"], np.arange(200))
    assert s["messages_down"] == len(log[log["kind"] >= 16])
    assert res.dataset.messages_down.values[200:].sum() == 0
    assert s["rehearsal_weight_updates"] > 0


def test_probe_design_needs_the_measured_cloud_and_probes_only_while_taught():
    with pytest.raises(ne.NeuroedgeError, match="measured"):
        ne.run("linear-autonomy", overrides={**SHORT, "teaching.design": "probe"})
    ov = {**SHORT, "teaching.design": "probe", "simulation.cloud": "measured",
          "link.schedule": "teach:2.0", "network.k_anneal": [1.0, 2.0]}
    res = ne.run("linear-autonomy", overrides=ov)
    rec = res.records
    # the plant's input differs from the network's output exactly while taught
    plant = ne.LTIPlant([[0, 1], [-2, 0]], [[0], [1]], 0.01, [5, 2])
    u_in = np.array([np.linalg.lstsq(plant.Bd, rec.x[i + 1] - plant.Ad @ rec.x[i],
                                     rcond=None)[0] for i in range(rec.t.size)])
    probe = u_in - rec.u_applied
    assert np.abs(probe[:200]).max() > 0.1
    np.testing.assert_allclose(probe[200:], 0, atol=1e-9)
    assert res.summary["messages_up"] >= 200  # a state message per taught step


def test_cloud_only_holds_the_last_u():
    base = ne.load_scenario("linear")
    s, tr = au.cloud_only(base, 3.0)
    np.testing.assert_array_equal(tr["u_hat"][300:], np.repeat(tr["u"][299:300], 700, axis=0))
    assert s["messages_down"] == 300 and s["spikes"] == 0


def test_compare_skips_nengo_cleanly_when_missing(monkeypatch, tmp_path):
    from neuroedge.peers import nengo_pes

    monkeypatch.setattr(nengo_pes, "available", lambda: False)
    recs, ex = au.compare("linear", 3.0, designs=("live",), seeds=2, nengo=True)
    ctrls = {r["controller"] for r in recs}
    assert ctrls == {"cloud-only", "seed-network", "state-network", "nengo-pes"}
    # the Nengo row says it was not run, with no numbers (issue 11: not dropped silently)
    skipped = [r for r in recs if r["controller"] == "nengo-pes"]
    assert len(skipped) == 1 and skipped[0]["design"] == au.NENGO_SKIPPED
    assert len(recs) == 3 * 2 + 1
    for r in recs:
        if r["seed"] is not None:
            assert set(au.KEYS) <= set(r)


def test_autonomy_cli_writes_the_table(tmp_path):
    out = tmp_path / "a"
    rc = main(["autonomy", "linear", "--cut", "3", "--seeds", "1", "--design", "live",
               "--no-nengo", "--out", str(out)])
    assert rc == 0
    text = (out / "autonomy.json").read_text()
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in autonomy.json"))
    assert doc["scenario"] == "linear" and doc["cut_s"] == 3.0 and doc["designs"] == ["live"]
    assert doc["seeds"] == 1 and doc["table"]
    recs = doc["records"]
    assert {r["controller"] for r in recs} == {"cloud-only", "seed-network", "state-network"}
    assert (out / "autonomy.png").is_file()
    for r in recs:
        for k in ("normalized_control_error_after_cut", "state_deviation_max_after_cut",
                  "state_deviation_rel_max_after_cut", "spikes", "energy_pJ", "messages_down",
                  "messages_up", "link_duty_cycle"):
            assert k in r
    # each run's verdict and why (the seed network after the cut is off the cloud's path)
    nets = [r for r in recs if r["controller"] != "cloud-only"]
    assert all(r["verdict"] in ("ok", "degraded", "diverged", "not-ready") for r in nets)
    assert all(bool(r["verdict_reasons"]) == (r["verdict"] != "ok") for r in nets)
    assert [r["verdict"] for r in recs if r["controller"] == "cloud-only"] == [None]


def test_autonomy_rejects_bad_input(capsys):
    assert main(["autonomy", "linear", "--cut", "99"]) == 2
    assert main(["autonomy", "linear", "--cut", "3", "--design", "magic"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith("neuroedge: error:") for e in err)


def test_rehearsal_message_kind_is_down():
    assert Kind.REHEARSAL not in ne.link.messages.UP_KINDS


def test_table_worst_clearance_is_the_minimum_and_entered_seeds_are_counted():
    from neuroedge.studies.autonomy import table

    recs = [{"controller": "c", "design": "d", "seed": i, "min_obstacle_clearance_plant": v,
             "keepout_entered_plant": v < 0, "final_position_error_m": e}
            for i, (v, e) in enumerate([(0.5, 0.2), (-1.0, 0.9), (2.0, 0.1)])]
    (row,) = table(recs)
    assert row["min_obstacle_clearance_plant_worst"] == -1.0
    assert row["min_obstacle_clearance_plant_median"] == 0.5
    assert row["final_position_error_m_worst"] == 0.9
    assert row["keepout_entered_seeds"] == 1 and row["seeds"] == 3


def test_rehearsal_under_loss_is_complete_only_when_every_sample_arrived():
    """Lost samples are asked for again and may arrive twice: the table is complete when
    every (episode, sample) has arrived, counted once each."""
    ov = {**SHORT, "teaching.design": "rehearsal", "teaching.episodes": 4,
          "teaching.episode_duration": 5.0, "teaching.sample_hz": 2.0,
          "link.schedule": "teach:2.0", "network.k_anneal": [1.0, 2.0], "link.loss": 0.4,
          "link.latency_steps": 5}  # answers in flight when a range is asked for again
    s = ne.run("linear-autonomy", overrides=ov).summary
    assert s["rehearsal_complete"]
    assert s["rehearsal_samples_delivered"] == 4 * 11
    assert s["rehearsal_messages"] > 4 * 11  # some were lost and sent again


def test_the_keys_that_define_the_task_change_every_row():
    """--set simulation.duration=2 ran the baselines 10 s and the state network 2 s, uncut;
    now the task's keys (plant, controller, obstacles, simulation, the link's faults) change
    every row, the network's only the state network's, and --cut is checked against them."""
    assert au.shared_overrides({"simulation.duration": 2.0, "network.N": 10, "link.loss": 0.1,
                                "plant": {"x0": [1.0, 0.0]}, "link.schedule": "seed",
                                "safety.monitor": False}) == {
        "simulation.duration": 2.0, "link.loss": 0.1, "plant": {"x0": [1.0, 0.0]}}
    for cut in (3.0, 2.0, 0.0):  # after the end, at the end (nothing after), at 0 (untaught)
        with pytest.raises(ne.NeuroedgeError, match=rf"--cut must lie inside the run, "
                           rf"0 < T < 2 s .* got {cut:g}$"):
            au.compare("linear", cut, designs=("live",), seeds=1, nengo=False,
                       overrides={"simulation.duration": 2.0})
    recs, _ = au.compare("linear", 1.0, designs=("live",), seeds=1, nengo=False,
                         overrides={"simulation.duration": 2.0})
    by = {r["controller"]: r for r in recs}
    # the cloud streams u every step before the cut: 100 messages in 1 s, for every row
    assert by["cloud-only"]["messages_down"] == 100
    assert by["seed-network"]["messages_down"] <= 100 + 5
    assert 100 <= by["state-network"]["messages_down"] <= 100 + 5
