"""Parameter sweep over the network size N and the seed (seed section 4.1, Fig. 5b-c).

:func:`sweep` calls :func:`neuroedge.sim.run` once for every pair (N, seed) of a
grid, in parallel (local processes, forked from this one where it can fork and runs no other
thread, else joblib's ``loky``; a dask cluster or ray), and gathers the
runs' summaries into one :class:`xarray.Dataset` with dimensions ``(N, seed)``.

With an output folder, every finished run is stored at once as ``out/runs/N{N}_seed{seed}.json``
(temp file + :func:`os.replace`), so an interrupted sweep resumes: a restart loads the stored
runs whose recorded scenario, overrides and ``compare_free`` match and runs only the rest. The
gathered dataset is written last, atomically, as ``out/sweep.nc``: netCDF3 (SciPy's writer), a
table of a few numbers per run that any netCDF reader opens, written in 15 ms where HDF5 (one
dataset per metric) took 0.2-0.5 s (N and seed are stored as int32).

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

import json
import os
import time
import warnings
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from numbers import Integral
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from neuroedge.config.scenario import Scenario, check_owned, load_scenario
from neuroedge.errors import NeuroedgeError
from neuroedge.io import atomic_write
from neuroedge.studies.sweep.backends import BACKENDS, _execute, check_backend
from neuroedge.studies.sweep.grid import parse_grid, parse_seeds
from neuroedge.studies.sweep.store import (
    RUN_FORMAT,
    _canon,
    _load_stored,
    _record,
    _store,
    _Task,
    run_file_name,
)

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["BACKENDS", "RUN_FORMAT", "SweepWarning", "parse_grid", "parse_seeds",
           "run_file_name", "sweep", "sweep_overrides", "without_timing"]
#: Summary entries that are coordinates of the dataset, not data variables.
COORD_KEYS = ("N", "seed")
#: Data variables and attributes that measure time and differ between identical sweeps.
TIMING_METRICS = ("wall_s", "qp_mean_solve_time_s")
TIMING_ATTRS = ("wall_time_s", "run_time_s", "run_time_total_s", "runs_resumed",
                "runs_computed", "backend", "jobs", "created_utc")


class SweepWarning(UserWarning):
    """Stored runs that could not be reused (different scenario or overrides, unreadable)."""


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
    check_owned(overrides, {"network.N": "its grid (--N)", "network.seed": "its grid (--seeds)"},
                "the sweep")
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
        process; with more, the workers are forked from this process when it can fork and
        runs no other thread (they start with neuroedge imported and its kernels loaded: about
        1 s less for a sweep started from the command line), else joblib's loky processes.
        With ``dask`` and an existing :class:`distributed.Client`, the client's workers are
        used and ``jobs`` only sizes the LocalCluster started when there is none.
    backend : {"loky", "dask", "ray"}
        joblib backend. ``dask`` uses the current distributed client or starts a LocalCluster
        of ``jobs`` single-threaded worker processes (closed at the end); ``ray`` uses ray's
        joblib backend (``pip install 'neuroedge[ray]'``); with ray, runs are stored after
        every chunk of ``4 * jobs`` runs instead of one by one.
    out : str or Path, optional
        Folder for ``runs/N{N}_seed{seed}.json`` (one per finished run; matching stored runs
        are reused, others are run again: another scenario or overrides, a failed run, a
        summary that does not match its checksum) and ``sweep.nc``. None: nothing is written and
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
        bools as floats, NaN where a run lacks the metric or failed), and the coordinate
        ``verdict`` (N, seed): each run's verdict, ``error`` where it raised (a median hides a
        diverged run; this does not). Attributes: ``scenario``,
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
    check_backend(backend)
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    user, follows = sweep_overrides(scn, overrides)
    base = scn.with_overrides(user) if user else scn  # every run's scenario, but N and seed
    if len(grid_N) > 1 and base.network_config == "auto":  # (one N: faults on auto)
        raise NeuroedgeError(
            "a sweep over N needs network.config = 'manual': under 'auto' the cloud chooses "
            "N, so every size would run the same network (sweep one N over seeds, or set "
            "network.config = 'manual')")
    compare_free = bool(base.obstacles)
    raw = scn.raw
    tasks = []
    auto = base.network_config == "auto"  # the cloud chooses N: the one size is not set
    for n in grid_N:
        for s in grid_seed:
            ovr = {**user, "network.seed": s} if auto else {**user, "network.N": n,
                                                             "network.seed": s}
            if follows and not auto:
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
        "neuroedge_version": _version(),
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
        atomic_write(out / "sweep.nc", lambda p: ds.to_netcdf(p, engine="scipy"))
    return ds


def _version() -> str:
    from neuroedge import __version__

    return __version__


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | bool | np.number | np.bool_)


def _gather(records: dict, grid_N: list[int], grid_seed: list[int]) -> xr.Dataset:
    """One float variable per numeric summary metric, NaN where missing."""
    names: list[str] = []
    kinds: dict[str, str] = {}
    for n in grid_N:
        for s in grid_seed:
            summary = records[(n, s)]["summary"]
            undefined = set(summary.get("nonfinite_metrics") or ())  # numbers that were NaN
            for k, v in summary.items():
                if k in COORD_KEYS or not (_is_number(v) or k in undefined):
                    continue
                if k not in kinds:
                    names.append(k)
                    kinds[k] = "bool" if isinstance(v, bool | np.bool_) else "number"
    import xarray as xr  # here, not at import: xarray (and dask, when installed) take ~0.7 s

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
        attrs = {"summary_key": k, "long_name": k.replace("_", " ")}
        for unit in ("pJ", "J", "s", "m"):  # the summary's keys end in their unit
            if k.endswith(f"_{unit}"):
                attrs.update(units=unit, long_name=k[:-len(unit) - 1].replace("_", " "))
                break
        if kinds[k] == "bool":
            attrs["flag"] = "1 = true, 0 = false"
        variables[k] = (("N", "seed"), data[k], attrs)
    # each run's verdict ("error" for a run that raised, "" for none): a median of metrics
    # hides a diverged or degraded run, this does not
    verdicts = np.full((len(grid_N), len(grid_seed)), "", dtype=object)
    for (n, s), rec in records.items():
        if n in iN and s in iS:
            verdicts[iN[n], iS[s]] = ("error" if rec.get("error") else
                                      str(rec["summary"].get("verdict", "")))
    return xr.Dataset(
        variables,
        coords={"verdict": (("N", "seed"), verdicts.astype(str),
                            {"long_name": "the run's verdict (error: the run raised)"}),
                "N": ("N", np.array(grid_N, dtype=np.int64), {"long_name": "neurons"}),
                "seed": ("seed", np.array(grid_seed, dtype=np.int64),
                         {"long_name": "network.seed"})},
    )


def without_timing(ds: xr.Dataset) -> xr.Dataset:
    """The dataset without what measures time (for comparing two sweeps of the same grid).

    Drops the variables in :data:`TIMING_METRICS` and the attributes in :data:`TIMING_ATTRS`.

    Parameters
    ----------
    ds : xarray.Dataset

    Returns
    -------
    xarray.Dataset
    """
    out = ds.drop_vars([v for v in TIMING_METRICS if v in ds.data_vars])
    out.attrs = {k: v for k, v in ds.attrs.items() if k not in TIMING_ATTRS}
    return out
