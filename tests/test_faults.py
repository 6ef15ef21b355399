"""``neuroedge faults``: fault grids through the sweep machinery, rows, files, figures."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from neuroedge import NeuroedgeError
from neuroedge.cli.main import main
from neuroedge.studies.faults import faults, parse_outage, setting_label, write_faults

SHORT = {"simulation.duration": 1.0, "link.schedule": "teach:0.5",
         "network.k_anneal": [0.25, 0.5]}


@pytest.mark.parametrize("text, want", [("1:2", (1.0, 2.0)), ("-5:0.5", (-5.0, 0.5)),
                                        ("none", None)])
def test_parse_outage(text, want):
    assert parse_outage(text) == want


@pytest.mark.parametrize("text", ["2:1", "1", "a:b", "1:1", "1:inf"])
def test_parse_outage_rejects(text):
    with pytest.raises(NeuroedgeError, match="outage"):
        parse_outage(text)


def test_grid_rows_files_and_resume(tmp_path):
    rows = faults("linear-autonomy", loss=[0.0, 0.5], latency_steps=[0, 3],
                  outage=[None, (0.2, 0.3)], seeds=2, overrides=SHORT, out=tmp_path)
    assert len(rows) == 2 * 2 * 2 * 2
    assert {r["label"] for r in rows} == {
        setting_label({"loss": a, "latency_steps": b, "outage": c, "silence": 0.0})
        for a in (0.0, 0.5) for b in (0, 3) for c in (None, (0.2, 0.3))}
    for r in rows:
        for k in ("seed", "normalized_control_error_after_cut", "messages_lost",
                  "link_retries", "verdict"):
            assert k in r
    clean = [r for r in rows if r["loss"] == 0 and r["latency_steps"] == 0
             and r["outage"] is None]
    assert all(r["messages_lost"] == 0 for r in clean)
    assert all(r["messages_lost"] > 0 for r in rows if r["loss"] == 0.5)
    # the runs are stored by the sweep machinery; a rerun reuses them (same rows)
    again = faults("linear-autonomy", loss=[0.0, 0.5], latency_steps=[0, 3],
                   outage=[None, (0.2, 0.3)], seeds=2, overrides=SHORT, out=tmp_path)
    assert again == rows
    write_faults(rows, tmp_path, "linear-autonomy")
    saved = json.loads((tmp_path / "faults.json").read_text())
    assert saved["rows"] == json.loads(json.dumps(rows))
    ds = xr.open_dataset(tmp_path / "faults.nc")
    assert ds.sizes == {"setting": 8, "seed": 2}
    got = ds["messages_lost"].values
    want = np.array([[r["messages_lost"] for r in rows if r["setting"] == s] for s in range(8)])
    np.testing.assert_array_equal(got, want)


def test_a_bad_fault_setting_fails_before_anything_runs(tmp_path):
    with pytest.raises(NeuroedgeError, match="link.loss"):
        faults("linear-autonomy", loss=[0.0, 1.0], seeds=1, overrides=SHORT, out=tmp_path)
    assert not (tmp_path / "settings").exists()


def test_cli_writes_table_files_and_figures(tmp_path, capsys):
    out = tmp_path / "f"
    args = ["faults", "linear-autonomy", "--loss", "0,0.3", "--seeds", "2", "--out", str(out)]
    for s in [f"{k}={v}" for k, v in SHORT.items()]:
        args += ["--set", s]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "loss=0.3" in text and "runs not ok" in text
    assert (out / "faults.json").exists() and (out / "faults.nc").exists()
    assert (out / "faults_normalized_control_error_after_cut_vs_loss.png").stat().st_size > 0
    assert main(["faults", "linear-autonomy", "--latency", "1.5", "--out", str(out)]) == 2


# -- silenced neurons (network.silence, --silence F@T) -------------------------------------

SILENCE = {"simulation.duration": 2.0, "link.schedule": "teach:1.5",
           "network.k_anneal": [0.75, 1.5], "network.silence_at": 0.5}


@pytest.mark.parametrize("integrator", ["substep", "event"])
def test_silenced_neurons_never_spike_again(integrator):
    """From the silencing step on, the silenced neurons are quiet (thresholds +inf), the
    others go on; before it the run is the unsilenced one, and nothing turns NaN."""
    from neuroedge import run

    base = dict(SILENCE, **{"network.integrator": integrator})
    ref = run("linear-autonomy", overrides=base)
    r = run("linear-autonomy", overrides=dict(base, **{"network.silence": 0.5}))
    at = 50  # 0.5 s at dt = 10 ms
    N = r.records.spikes.shape[1]
    idx = np.sort(np.random.default_rng([0, 0x5113]).choice(N, N // 2, replace=False))
    assert r.summary["neurons_silenced"] == N // 2 and r.summary["silenced_at_s"] == 0.5
    assert ref.records.spikes[at:, idx].sum() > 0  # they would have spiked
    assert r.records.spikes[at:, idx].sum() == 0
    assert r.records.spikes[at:].sum() > 0  # the others still do
    np.testing.assert_array_equal(r.records.spikes[:at], ref.records.spikes[:at])
    assert np.all(np.isfinite(r.records.u_hat)) and np.all(np.isfinite(r.records.x))
    everyone = run("linear-autonomy", overrides=dict(base, **{"network.silence": 1.0}))
    assert everyone.records.spikes[at:].sum() == 0
    assert everyone.records.spikes[:at].sum() == ref.records.spikes[:at].sum()


def test_silence_zero_changes_nothing():
    from neuroedge import run

    ref = run("linear-autonomy", overrides=SILENCE)
    r = run("linear-autonomy", overrides=dict(SILENCE, **{"network.silence": 0.0}))
    np.testing.assert_array_equal(r.records.spikes, ref.records.spikes)
    np.testing.assert_array_equal(r.records.u_hat, ref.records.u_hat)
    assert "neurons_silenced" not in r.summary
    assert (r.summary["normalized_control_error_after_cut"]
            == ref.summary["normalized_control_error_after_cut"])


@pytest.mark.parametrize("at", [None, 0.25])
def test_a_silence_label_says_when(at):
    """The label of a silencing setting dropped its time ('silence=0.5' for 0.5@T): it is
    'silence=0.5@T', T the run's own silenced_at_s (mid-run by default)."""
    ov = {k: v for k, v in SILENCE.items() if k != "network.silence_at"}
    rows = faults("linear-autonomy", silence=[0.0, 0.5], silence_at=at, seeds=1, overrides=ov)
    quiet, silenced = sorted(rows, key=lambda r: r["silence"])
    assert quiet["label"].endswith(",silence=0")
    assert silenced["label"].endswith(f",silence=0.5@{silenced['silenced_at_s']:g}")
    assert silenced["silenced_at_s"] == (1.0 if at is None else at)  # mid-run of 2 s


def test_silence_outside_the_run_is_an_error():
    from neuroedge import run

    with pytest.raises(NeuroedgeError, match="silence_at"):
        run("linear-autonomy", overrides=dict(SILENCE, **{"network.silence": 0.1,
                                                          "network.silence_at": 5.0}))


@pytest.mark.parametrize("text, want", [("0,0.1,0.5", ([0.0, 0.1, 0.5], None)),
                                        ("0.3@4.5", ([0.3], 4.5)), ("1", ([1.0], None))])
def test_parse_silence(text, want):
    from neuroedge.studies.faults import parse_silence

    assert parse_silence(text) == want


@pytest.mark.parametrize("text", ["", "1.5", "-0.1", "a", "0.1@", "0.1@-1", "0.1@inf"])
def test_parse_silence_rejects(text):
    from neuroedge.studies.faults import parse_silence

    with pytest.raises(NeuroedgeError, match="silence"):
        parse_silence(text)


def test_silence_grid_rows(tmp_path):
    ov = {k: v for k, v in SILENCE.items() if k != "network.silence_at"}  # the @T's
    rows = faults("linear-autonomy", silence=[0.0, 0.5], silence_at=0.5, seeds=1,
                  overrides=ov, out=tmp_path)
    assert [r["silence"] for r in rows] == [0.0, 0.5]
    assert "neurons_silenced" not in rows[0] and rows[1]["neurons_silenced"] == 25
    assert rows[1]["silenced_at_s"] == 0.5
    write_faults(rows, tmp_path, "linear-autonomy")
    ds = xr.open_dataset(tmp_path / "faults.nc", engine="h5netcdf")
    assert list(ds["silence"].values) == [0.0, 0.5]
    ds.close()


def test_cli_bad_silence_is_one_line(tmp_path, capsys):
    code = main(["faults", "linear-autonomy", "--silence", "2", "--out", str(tmp_path / "f")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--silence" in err[0]
    assert not (tmp_path / "f" / "faults.json").exists()


def test_silence_applies_when_the_cloud_configures_the_edge():
    """With ``network.config = "auto"`` the edge's network comes from the cloud's CONFIG; the
    silence fault is the scenario's and still strikes (it was silently dropped before)."""
    import neuroedge as ne

    s = ne.run("auto", overrides={"network.silence": 0.5, "network.silence_at": 4.0}).summary
    assert s["neurons_silenced"] == round(0.5 * s["N"]) and s["silenced_at_s"] == 4.0


def test_faults_cli_names_the_settings_that_could_not_run(tmp_path, capsys, monkeypatch):
    """A setting whose runs raise is a row of runs not ok and a warning on the terminal with
    its error, not only a NaN in the table."""
    import neuroedge.studies.sweep.store as store
    from neuroedge.cli.main import main

    real = store.run

    def run(scn, overrides=None, **kw):
        if (overrides or {}).get("network.silence") == 0.9:
            raise NeuroedgeError("a run that raises")
        return real(scn, overrides=overrides, **kw)

    monkeypatch.setattr(store, "run", run)
    code = main(["faults", "linear", "--silence", "0,0.9@0.1", "--seeds", "1", "--set",
                 "simulation.duration=0.2", "--out", str(tmp_path / "f")])
    out = capsys.readouterr().out
    assert code in (0, None)
    assert "warning: loss=0,latency_steps=0,outage=none,silence=0.9@0.1: 1 run(s) did not run " \
           "(seeds 0): a run that raises" in out.replace("\n", "")


def test_a_silence_after_the_run_is_an_error_before_anything_runs(tmp_path, capsys):
    """--silence 0.5@20 in a 10 s run: every run of the setting raised, the study exited 0
    and wrote files of error rows. It is now one line and exit 2, as --outage past the end."""
    from neuroedge.cli.main import main

    code = main(["faults", "linear", "--silence", "0,0.5@20", "--seeds", "1",
                 "--out", str(tmp_path / "f")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and not (tmp_path / "f").exists()
    assert err.endswith("network.silence_at (20 s) is not within the run [0, 10) s: no neuron "
                        "would be silenced")


def test_faults_files_record_what_made_them(tmp_path):
    """faults.json and faults.nc name the scenario as run, the overrides and the grid; an
    outage-free setting's coordinate is 'none'."""
    import json

    import xarray as xr

    out = tmp_path / "f"
    assert main(["faults", "linear", "--loss", "0,0.1", "--seeds", "1", "--set",
                 "simulation.duration=0.2", "--out", str(out)]) in (0, None)
    doc = json.loads((out / "faults.json").read_text())
    assert doc["overrides"] == {"simulation.duration": 0.2} and doc["loss"] == [0.0, 0.1]
    assert json.loads(doc["scenario_toml_json"])["simulation"]["duration"] == 0.2
    with xr.open_dataset(out / "faults.nc", engine="h5netcdf") as ds:
        assert json.loads(ds.attrs["overrides"]) == {"simulation.duration": 0.2}
        assert list(ds["outage"].values) == ["none", "none"]


def test_faults_on_an_auto_scenario_warn_of_no_key_the_user_did_not_set():
    """faults auto ran its one size through the sweep, which set network.N and n_basis: every
    run then warned that the user's network.N was not used (the user had set none)."""
    import warnings

    from neuroedge.sim.runner import ConfigWarning

    with warnings.catch_warnings():
        warnings.simplefilter("error", ConfigWarning)
        rows = faults("auto", seeds=1, overrides={"simulation.duration": 4.0})
    assert rows[0]["verdict"] in ("ok", "degraded", "not-ready")


def test_a_setting_whose_link_cannot_work_is_refused_before_anything_runs(tmp_path):
    """--latency 250 at dt = 0.01 is 2.5 s, over link.max_age_s: every message would be stale
    (run says so and exits 2). faults ran the other settings, printed nan for it and exited 0."""
    with pytest.raises(NeuroedgeError, match=r"faults: the setting .*latency_steps=250.*: "
                                             r"link.latency_steps \(250 steps = 2.5 s\) is not "
                                             r"below link.max_age_s"):
        faults("linear", latency_steps=[0, 250], seeds=1, out=tmp_path / "f",
               overrides={"simulation.duration": 3.0})
    assert not (tmp_path / "f").exists()


# -- the fault model (neuroedge.link.faults) -----------------------------------------------

def _process(seed=0, delay=0, **kw):
    from neuroedge.link import LinkFaults
    from neuroedge.link.faults import FaultProcess

    return FaultProcess(LinkFaults(**kw), np.random.default_rng(seed), delay, 0.01)


def test_outage_windows_are_half_open_and_random_loss_has_its_rate():
    from neuroedge.link import LinkFaults

    f = LinkFaults(outages=((1.0, 2.0), (5.0, 5.5)))
    t = np.array([0.99, 1.0, 1.5, 1.999, 2.0, 4.9, 5.0, 5.49, 5.5])
    np.testing.assert_array_equal(f.in_outage(t), [0, 1, 1, 1, 0, 0, 1, 1, 0])
    p = _process(outages=((1.0, 2.0), (5.0, 5.5)))
    lost = p.block(np.round(t / 0.01).astype(int))[0]
    np.testing.assert_array_equal(lost, f.in_outage(np.round(t / 0.01) * 0.01))
    lost = _process(seed=1, loss=0.2).block(np.arange(20_000))[0]
    assert abs(lost.mean() - 0.2) < 5 * np.sqrt(0.2 * 0.8 / 20_000)


@pytest.mark.parametrize("f, L", [(0.1, 5.0), (0.3, 20.0), (0.5, 2.0)])
def test_burst_loss_has_the_closed_form_rate_and_burst_length(f, L):
    """One datagram per step, lost in every burst and never outside it: the loss rate is
    the stationary share f of the bad state, and the lost runs are the bursts, geometric with
    mean L; with loss inside and outside, the rate is (1 - f) loss + f burst_loss."""
    n = 400_000
    lost = _process(seed=3, burst_fraction=f, burst_length=L).block(np.arange(n))[0]
    # runs of the chain: their number is about n f / L; the mean's relative sd ~ 1/sqrt(runs)
    edges = np.diff(np.concatenate(([0], lost.astype(np.int8), [0])))
    runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    corr = (1 + (1 - 1 / L - f / L / (1 - f))) / (1 - (1 - 1 / L - f / L / (1 - f)))
    assert abs(lost.mean() - f) < 5 * np.sqrt(f * (1 - f) * corr / n)
    sd_run = np.sqrt(L * (L - 1)) / np.sqrt(runs.size)  # geometric: var = (1 - r) / r^2
    assert abs(runs.mean() - L) < 5 * max(sd_run, 1e-9) + 1e-9
    mixed = _process(seed=4, burst_fraction=f, burst_length=L, burst_loss=0.7, loss=0.05)
    lost = mixed.block(np.arange(n))[0]
    want = mixed.faults.stationary_loss()
    assert want == pytest.approx((1 - f) * 0.05 + f * 0.7)
    assert abs(lost.mean() - want) < 5 * np.sqrt(want * (1 - want) * corr / n)


def test_burst_state_between_sparse_datagrams_follows_the_matrix_power():
    """Datagrams every k steps: P(lost next | lost) is the chain's k-step transition,
    checked against numpy's matrix power of the one-step matrix."""
    from neuroedge.link import LinkFaults

    faults = LinkFaults(burst_fraction=0.25, burst_length=12.0)
    p, r = faults.transitions()
    P = np.array([[1 - p, p], [r, 1 - r]])
    for k in (1, 3, 17):
        lost = _process(seed=k, burst_fraction=0.25, burst_length=12.0).block(
            np.arange(0, 300_000 * k, k))[0]
        both = np.mean(lost[1:] & lost[:-1]) / np.mean(lost[:-1])
        want = np.linalg.matrix_power(P, k)[1, 1]
        assert abs(both - want) < 0.01, (k, both, want)


@pytest.mark.parametrize("kw", [
    {"loss": 0.2}, {"loss": 0.1, "outages": ((0.5, 0.9),)},
    {"burst_fraction": 0.2, "burst_length": 6.0, "burst_loss": 0.8, "loss": 0.05},
    {"duplicate": 0.3, "reorder": 0.2, "reorder_steps": 5, "outages": ((1.0, 1.2),)},
    {"loss": 0.3, "burst_fraction": 0.1, "burst_length": 30.0, "duplicate": 0.1,
     "reorder": 0.1, "outages": ((0.3, 0.6),)},
])
def test_one_by_one_is_the_block(kw):
    """The per-datagram method and the block method decide the same fates and leave the same
    stream and burst state, on irregular send steps split into random blocks."""
    rng = np.random.default_rng(5)
    steps = np.cumsum(rng.integers(0, 4, 3000))
    one, blk = _process(seed=9, delay=3, **kw), _process(seed=9, delay=3, **kw)
    got = np.array([one.datagram(int(s)) for s in steps], dtype=object)
    cuts = np.sort(rng.choice(np.arange(1, steps.size), 40, replace=False))
    parts = [blk.block(part) for part in np.split(steps, cuts)]
    lost, extra, twice = (np.concatenate([p[i] for p in parts]) for i in range(3))
    np.testing.assert_array_equal(got[:, 0].astype(bool), lost)
    np.testing.assert_array_equal(got[:, 1].astype(int), extra)
    np.testing.assert_array_equal(got[:, 2].astype(bool), twice)
    assert repr(one.rng.bit_generator.state) == repr(blk.rng.bit_generator.state)
    assert (one.bad, one.last) == (blk.bad, blk.last)
    if kw.get("duplicate"):
        assert twice.any() and extra.any()


def test_a_burst_channel_that_cannot_be_is_refused():
    from neuroedge.link import LinkFaults

    with pytest.raises(NeuroedgeError, match=r"link.burst_length \(1.5 steps\) must be at "
                                             r"least 1 / \(1 - link.burst_fraction\) = 2"):
        LinkFaults(burst_fraction=0.5, burst_length=1.5)


def test_link_seed_draws_the_faults_and_nothing_else():
    """Unset, the faults draw from network.seed (as always); link.seed = that value is the
    same run; another link.seed loses other messages with the same network."""
    from neuroedge import run

    base = {"simulation.duration": 2.0, "link.schedule": "teach:1.5", "link.loss": 0.3,
            "network.k_anneal": [0.75, 1.5], "network.seed": 2}
    a = run("linear-autonomy", overrides=base, compare_free=False)
    b = run("linear-autonomy", overrides={**base, "link.seed": 2}, compare_free=False)
    c = run("linear-autonomy", overrides={**base, "link.seed": 11}, compare_free=False)
    np.testing.assert_array_equal(a.records.received, b.records.received)
    assert a.summary["spikes"] == b.summary["spikes"]
    assert not np.array_equal(a.records.received, c.records.received)
    assert abs(c.summary["messages_lost"] - a.summary["messages_lost"]) < 0.2 * a.summary[
        "messages_lost"]


def test_copies_are_rejected_as_replays_and_are_not_traffic():
    """Each duplicate that reaches a side is rejected there as a replay; the traffic
    (messages, bytes) is what was sent, the same as without copies."""
    from neuroedge import run

    base = {"simulation.duration": 2.0, "link.schedule": "teach:1.5",
            "network.k_anneal": [0.75, 1.5]}
    clean = run("linear-autonomy", overrides=base, compare_free=False).summary
    s = run("linear-autonomy", overrides={**base, "link.duplicate": 0.2},
            compare_free=False).summary
    n_dup = s["messages_duplicated"]
    assert n_dup > 0.1 * s["messages_down"]
    replays = (s["messages_rejected"].get("replay", 0)
               + s["messages_rejected_cloud"].get("replay", 0))
    assert replays == n_dup
    for k in ("messages_down", "messages_up", "bytes_down", "bytes_up"):
        assert s[k] == clean[k], k
    assert s["normalized_control_error_after_cut"] == clean["normalized_control_error_after_cut"]
    assert "messages_duplicated" not in clean and "messages_reordered" not in clean


# -- burst loss, duplication, reordering in a grid -------------------------------------------

@pytest.mark.parametrize("text, want", [("0.1:20", (0.1, 20.0, 1.0)),
                                        ("0.2:5:0.5", (0.2, 5.0, 0.5)), ("none", None)])
def test_parse_burst(text, want):
    from neuroedge.studies.faults import parse_burst

    assert parse_burst(text) == want


@pytest.mark.parametrize("text", ["0.1", "0:5", "1:5", "0.1:0.5", "0.1:5:2", "a:b", "0.1:inf"])
def test_parse_burst_rejects(text):
    from neuroedge.studies.faults import parse_burst

    with pytest.raises(NeuroedgeError, match="--burst"):
        parse_burst(text)


def test_a_zip_grid_of_the_new_faults(tmp_path):
    """--zip: setting i is the i-th value of each option; the new axes are in the labels,
    rows and files only where the grid has them; copies and hold-backs are counted."""
    out = tmp_path / "f"
    args = ["faults", "linear-autonomy", "--burst", "none", "--burst", "0.2:10",
            "--burst", "none", "--duplicate", "0,0,0.2", "--reorder", "0,0,0.2", "--zip",
            "--seeds", "1", "--out", str(out)]
    for s in [f"{k}={v}" for k, v in SHORT.items()]:
        args += ["--set", s]
    assert main(args) in (0, None)
    rows = json.loads((out / "faults.json").read_text())["rows"]
    assert [r["label"] for r in rows] == [
        "loss=0,latency_steps=0,outage=none,silence=0,burst=none,duplicate=0,reorder=0",
        "loss=0,latency_steps=0,outage=none,silence=0,burst=0.2:10:1,duplicate=0,reorder=0",
        "loss=0,latency_steps=0,outage=none,silence=0,burst=none,duplicate=0.2,reorder=0.2"]
    clean, bursty, copied = rows
    assert clean["messages_lost"] == 0 and bursty["messages_lost"] > 0
    assert copied["messages_duplicated"] > 0 and copied["messages_reordered"] > 0
    assert 0.95 < clean["taught_share_of_window"] <= 1.0
    with xr.open_dataset(out / "faults.nc", engine="h5netcdf") as ds:
        assert list(ds["burst"].values) == ["none", "0.2:10:1", "none"]
        assert list(ds["reorder"].values) == [0.0, 0.0, 0.2]
    assert (out / "faults_normalized_control_error_after_cut_vs_burst.png").exists()


def test_zip_needs_as_many_values(tmp_path):
    with pytest.raises(NeuroedgeError, match="--loss 2, --duplicate 3"):
        faults("linear", loss=[0, 0.1], duplicate=[0, 0.1, 0.2], combine="zip", seeds=1,
               out=tmp_path)


def test_a_burst_setting_that_cannot_be_is_refused_before_anything_runs(tmp_path, capsys):
    code = main(["faults", "linear", "--burst", "0.5:1.5", "--out", str(tmp_path / "f")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "link.burst_length" in err
    assert not (tmp_path / "f").exists()


def test_against_clean_counts_seed_by_seed():
    """Hand-made rows: the fault-free setting is found by its values, each run is compared
    with the fault-free run of its own seed, runs taught at under half the window apart."""
    from neuroedge.studies.faults import against_clean

    m = "normalized_control_error_after_cut"
    clean = {"loss": 0.0, "latency_steps": 0, "outage": None, "silence": 0.0}
    rows = [{"setting": 0, "label": "clean", "seed": sd, **clean, m: e,
             "taught_share_of_window": 1.0, "verdict": "ok"} for sd, e in ((0, 0.1), (1, 0.2))]
    rows += [{"setting": 1, "label": "burst", "seed": 0, **clean, "burst": [0.3, 50, 1], m: 0.19,
              "taught_share_of_window": 0.9, "verdict": "ok"},
             {"setting": 1, "label": "burst", "seed": 1, **clean, "burst": [0.3, 50, 1], m: 0.9,
              "taught_share_of_window": 0.4, "verdict": "ok"}]
    got = {v["label"]: v for v in against_clean(rows)}
    assert got["clean"] == {"label": "clean", "runs": 2, "up": 2, "median_up": 0.15000000000000002,
                            "median_clean": 0.15000000000000002, "within": 2, "short": 0,
                            "short_not_ok": 0}
    b = got["burst"]
    assert (b["up"], b["within"], b["short"], b["short_not_ok"]) == (1, 1, 1, 0)
    assert b["median_up"] == 0.19 and b["median_clean"] == 0.1
    assert against_clean([r for r in rows if r["setting"] == 1]) == []


def test_the_zenoh_link_meets_the_same_faults(monkeypatch):
    """The network transport in lock-step applies the one fault model as the in-process one:
    with bursts, copies and hold-backs the runs are the same, copy for copy."""
    pytest.importorskip("zenoh")
    import threading

    import neuroedge as ne
    from neuroedge.cli.link_cmd import free_port
    from neuroedge.config.scenario import load_scenario
    from neuroedge.link.zenoh_transport import serve
    from neuroedge.sim.link_setup import cloud_endpoint, zenoh_link_factory

    monkeypatch.setenv("NEUROEDGE_LINK_KEY", "00112233445566778899aabbccddeeff" * 2)
    scn = load_scenario("linear-autonomy", {
        "simulation.duration": 2.0, "link.schedule": "teach:1.5", "network.k_anneal": [0.75, 1.5],
        "link.burst_fraction": 0.1, "link.burst_length": 10.0, "link.duplicate": 0.1,
        "link.reorder": 0.1, "link.latency_steps": 2})
    ep = f"tcp/127.0.0.1:{free_port()}"
    th = threading.Thread(target=serve, args=(cloud_endpoint(scn), ep),
                          kwargs={"idle_s": 20}, daemon=True)
    th.start()
    rz = ne.run(scn, link=zenoh_link_factory(ep))
    th.join(10)
    assert not th.is_alive()
    ri = ne.run(scn)
    np.testing.assert_array_equal(rz.records.u_hat, ri.records.u_hat)
    np.testing.assert_array_equal(rz.records.taught, ri.records.taught)
    for k in ("normalized_control_error_after_cut", "messages_down", "messages_up",
              "messages_lost", "messages_duplicated", "messages_reordered", "messages_rejected",
              "messages_rejected_cloud"):
        assert rz.summary[k] == ri.summary[k], k
    assert ri.summary["messages_duplicated"] > 0 and ri.summary["messages_lost"] > 0
    assert ri.summary["messages_rejected"]["replay"] > 0
