"""The sweep over N and seed: grids, resuming, backends, the dataset, the Fig. 5b-c helpers."""

from __future__ import annotations

import importlib
import importlib.util
import json
import math
import os

import numpy as np
import pytest
import typer
import xarray as xr
from typer.testing import CliRunner

from neuroedge.cli.sweep_cmd import FIG_ENERGY, FIG_ERROR, register
from neuroedge.errors import NeuroedgeError
from neuroedge.report.sweep_figures import (
    fig_energy_vs_N,
    fig_error_vs_N,
    nearest_N,
    plateau,
    reduction,
    region_boundary,
)
from neuroedge.studies.sweep import (
    SweepWarning,
    parse_grid,
    parse_seeds,
    run_file_name,
    sweep,
    without_timing,
)

SHORT = {"simulation.duration": 0.3}  # 30 control steps: a run takes milliseconds
METRICS = {"normalized_control_error", "control_mse", "spikes", "energy_pJ", "link_duty_cycle",
           "n_basis", "messages_down", "wall_s"}
RUN_MODULE = importlib.import_module("neuroedge.studies.sweep.store")  # where the sweep calls run


def counting_run(monkeypatch, fail_N=None):
    """Replace the run the sweep calls by a wrapper that records its calls."""
    calls = []
    real = RUN_MODULE.run

    def wrapper(scn, *, overrides=None, compare_free=True, **kw):
        calls.append((overrides["network.N"], overrides["network.seed"]))
        if overrides["network.N"] == fail_N:
            raise NeuroedgeError("the plant state became NaN or inf during the run")
        return real(scn, overrides=overrides, compare_free=compare_free, **kw)

    monkeypatch.setattr(RUN_MODULE, "run", wrapper)
    return calls


# -------------------------------------------------------------------------------- grids


@pytest.mark.parametrize("text, expected", [
    ("5:100:5", list(range(5, 101, 5))),
    ("5:20:10", [5, 15]),
    (" 5 : 15 : 5 ", [5, 10, 15]),
    ("5,10,30", [5, 10, 30]),
    ("30, 5,10", [5, 10, 30]),
    ("30", [30]),
    (7, [7]),
    ([12, 3], [3, 12]),
    ("1:1:1", [1]),
])
def test_parse_grid(text, expected):
    assert parse_grid(text) == expected


@pytest.mark.parametrize("text, match", [
    ("", "empty"),
    ("  ", "empty"),
    ("a", "'a' is not an integer"),
    ("5.5", "'5.5' is not an integer"),
    ("5:x:5", "'x' is not an integer"),
    ("5,,10", "empty entry"),
    ("5:100:0", "step must be > 0"),
    ("5:100:-5", "step must be > 0"),
    ("100:5:5", "start 100 is above stop 5"),
    ("5:10", "start:stop:step"),
    ("0,5", "must be >= 1, got 0"),
    ("-3", "must be >= 1, got -3"),
    ("0:10:5", "must be >= 1, got 0"),
    ("5,10,5", "N = 5 is given twice"),
    ([5, 2.5], "2.5 is not an integer"),
    (True, "expected integers"),
])
def test_bad_grids_are_clear_errors(text, match):
    with pytest.raises(NeuroedgeError, match=match):
        parse_grid(text)


def test_seeds():
    assert parse_seeds(3) == [0, 1, 2]
    assert parse_seeds([4, 1]) == [4, 1]
    for bad, match in [(0, ">= 1"), ([], "empty"), ([1, 1], "given twice"), ([-1], ">= 0"),
                       ("3", "count or a list")]:
        with pytest.raises(NeuroedgeError, match=match):
            parse_seeds(bad)


def test_bad_sweep_arguments_fail_before_running(monkeypatch, tmp_path):
    calls = counting_run(monkeypatch)
    with pytest.raises(NeuroedgeError, match="network.N, which the sweep sets itself from"):
        sweep("linear", "5,10", 1, overrides={"network.N": 3})
    with pytest.raises(NeuroedgeError, match="unknown backend 'spark'"):
        sweep("linear", "5", 1, backend="spark")
    with pytest.raises(NeuroedgeError, match="jobs must be"):
        sweep("linear", "5", 1, jobs=0)
    with pytest.raises(NeuroedgeError, match="unknown scenario key 'network.bogus'"):
        sweep("linear", "5", 1, overrides={"network.bogus": 1})
    assert calls == []


@pytest.mark.skipif(importlib.util.find_spec("ray") is not None, reason="ray is installed")
def test_ray_backend_without_ray_says_what_to_install():
    with pytest.raises(NeuroedgeError, match=r"pip install 'neuroedge\[ray\]'"):
        sweep("linear", "5", 1, overrides=SHORT, jobs=2, backend="ray")


# -------------------------------------------------------------------------------- dataset


def test_dataset_dims_metrics_and_attrs(tmp_path):
    ds = sweep("linear", "5,8", [0, 2, 1], overrides=SHORT, out=tmp_path)
    assert dict(ds.sizes) == {"N": 2, "seed": 3}
    assert ds.N.values.tolist() == [5, 8] and ds.seed.values.tolist() == [0, 2, 1]
    assert METRICS <= set(ds.data_vars)
    assert "N" not in ds.data_vars and "seed" not in ds.data_vars
    for v in ds.data_vars.values():
        assert v.dims == ("N", "seed") and v.dtype == np.float64
    # Nb follows N for `linear` (n_basis unset)
    assert (ds.n_basis.values == ds.N.values[:, None]).all()
    assert ds.attrs["n_basis_follows_N"] == 1
    assert ds.attrs["scenario"] == "linear"
    assert json.loads(ds.attrs["overrides"]) == SHORT
    assert list(ds.attrs["grid_N"]) == [5, 8] and list(ds.attrs["grid_seed"]) == [0, 2, 1]
    assert ds.attrs["run_time_s"].shape == (6,) and ds.attrs["wall_time_s"] > 0
    assert np.isfinite(ds.normalized_control_error.values).all()
    assert (ds.energy_pJ.values == pytest.approx(23.6 * ds.spikes.values))
    # spikes differ between seeds (the seed really changes)
    assert len(np.unique(ds.spikes.values)) > 1
    # every run stored, the dataset written atomically, equal to what was returned
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == sorted(
        run_file_name(n, s) for n in (5, 8) for s in (0, 1, 2))
    with xr.open_dataset(tmp_path / "sweep.nc", engine="scipy") as disk:
        xr.testing.assert_equal(disk.load(), ds)
        assert disk.attrs["scenario"] == "linear"
    assert not [p for p in tmp_path.rglob("*.tmp")]


def test_fixed_n_basis_stays_fixed():
    ds = sweep("linear", "5,8", 1, overrides={**SHORT, "network.n_basis": 7})
    assert ds.n_basis.values.ravel().tolist() == [7.0, 7.0]
    assert ds.attrs["n_basis_follows_N"] == 0


def test_failed_run_is_nan_and_listed(monkeypatch):
    counting_run(monkeypatch, fail_N=8)
    ds = sweep("linear", "5,8", 2, overrides=SHORT)
    assert np.isnan(ds.normalized_control_error.sel(N=8).values).all()
    assert np.isfinite(ds.normalized_control_error.sel(N=5).values).all()
    failed = json.loads(ds.attrs["failed_runs"])
    assert [(f["N"], f["seed"]) for f in failed] == [(8, 0), (8, 1)]
    assert "NaN" in failed[0]["error"]
    assert ds["verdict"].sel(N=8).values.tolist() == ["error", "error"]
    assert set(ds["verdict"].sel(N=5).values.tolist()) <= {"ok", "degraded"}


def test_a_failed_run_is_run_again_on_resume(monkeypatch, tmp_path):
    """A stored run that failed is not reused (the failure may be gone); the others are."""
    calls = counting_run(monkeypatch, fail_N=8)
    sweep("linear", "5,8", 1, overrides=SHORT, out=tmp_path / "s")
    calls.clear()
    with pytest.warns(SweepWarning, match="N8_seed0.json: failed before"):
        ds = sweep("linear", "5,8", 1, overrides=SHORT, out=tmp_path / "s")
    assert calls == [(8, 0)] and ds.attrs["runs_resumed"] == 1


# -------------------------------------------------------------------------------- resume


@pytest.mark.parametrize("damage", ["drop a metric", "edit a metric", "no checksum"])
def test_a_damaged_stored_run_is_run_again(monkeypatch, tmp_path, damage):
    """A stored run whose summary lost a metric was reused: that N's median was then over
    fewer seeds, silently. A run whose summary does not match its checksum is run again."""
    full = sweep("linear", "5", 2, overrides=SHORT, out=tmp_path)
    path = tmp_path / "runs" / run_file_name(5, 1)
    rec = json.loads(path.read_text())
    if damage == "drop a metric":
        del rec["summary"]["normalized_control_error"]
    elif damage == "edit a metric":
        rec["summary"]["normalized_control_error"] *= 2
    else:
        del rec["summary_sha256"]
    path.write_text(json.dumps(rec))
    calls = counting_run(monkeypatch)
    with pytest.warns(SweepWarning, match="N5_seed1.json: its summary does not match its "
                                          "checksum"):
        ds = sweep("linear", "5", 2, overrides=SHORT, out=tmp_path)
    assert calls == [(5, 1)] and ds.attrs["runs_resumed"] == 1
    xr.testing.assert_identical(without_timing(ds), without_timing(full))


class Interrupt(Exception):
    pass


def test_resume_after_interruption(monkeypatch, tmp_path):
    grid, seeds, k = "5,8", 3, 2
    full = sweep("linear", grid, seeds, overrides=SHORT, out=tmp_path / "full")

    out = tmp_path / "interrupted"

    def stop_after_k(done, total):
        assert total == 6
        if done >= k:
            raise Interrupt

    with pytest.raises(Interrupt):
        sweep("linear", grid, seeds, overrides=SHORT, out=out, progress=stop_after_k)
    stored = sorted((out / "runs").iterdir())
    assert len(stored) == k and not (out / "sweep.nc").exists()
    mtimes = {p.name: p.stat().st_mtime_ns for p in stored}

    calls = counting_run(monkeypatch)
    seen = []
    logs = []
    resumed = sweep("linear", grid, seeds, overrides=SHORT, out=out,
                    progress=lambda d, n: seen.append(d), log=logs.append)
    assert len(calls) == 6 - k  # the k stored runs are not repeated
    assert not {run_file_name(n, s) for n, s in calls} & set(mtimes)
    assert {p.name: p.stat().st_mtime_ns for p in stored} == mtimes
    assert seen[0] == k and seen[-1] == 6
    assert any("resuming: 2 of 6" in m for m in logs)
    assert resumed.attrs["runs_resumed"] == k and resumed.attrs["runs_computed"] == 6 - k
    xr.testing.assert_identical(without_timing(resumed), without_timing(full))

    # a finished sweep restarts without running anything
    calls.clear()
    again = sweep("linear", grid, seeds, overrides=SHORT, out=out)
    assert calls == []
    xr.testing.assert_identical(without_timing(again), without_timing(full))


def test_stored_runs_of_another_sweep_are_redone(monkeypatch, tmp_path):
    sweep("linear", "5", 2, overrides=SHORT, out=tmp_path)
    (tmp_path / "runs" / run_file_name(5, 1)).write_text("{ not json")
    calls = counting_run(monkeypatch)
    other = {**SHORT, "network.k": 400.0}
    with pytest.warns(SweepWarning, match="2 stored run.*different overrides.*unreadable"):
        ds = sweep("linear", "5", 2, overrides=other, out=tmp_path)
    assert sorted(calls) == [(5, 0), (5, 1)]
    assert json.loads(ds.attrs["overrides"]) == other
    rec = json.loads((tmp_path / "runs" / run_file_name(5, 0)).read_text())
    assert rec["overrides"]["network.k"] == 400.0 and rec["summary"]["N"] == 5


# -------------------------------------------------------------------------------- backends


def test_workers_are_forked_in_a_single_threaded_process_and_compute_the_same(tmp_path):
    """A single-threaded process forks its sweep workers (not loky's fresh interpreters), each
    with one BLAS thread per core it has, already loaded and later loaded libraries alike (a
    fork keeps the parent's count); the sweep is the in-process one. Run in a fresh process:
    this one (an xdist worker) holds threads, and would use loky. Each worker writes what it
    saw to a file of its own: two workers printing to one shared stdout at once interleave
    their lines."""
    import subprocess
    import sys

    code = f"""
import json, os, threading
import neuroedge.studies.sweep.backends as B
from neuroedge.studies.sweep import sweep, without_timing
orig = B._worker_init
def init(n):
    orig(n)
    import scipy.linalg  # loaded after the fork: its own OpenBLAS
    from threadpoolctl import threadpool_info
    counts = sorted(i["num_threads"] for i in threadpool_info())
    with open(os.path.join({str(tmp_path)!r}, f"blas-{{os.getpid()}}.json"), "w") as f:
        json.dump([n, counts], f)
B._worker_init = init
forked = []
run_forked = B._execute_forked
B._execute_forked = lambda *a: (forked.append(1), run_forked(*a))[1]
ov = {SHORT!r}
par = without_timing(sweep("linear", "5,9", 2, overrides=ov, jobs=2))  # first: nothing run
serial = without_timing(sweep("linear", "5,9", 2, overrides=ov, jobs=1))
print("forked", len(forked), serial.identical(par), threading.active_count())
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "OPENBLAS_NUM_THREADS": "2"}).stdout
    assert out.strip().splitlines()[-1] == "forked 1 True 1", out
    per_worker = max(1, (os.cpu_count() or 1) // 2)
    seen = [json.loads(p.read_text()) for p in sorted(tmp_path.glob("blas-*.json"))]
    assert len(seen) == 2, seen  # two workers, two processes
    for n, counts in seen:
        assert n == per_worker and set(counts) == {per_worker}, seen


def test_a_forked_worker_that_dies_stops_the_sweep_with_an_error():
    """A worker killed mid-run (here: it exits) is an error in the sweep, not a hang."""
    import subprocess
    import sys

    code = f"""
import os
import neuroedge.studies.sweep.backends as B
from neuroedge.studies.sweep import store
real = store._run_one
def dying(raw, N, seed, *a):
    if N == 9 and seed == 1:
        os._exit(3)
    return real(raw, N, seed, *a)
B._run_one = dying
try:
    from neuroedge.studies.sweep import sweep
    sweep("linear", "5,9", 2, overrides={SHORT!r}, jobs=2)
    print("no error")
except Exception as exc:
    print("error", type(exc).__name__)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout.split()
    assert out == ["error", "BrokenProcessPool"]


def test_loky_processes_and_dask_cluster_match_in_process(monkeypatch):
    distributed = pytest.importorskip("distributed")
    grid, seeds = "5,9", 2
    serial = without_timing(sweep("linear", grid, seeds, overrides=SHORT, jobs=1))
    loky = sweep("linear", grid, seeds, overrides=SHORT, jobs=2, backend="loky")
    xr.testing.assert_identical(without_timing(loky), serial)
    assert loky.attrs["backend"] == "loky" and loky.attrs["jobs"] == 2

    # a user's LocalCluster (2 workers, threads: fast to start) is used as it is
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        ds = sweep("linear", grid, seeds, overrides=SHORT, backend="dask")
        assert client.status == "running"  # ours: left open
    xr.testing.assert_identical(without_timing(ds), serial)

    # no client: the sweep starts its own LocalCluster of `jobs` workers and closes it
    started = []
    real_cluster = distributed.LocalCluster

    def threaded_cluster(**kw):
        started.append(kw)
        cluster = real_cluster(**{**kw, "processes": False})
        started.append(cluster)
        return cluster

    monkeypatch.setattr(distributed, "LocalCluster", threaded_cluster)
    ds = sweep("linear", grid, seeds, overrides=SHORT, jobs=2, backend="dask")
    assert started[0]["n_workers"] == 2 and started[0]["threads_per_worker"] == 1
    assert started[1].status.name == "closed"
    with pytest.raises(ValueError):
        distributed.default_client()
    xr.testing.assert_identical(without_timing(ds), serial)


# -------------------------------------------------------------------------------- Fig. 5b-c


def synthetic(medians, Ns=None):
    """A sweep whose per-N median over 4 seeds is exactly ``medians`` (one seed NaN)."""
    medians = np.asarray(medians, dtype=float)
    Ns = Ns if Ns is not None else 5 * np.arange(1, medians.size + 1)
    spread = np.array([0.9, 1.0, 1.1, np.nan])
    err = medians[:, None] * spread[None, :]
    dims = ("N", "seed")
    return xr.Dataset(
        {"normalized_control_error": (dims, err), "control_mse": (dims, err**2),
         "energy_pJ": (dims, 1e3 * np.sqrt(np.asarray(Ns))[:, None] * spread[None, :])},
        coords={"N": np.asarray(Ns), "seed": np.arange(4)}, attrs={"scenario": "synthetic"})


def test_region_boundary_and_reduction_known_answer():
    ds = synthetic([1.0, 0.6, 0.3, 0.2, 0.15, 0.104, 0.1, 0.1, 0.1])  # N = 5 ... 45
    assert plateau(ds) == pytest.approx(0.1)
    assert region_boundary(ds) == 30  # 0.104 is within 10 % of 0.1, 0.15 is not
    assert region_boundary(ds, tol=0.5) == 25
    assert region_boundary(ds, tol=0.01) == 35
    assert reduction(ds, "normalized_control_error", 5, 30) == pytest.approx(-0.896)
    assert reduction(ds, "control_mse", 5, 30) == pytest.approx(0.104**2 - 1)
    assert reduction(ds, "normalized_control_error", 30, 5) == pytest.approx(1 / 0.104 - 1)
    assert nearest_N(ds, 31) == 30 and nearest_N(ds, 1000) == 45 and nearest_N(ds, 0) == 5
    with pytest.raises(NeuroedgeError, match="N = 31 is not in the sweep's grid"):
        reduction(ds, "normalized_control_error", 5, 31)
    with pytest.raises(NeuroedgeError, match="no metric 'bogus'"):
        reduction(ds, "bogus", 5, 30)


def test_region_boundary_needs_every_larger_size_settled():
    # an early dip at N = 10 does not count: the curve rises again at N = 15
    ds = synthetic([1.0, 0.1, 0.5, 0.1, 0.1, 0.1])
    assert region_boundary(ds) == 20
    # a flat curve: no region 1
    assert region_boundary(synthetic([0.3] * 6)) == 5
    # NaN sizes are skipped; all NaN is an error
    ds = synthetic([1.0, 0.5, 0.1, 0.1, 0.1, 0.1])
    ds["normalized_control_error"][1, :] = np.nan
    assert region_boundary(ds) == 15
    ds["normalized_control_error"][:] = np.nan
    with pytest.raises(NeuroedgeError, match="no finite values"):
        region_boundary(ds)
    assert math.isnan(reduction(ds, "normalized_control_error", 5, 30))


def test_figures_from_synthetic_sweep(tmp_path):
    ds = synthetic([1.0, 0.6, 0.3, 0.2, 0.15, 0.104, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    for fig in (fig_error_vs_N, fig_energy_vs_N):
        p = fig(ds, tmp_path / f"{fig.__name__}.png")
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


# -------------------------------------------------------------------------------- CLI


def cli_app():
    app = typer.Typer()

    @app.callback()
    def root():  # keeps `sweep` a subcommand, as in cli/main.py
        pass

    return register(app)


def test_cli_sweep_writes_dataset_and_figures(tmp_path):
    out = tmp_path / "sw"
    res = CliRunner().invoke(cli_app(), [
        "sweep", "linear", "--N", "5,8", "--seeds", "2", "--set", "simulation.duration=0.3",
        "--jobs", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    for word in ("norm. control error", "spikes", "energy", "link duty cycle",
                 "region boundary N =", "N=5 -> N=8"):
        assert word in res.output
    assert (out / "sweep.nc").is_file() and len(os.listdir(out / "runs")) == 4
    for name in (FIG_ERROR, FIG_ENERGY):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    with xr.open_dataset(out / "sweep.nc", engine="scipy") as ds:
        assert dict(ds.sizes) == {"N": 2, "seed": 2}
    # again: everything is reused
    res = CliRunner().invoke(cli_app(), [
        "sweep", "linear", "--N", "5,8", "--seeds", "2", "--set", "simulation.duration=0.3",
        "--out", str(out)])
    assert res.exit_code == 0 and "0 runs computed, 4 reused" in res.output
    # --no-figures: the same numbers, no figure (in a new folder)
    res = CliRunner().invoke(cli_app(), [
        "sweep", "linear", "--N", "5,8", "--seeds", "2", "--set", "simulation.duration=0.3",
        "--out", str(tmp_path / "nofig"), "--no-figures"])
    assert res.exit_code == 0 and "(no figures: --no-figures)" in res.output
    assert "region boundary N =" in res.output and (tmp_path / "nofig" / "sweep.nc").is_file()
    assert not list((tmp_path / "nofig").glob("*.png"))


def test_cli_sweep_says_the_verdicts_and_exits_3_when_every_run_diverged(tmp_path):
    """dt = 1 s on the workbench: every run diverges. The sweep says so (verdict counts, a
    warning that the medians include them) and exits 3, as `run` does; sweep.nc holds each
    run's verdict. The figures stay of a sane size with a size whose every run failed."""
    out = tmp_path / "div"
    res = CliRunner().invoke(cli_app(), [
        "sweep", "linear", "--N", "5,8", "--seeds", "1", "--set", "simulation.dt=1",
        "--set", "simulation.duration=20", "--out", str(out)])
    assert res.exit_code == 3, res.output
    text = " ".join(res.output.split())
    assert "verdicts: diverged 2" in text and "2 of 2 runs diverged" in text
    with xr.open_dataset(out / "sweep.nc", engine="scipy") as ds:
        assert ds["verdict"].values.tolist() == [["diverged"], ["diverged"]]


def test_cli_sweep_whose_every_run_fails_is_an_error(tmp_path):
    res = CliRunner().invoke(cli_app(), [
        "sweep", "linear", "--N", "5,8", "--seeds", "1", "--set", "controller.R=[[1e-9]]",
        "--set", "simulation.duration=0.3", "--out", str(tmp_path / "f")])
    assert res.exit_code != 0
    assert isinstance(res.exception, NeuroedgeError)
    assert "every run of the sweep failed" in str(res.exception)


def test_sweep_figures_skip_a_size_whose_every_run_failed(tmp_path):
    """The largest N failed (NaN): the figure's labels are placed among the sizes that ran
    (a label at N = 2,000,000 made a 2-million-pixel-wide PNG, or raised)."""
    ds = synthetic([1.0, 0.6, 0.3, 0.2, 0.15, 0.104, 0.1, 0.1])
    ds = ds.assign_coords(N=np.r_[ds.N.values[:-1], 2_000_000])
    for k in ds.data_vars:
        if "N" in ds[k].dims:
            ds[k].loc[{"N": 2_000_000}] = np.nan
    for fig in (fig_error_vs_N, fig_energy_vs_N):
        p = fig(ds, tmp_path / f"{fig.__name__}.png")
        from matplotlib.image import imread

        assert imread(p).shape[1] < 2000


@pytest.mark.parametrize("args, match", [
    (["--N", "10:5:1", "--seeds", "2"], "start 10 is above stop 5"),
    (["--N", "5", "--seeds", "0"], "number of seeds must be >= 1"),
    (["--N", "5", "--seeds", "1", "--backend", "mpi"], "unknown backend"),
    (["--N", "5", "--seeds", "1", "--set", "nokey"], "--set expects KEY=VALUE"),
])
def test_cli_bad_input_raises_neuroedge_error(tmp_path, args, match):
    with pytest.raises(NeuroedgeError, match=match):
        cli_app()(args=["sweep", "linear", *args, "--out", str(tmp_path)],
                  standalone_mode=False)


def test_a_worker_validates_its_base_scenario_once_and_never_serves_another():
    """The runs of a sweep share their base scenario, validated once per process; a scenario
    that differs in any key (here its plant's x0) is validated on its own."""
    import copy

    from neuroedge.config.scenario import load_scenario
    from neuroedge.studies.sweep import store

    raw = load_scenario("linear").raw
    first = store._base_scenario(raw)
    assert store._base_scenario(copy.deepcopy(raw)) is first
    other = copy.deepcopy(raw)
    other["plant"]["x0"] = [1.0, 0.0]
    changed = store._base_scenario(other)
    assert changed is not first and changed.plant["x0"] != first.plant["x0"]
