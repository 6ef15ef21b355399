"""Parameter sweep over the network size N and the seed (seed section 4.1, Fig. 5b-c).

:func:`sweep` calls :func:`neuroedge.experiments.run.run` once for every pair (N, seed) of a
grid, in parallel through joblib (``loky`` processes, a dask cluster or ray), and gathers the
runs' summaries into one :class:`xarray.Dataset` with dimensions ``(N, seed)``.

With an output folder, every finished run is stored at once as ``out/runs/N{N}_seed{seed}.json``
(temp file + :func:`os.replace`), so an interrupted sweep resumes: a restart loads the stored
runs whose recorded scenario, overrides and ``compare_free`` match and runs only the rest. The
gathered dataset is written last, atomically, as ``out/sweep.nc`` (h5netcdf).

What each run changes
---------------------
``network.N`` and ``network.seed`` come from the grid. ``network.n_basis`` (``Nb``) follows
``N`` (it is set to ``N`` for every run) when the scenario, after the caller's overrides, has
``n_basis`` None or equal to its ``N``, and the caller did not set ``network.n_basis``
explicitly; otherwise ``Nb`` stays at the scenario's value for every N. The dataset's attribute
``n_basis_follows_N`` says which. ``compare_free`` (the obstacle-free twin run behind
``energy_increase_vs_free``) is on only when the scenario has obstacles. No figures are drawn.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from numbers import Integral
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from neuroedge.errors import NeuroedgeError
from neuroedge.experiments.scenario import Scenario, from_dict, load_scenario
from neuroedge.io import atomic_write

BACKENDS = ("loky", "dask", "ray")
RUN_FORMAT = "neuroedge-sweep-run/1"
#: Summary entries that are coordinates of the dataset, not data variables.
COORD_KEYS = ("N", "seed")
#: Data variables and attributes that measure time and differ between identical sweeps.
TIMING_METRICS = ("wall_s", "qp_mean_solve_time_s")
TIMING_ATTRS = ("wall_time_s", "run_time_s", "run_time_total_s", "runs_resumed",
                "runs_computed", "backend", "jobs", "created_utc")


class SweepWarning(UserWarning):
    """Stored runs that could not be reused (different scenario or overrides, unreadable)."""


# --------------------------------------------------------------------------------------------
# grids


def _int_token(tok: str, what: str, text: str) -> int:
    tok = tok.strip()
    if not tok:
        raise NeuroedgeError(f"{what} {text!r}: empty entry")
    try:
        return int(tok, 10)
    except ValueError:
        raise NeuroedgeError(f"{what} {text!r}: {tok!r} is not an integer") from None


def parse_grid(text: str | int | Sequence[int]) -> list[int]:
    """Parse a grid of network sizes.

    Parameters
    ----------
    text : str, int or sequence of int
        ``"5:100:5"`` (start:stop:step, the stop included when the steps reach it),
        ``"5,10,30"`` (a list) or a single integer (``"30"`` or ``30``). A sequence of
        integers is checked like a list.

    Returns
    -------
    list of int
        The sizes, ascending.

    Raises
    ------
    NeuroedgeError
        On a non-integer entry, step <= 0, start > stop, a size < 1, an empty grid or a size
        given twice; the message names the problem.
    """
    what = "N grid"
    if isinstance(text, bool):
        raise NeuroedgeError(f"{what}: expected integers, got {text!r}")
    if isinstance(text, Integral):
        values = [int(text)]
        text = str(text)
    elif isinstance(text, str):
        s = text.strip()
        if not s:
            raise NeuroedgeError(f"{what} is empty; give e.g. 5:100:5, 5,10,30 or 30")
        if ":" in s:
            parts = s.split(":")
            if len(parts) != 3:
                raise NeuroedgeError(
                    f"{what} {text!r}: a range is start:stop:step (three integers)")
            start, stop, step = (_int_token(p, what, text) for p in parts)
            if step <= 0:
                raise NeuroedgeError(f"{what} {text!r}: step must be > 0, got {step}")
            if start > stop:
                raise NeuroedgeError(f"{what} {text!r}: start {start} is above stop {stop}")
            values = list(range(start, stop + 1, step))
        else:
            values = [_int_token(p, what, text) for p in s.split(",")]
    else:
        try:
            items = list(text)
        except TypeError:
            raise NeuroedgeError(f"{what}: expected a string or integers, got {text!r}") from None
        values = []
        for v in items:
            if isinstance(v, bool) or not isinstance(v, Integral):
                raise NeuroedgeError(f"{what}: {v!r} is not an integer")
            values.append(int(v))
        text = ",".join(map(str, values))
    if not values:
        raise NeuroedgeError(f"{what} {text!r} is empty")
    bad = [v for v in values if v < 1]
    if bad:
        raise NeuroedgeError(f"{what} {text!r}: network sizes must be >= 1, got {bad[0]}")
    if len(set(values)) != len(values):
        dup = next(v for v in values if values.count(v) > 1)
        raise NeuroedgeError(f"{what} {text!r}: N = {dup} is given twice")
    return sorted(values)


def parse_seeds(seeds: int | Iterable[int]) -> list[int]:
    """The seeds of a sweep: ``range(seeds)`` for an integer, else the given distinct integers.

    Parameters
    ----------
    seeds : int or iterable of int
        A count (>= 1) or the seeds themselves (each >= 0, none twice).

    Returns
    -------
    list of int

    Raises
    ------
    NeuroedgeError
        On a count < 1, a negative or non-integer seed, a repeated seed or an empty list.
    """
    if isinstance(seeds, bool):
        raise NeuroedgeError(f"seeds must be a count or a list of integers, got {seeds!r}")
    if isinstance(seeds, Integral):
        if seeds < 1:
            raise NeuroedgeError(f"seeds: the number of seeds must be >= 1, got {seeds}")
        return list(range(int(seeds)))
    if isinstance(seeds, str):
        raise NeuroedgeError(f"seeds must be a count or a list of integers, got {seeds!r}")
    try:
        out = list(seeds)
    except TypeError:
        raise NeuroedgeError(
            f"seeds must be a count or a list of integers, got {seeds!r}") from None
    if not out:
        raise NeuroedgeError("seeds: the list of seeds is empty")
    for s in out:
        if isinstance(s, bool) or not isinstance(s, Integral) or s < 0:
            raise NeuroedgeError(f"seeds: {s!r} is not an integer >= 0")
    out = [int(s) for s in out]
    if len(set(out)) != len(out):
        raise NeuroedgeError(f"seeds: {next(s for s in out if out.count(s) > 1)} is given twice")
    return out


# --------------------------------------------------------------------------------------------
# one run


@dataclass(frozen=True)
class _Task:
    N: int
    seed: int
    overrides: dict

    @property
    def name(self) -> str:
        return run_file_name(self.N, self.seed)


def run_file_name(N: int, seed: int) -> str:
    """File name of one stored run: ``N{N}_seed{seed}.json``."""
    return f"N{N}_seed{seed}.json"


def _plain(v: Any) -> Any:
    """JSON-ready Python scalars (numpy scalars become Python ones)."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


def _canon(v: Any) -> str:
    return json.dumps(_plain(v), sort_keys=True, default=str)


def _run_one(raw: dict, N: int, seed: int, overrides: dict, compare_free: bool) -> dict:
    """Worker: one call of :func:`neuroedge.experiments.run.run`; the summary, not the data.

    A :class:`NeuroedgeError` (e.g. the plant diverging for one seed) is recorded as the run's
    ``error`` with an empty summary; any other exception propagates and stops the sweep.
    """
    # the package exports the function ``run`` under the module's name: fetch the module
    run = importlib.import_module("neuroedge.experiments.run").run
    t0 = time.perf_counter()
    try:
        res = run(from_dict(raw), overrides=overrides, compare_free=compare_free)
        summary, error = _plain(res.summary), None
    except NeuroedgeError as exc:
        summary, error = {}, str(exc)
    return {"N": N, "seed": seed, "summary": summary, "error": error,
            "run_time_s": time.perf_counter() - t0}


def _record(raw: dict, task: _Task, compare_free: bool, result: dict) -> dict:
    return {
        "format": RUN_FORMAT,
        "N": task.N,
        "seed": task.seed,
        "scenario": _plain(raw),
        "overrides": _plain(task.overrides),
        "compare_free": bool(compare_free),
        "error": result["error"],
        "run_time_s": result["run_time_s"],
        "finished_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "summary": result["summary"],
    }


def _store(runs_dir: Path, rec: dict) -> None:
    path = runs_dir / run_file_name(rec["N"], rec["seed"])
    text = json.dumps(rec, indent=1) + "\n"
    atomic_write(path, lambda p: Path(p).write_text(text))


def _load_stored(runs_dir: Path, raw: dict, tasks: list[_Task], compare_free: bool
                 ) -> tuple[dict, list[str]]:
    """Stored runs that match the sweep, and a reason for each stored run that does not."""
    found, stale = {}, []
    want_raw = _canon(raw)
    for t in tasks:
        path = runs_dir / t.name
        if not path.is_file():
            continue
        try:
            rec = json.loads(path.read_text())
            if not isinstance(rec, dict) or rec.get("format") != RUN_FORMAT:
                raise ValueError("not a neuroedge sweep run")
        except (OSError, ValueError) as exc:
            stale.append(f"{t.name}: unreadable ({exc})")
            continue
        if (rec.get("N"), rec.get("seed")) != (t.N, t.seed):
            stale.append(f"{t.name}: records N={rec.get('N')}, seed={rec.get('seed')}")
        elif _canon(rec.get("scenario")) != want_raw:
            stale.append(f"{t.name}: recorded for a different scenario")
        elif _canon(rec.get("overrides")) != _canon(t.overrides):
            stale.append(f"{t.name}: recorded with different overrides "
                         f"({_canon(rec.get('overrides'))})")
        elif bool(rec.get("compare_free")) != bool(compare_free):
            stale.append(f"{t.name}: recorded with compare_free={rec.get('compare_free')}")
        elif not isinstance(rec.get("summary"), dict):
            stale.append(f"{t.name}: has no summary")
        else:
            found[(t.N, t.seed)] = rec
    return found, stale


# --------------------------------------------------------------------------------------------
# backends


@contextlib.contextmanager
def _backend(backend: str, jobs: int):
    """Enter joblib's configuration for ``backend``; yield ``(n_jobs, streams)``.

    ``streams`` says whether the backend can hand back results as they complete
    (``return_as="generator_unordered"``); ray's joblib backend cannot.
    """
    from joblib import parallel_config

    if backend == "loky":
        with parallel_config(backend="loky", n_jobs=jobs):
            yield jobs, True
    elif backend == "dask":
        try:
            import distributed
        except ImportError:
            raise NeuroedgeError(
                "backend 'dask' needs dask.distributed: pip install 'neuroedge[dask]'") from None
        try:
            client, own = distributed.default_client(), None
        except ValueError:  # no client yet: a local cluster with `jobs` single-threaded workers
            import logging

            cluster = distributed.LocalCluster(
                n_workers=jobs, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR)
            client = distributed.Client(cluster, set_as_default=False)
            own = cluster
        try:
            with parallel_config(backend="dask", client=client):
                yield -1, True
        finally:
            if own is not None:
                client.close()
                own.close()
    elif backend == "ray":
        try:
            import ray
            from ray.util.joblib import register_ray
        except ImportError:
            raise NeuroedgeError(
                "backend 'ray' needs ray, which is not installed: "
                "pip install 'neuroedge[ray]'") from None
        register_ray()
        started = not ray.is_initialized()
        if started:
            ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False)
        try:
            with parallel_config(backend="ray", n_jobs=jobs):
                yield jobs, False
        finally:
            if started:
                ray.shutdown()
    else:
        raise NeuroedgeError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")


def _execute(raw: dict, tasks: list[_Task], compare_free: bool, jobs: int, backend: str,
             on_result: Callable[[_Task, dict], None]) -> None:
    """Run ``tasks``; call ``on_result`` in this process as each one finishes."""
    if not tasks:
        if backend not in BACKENDS:
            raise NeuroedgeError(
                f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
        return
    by_key = {(t.N, t.seed): t for t in tasks}
    if backend == "loky" and jobs == 1:  # in this process, in order
        for t in tasks:
            on_result(t, _run_one(raw, t.N, t.seed, t.overrides, compare_free))
        return
    from joblib import Parallel, delayed

    # the largest networks first: the long runs start early and the short ones fill the tail
    order = sorted(tasks, key=lambda t: -t.N)
    calls = [delayed(_run_one)(raw, t.N, t.seed, t.overrides, compare_free) for t in order]
    with _backend(backend, jobs) as (n_jobs, streams):
        if streams:
            gen = Parallel(n_jobs=n_jobs, return_as="generator_unordered")(calls)
            try:
                for res in gen:
                    on_result(by_key[(res["N"], res["seed"])], res)
            finally:
                gen.close()  # on an exception: cancel what has not started
        else:  # store after every chunk of a few runs per worker
            chunk = max(1, n_jobs) * 4
            with Parallel(n_jobs=n_jobs) as par:
                for i in range(0, len(calls), chunk):
                    for res in par(calls[i:i + chunk]):
                        on_result(by_key[(res["N"], res["seed"])], res)


# --------------------------------------------------------------------------------------------
# the sweep


def sweep_overrides(scn: Scenario, overrides: dict | None = None) -> tuple[dict, bool]:
    """The caller's overrides, checked, and whether ``network.n_basis`` follows ``N``.

    Parameters
    ----------
    scn : Scenario
        The scenario before the overrides.
    overrides : dict, optional
        Dotted keys; ``network.N`` and ``network.seed`` are not allowed (the grid sets them).

    Returns
    -------
    overrides : dict
    follows : bool
        True when ``Nb`` is set to ``N`` in every run (see the module docstring).
    """
    overrides = dict(overrides or {})
    for key in ("network.N", "network.seed"):
        if key in overrides:
            raise NeuroedgeError(
                f"{key} is set by the sweep's grid; do not give it as an override")
    base = scn.with_overrides(overrides) if overrides else scn
    nb = base.network.n_basis
    follows = "network.n_basis" not in overrides and (nb is None or nb == base.network.N)
    return overrides, follows


def sweep(
    scenario: Scenario | str | Path,
    N: str | int | Sequence[int],
    seeds: int | Sequence[int],
    overrides: dict | None = None,
    jobs: int = 1,
    backend: str = "loky",
    out: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    *,
    log: Callable[[str], None] | None = None,
) -> xr.Dataset:
    """Run a scenario for every network size N and seed; gather the summaries.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A scenario, a built-in name (``"linear"``) or a TOML file.
    N : str, int or sequence of int
        The network sizes, see :func:`parse_grid` (``"5:100:5"``, ``"5,10,30"``, ``30``).
    seeds : int or sequence of int
        ``range(seeds)`` for an integer, else the seeds themselves (``network.seed``).
    overrides : dict, optional
        Dotted scenario keys applied to every run (``{"simulation.duration": 0.5}``); not
        ``network.N`` or ``network.seed``. ``network.n_basis`` follows N unless it is given
        here or the scenario fixes it to a value other than its N (module docstring).
    jobs : int
        Parallel workers (``-1``: one per CPU). ``loky`` with ``jobs = 1`` runs in this
        process. With ``dask`` and an existing :class:`distributed.Client`, the client's
        workers are used and ``jobs`` only sizes the LocalCluster started when there is none.
    backend : {"loky", "dask", "ray"}
        joblib backend. ``dask`` uses the current distributed client or starts a LocalCluster
        of ``jobs`` single-threaded worker processes (closed at the end); ``ray`` uses ray's
        joblib backend (``pip install 'neuroedge[ray]'``); with ray, runs are stored after
        every chunk of ``4 * jobs`` runs instead of one by one.
    out : str or Path, optional
        Folder for ``runs/N{N}_seed{seed}.json`` (one per finished run; matching stored runs
        are reused, others are run again) and ``sweep.nc``. None: nothing is written and
        nothing is resumed.
    progress : callable, optional
        ``progress(n_done, n_total)``, called once at the start (``n_done`` = runs reused)
        and after every finished run (its file is stored before the call). An exception from
        it stops the sweep; the runs stored so far are kept.
    log : callable, optional
        ``log(message)`` for what the sweep reuses and redoes; default: a
        :class:`SweepWarning` for stored runs that do not match, nothing otherwise.

    Returns
    -------
    xarray.Dataset
        Dimensions ``(N, seed)``; one float variable per numeric summary metric (ints and
        bools as floats, NaN where a run lacks the metric or failed). Attributes: ``scenario``,
        ``scenario_toml_json``, ``overrides`` (JSON), ``grid_N``, ``grid_seed``,
        ``n_basis_follows_N``, ``compare_free``, ``failed_runs`` (JSON list), ``wall_time_s``
        (this call), ``run_time_s`` (per run, flattened N-major: ``[iN * n_seed + iseed]``;
        reused runs keep the time they took), ``run_time_total_s``, ``runs_resumed``,
        ``runs_computed``, ``backend``, ``jobs``.

    Raises
    ------
    NeuroedgeError
        A bad grid, seed list, override, backend or job count (before anything runs).
    """
    t_start = time.perf_counter()
    grid_N = parse_grid(N)
    grid_seed = parse_seeds(seeds)
    if isinstance(jobs, bool) or not isinstance(jobs, Integral) or (jobs < 1 and jobs != -1):
        raise NeuroedgeError(f"jobs must be an integer >= 1 (or -1: all CPUs), got {jobs!r}")
    jobs = int(os.cpu_count() or 1) if jobs == -1 else int(jobs)
    if backend not in BACKENDS:
        raise NeuroedgeError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    user, follows = sweep_overrides(scn, overrides)
    compare_free = bool(scn.with_overrides(user).obstacles) if user else bool(scn.obstacles)
    raw = scn.raw
    tasks = []
    for n in grid_N:
        for s in grid_seed:
            ovr = {**user, "network.N": n, "network.seed": s}
            if follows:
                ovr["network.n_basis"] = n
            tasks.append(_Task(n, s, ovr))
    for n in grid_N:  # validate every size before anything runs
        scn.with_overrides(tasks[grid_N.index(n) * len(grid_seed)].overrides)

    say = log or (lambda msg: None)
    records: dict[tuple[int, int], dict] = {}
    runs_dir = None
    if out is not None:
        out = Path(out)
        runs_dir = out / "runs"
        runs_dir.mkdir(parents=True, exist_ok=True)
        records, stale = _load_stored(runs_dir, raw, tasks, compare_free)
        if stale:
            msg = (f"{len(stale)} stored run(s) in {runs_dir} do not match this sweep and are "
                   f"run again: " + "; ".join(stale[:3]) + ("; ..." if len(stale) > 3 else ""))
            if log is None:
                warnings.warn(msg, SweepWarning, stacklevel=2)
            else:
                log(msg)
        if records:
            say(f"resuming: {len(records)} of {len(tasks)} runs already stored in {runs_dir}")
    n_resumed = len(records)
    todo = [t for t in tasks if (t.N, t.seed) not in records]
    total = len(tasks)
    if progress is not None:
        progress(len(records), total)

    def on_result(task: _Task, result: dict) -> None:
        rec = _record(raw, task, compare_free, result)
        if runs_dir is not None:
            _store(runs_dir, rec)
        records[(task.N, task.seed)] = rec
        if progress is not None:
            progress(len(records), total)

    _execute(raw, todo, compare_free, jobs, backend, on_result)

    ds = _gather(records, grid_N, grid_seed)
    failed = [{"N": k[0], "seed": k[1], "error": r["error"]}
              for k, r in sorted(records.items()) if r.get("error")]
    run_times = np.array([records[(n, s)]["run_time_s"] for n in grid_N for s in grid_seed],
                         dtype=float)
    ds.attrs.update({
        "title": f"neuroedge sweep of {scn.name} over N and seed",
        "scenario": scn.name,
        "scenario_toml_json": _canon(raw),
        "overrides": _canon(user),
        "grid_N": np.array(grid_N, dtype=np.int64),
        "grid_seed": np.array(grid_seed, dtype=np.int64),
        "n_basis_follows_N": int(follows),
        "compare_free": int(compare_free),
        "failed_runs": json.dumps(failed),
        "runs_resumed": n_resumed,
        "runs_computed": len(todo),
        "backend": backend,
        "jobs": jobs,
        "run_time_s": run_times,
        "run_time_s_layout": "flattened N-major: index = iN * n_seed + iseed",
        "run_time_total_s": float(run_times.sum()),
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    })
    ds.attrs["wall_time_s"] = time.perf_counter() - t_start
    if out is not None:
        atomic_write(out / "sweep.nc", lambda p: ds.to_netcdf(p, engine="h5netcdf"))
    return ds


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | bool | np.number | np.bool_)


def _gather(records: dict, grid_N: list[int], grid_seed: list[int]) -> xr.Dataset:
    """One float variable per numeric summary metric, NaN where missing."""
    names: list[str] = []
    kinds: dict[str, str] = {}
    for n in grid_N:
        for s in grid_seed:
            for k, v in records[(n, s)]["summary"].items():
                if k in COORD_KEYS or not _is_number(v):
                    continue
                if k not in kinds:
                    names.append(k)
                    kinds[k] = "bool" if isinstance(v, bool | np.bool_) else "number"
    iN = {n: i for i, n in enumerate(grid_N)}
    iS = {s: j for j, s in enumerate(grid_seed)}
    data = {k: np.full((len(grid_N), len(grid_seed)), np.nan) for k in names}
    for (n, s), rec in records.items():
        if n not in iN or s not in iS:
            continue
        for k, v in rec["summary"].items():
            if k in data and _is_number(v):
                data[k][iN[n], iS[s]] = float(v)
    variables = {}
    for k in names:
        attrs = {"summary_key": k}
        if kinds[k] == "bool":
            attrs["flag"] = "1 = true, 0 = false"
        variables[k] = (("N", "seed"), data[k], attrs)
    return xr.Dataset(
        variables,
        coords={"N": ("N", np.array(grid_N, dtype=np.int64), {"long_name": "neurons"}),
                "seed": ("seed", np.array(grid_seed, dtype=np.int64),
                         {"long_name": "network.seed"})},
    )


def without_timing(ds: xr.Dataset) -> xr.Dataset:
    """The dataset without what measures time (for comparing two sweeps of the same grid).

    Drops the variables in :data:`TIMING_METRICS` and the attributes in :data:`TIMING_ATTRS`.
    """
    out = ds.drop_vars([v for v in TIMING_METRICS if v in ds.data_vars])
    out.attrs = {k: v for k, v in ds.attrs.items() if k not in TIMING_ATTRS}
    return out


def median_over_seeds(ds: xr.Dataset, metric: str) -> xr.DataArray:
    """Median of ``metric`` over the seeds, per N (NaN seeds ignored)."""
    if metric not in ds.data_vars:
        raise NeuroedgeError(f"the sweep has no metric {metric!r}")
    vals = ds[metric].values
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows
        med = np.nanmedian(vals, axis=1) if vals.size else np.array([])
    return xr.DataArray(med, coords={"N": ds.N.values}, dims=("N",), name=metric)
