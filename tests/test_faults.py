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
