"""The reading search: which reading of the seed reproduces its claims.

The seed leaves open choices that its figures depend on (:data:`neuroedge.config.readings.AXES`:
the network's step, what a spike adds to r, the spike rule, the decoder's "covariance", the
feedback gain, the schedule, when the plant reads u_hat) and does not say what its "normalized
tracking error" measures (:data:`METRICS`). This study runs the linear workbench under every
reading of a grid of those axes, scores each against the seed's 16 workbench claims
(:func:`neuroedge.studies.reproduce.workbench_claims`; every claim about N as the median over
at least 5 seeds) for every meaning of the error, and keeps the results as a labelled dataset.
It also runs the three rendezvous scenarios under a few readings (spikes; the energy increase
with an obstacle).

Run it with ``neuroedge readings`` or ``python -m neuroedge.studies.readings``. It is resumable:
the readings already in ``OUT/readings.json`` are not run again.
"""

from __future__ import annotations

import argparse
import itertools
import time
from concurrent.futures import as_completed
from pathlib import Path

import numpy as np

from neuroedge.config.readings import AXES, READINGS, label, reading_overrides
from neuroedge.config.scenario import load_scenario
from neuroedge.errors import NeuroedgeError
from neuroedge.io import write_json
from neuroedge.studies.reproduce import (
    FIG5B_METRICS,
    K_C_SEED,
    QUICK_GRID,
    RENDEZVOUS,
    SEED_CHECK,
    SEED_INCREASE,
    SEED_SPIKES,
    WB_SEEDS,
    _executor,
    workbench_claims,
    workbench_runs,
)

#: what the seed's "normalized tracking error" may measure: name -> summary key
METRICS = {"control": "normalized_control_error", "applied": "normalized_control_error_applied",
           "mse": "control_mse", "state": "state_deviation_rel"}
assert set(METRICS.values()) == set(FIG5B_METRICS)
#: the default grid: the three axes behind the figures and the decoder's reading (16)
GRID = {"spike_rule": ("scenario", "capped"), "schedule": ("scenario", "gated"),
        "plant_reads": ("start", "end"), "decoder": ("variance", "std")}
#: the workbench claims a reading is scored on (their count)
N_WORKBENCH_CLAIMS = 16


def readings_of(grid: dict) -> list[dict]:
    """Every reading of a grid (axis -> values), axes in :data:`AXES` order.

    Parameters
    ----------
    grid : dict
        Axis -> sequence of values.

    Returns
    -------
    list of dict
    """
    for axis, values in grid.items():
        if axis not in AXES:
            raise NeuroedgeError(f"unknown reading axis {axis!r}; axes: {', '.join(AXES)}")
        for v in values:
            if v not in AXES[axis]:
                raise NeuroedgeError(f"reading axis {axis!r} has no value {v!r}")
    axes = [a for a in AXES if a in grid]
    return [dict(zip(axes, vs, strict=True)) for vs in itertools.product(*(grid[a] for a in axes))]


def score_reading(reading: dict, seeds: int = WB_SEEDS, grid=QUICK_GRID) -> dict:
    """Run the workbench under ``reading`` and score it on the 16 workbench claims, once per
    meaning of the error (:data:`METRICS`).

    Parameters
    ----------
    reading : dict
        Axis -> value.
    seeds : int
        Seeds of every claim about N.
    grid : sequence of int
        The N-sweep's sizes.

    Returns
    -------
    dict
        ``reading``, ``label``, ``overrides`` and ``scores[metric] = {"reproduced": n,
        "claims": {claim: (verdict, measured value)}}``, ``seconds``.
    """
    t0 = time.perf_counter()
    base = {"reading": reading, "label": label(reading),
            "overrides": reading_overrides(reading, load_scenario("linear"))}
    try:
        wb = workbench_runs(reading, grid=grid, seeds=seeds, plans=("seed",))
    except Exception as exc:  # noqa: BLE001 - a reading whose runs fail scores nothing
        return {**base, "error": f"{type(exc).__name__}: {exc}",
                "scores": {m: {"reproduced": 0, "distance": 1.0, "claims": {}}
                           for m in METRICS}, "seconds": time.perf_counter() - t0}
    scores = {}
    for name, key in METRICS.items():
        C = workbench_claims(wb, K_C_SEED, key)
        scores[name] = {"reproduced": sum(c["verdict"] == "reproduced" for c in C),
                        "distance": distance(C),
                        "claims": {c["claim"]: (c["verdict"], c["measured_value"],
                                                (c.get("spread") or {}).get("min"),
                                                (c.get("spread") or {}).get("max"))
                                   for c in C}}
    return {**base, "scores": scores, "seconds": time.perf_counter() - t0}


def distance(claims: list[dict]) -> float:
    """How far a reading's claims are from the seed's numbers, the tie-break between readings
    that reproduce as many claims: the mean over the claims with a number of
    ``min(1, |log10(ours / seed)|)`` per element (1 for a sign change or nothing measured).

    Parameters
    ----------
    claims : list of dict

    Returns
    -------
    float
    """
    d = []
    for c in claims:
        sv, mv = c["seed_value"], c["measured_value"]
        if isinstance(sv, str):
            continue
        for a, b in zip(np.ravel(sv), np.ravel(mv if mv is not None else np.nan), strict=False):
            ok = np.isfinite(b) and a * b > 0
            d.append(min(1.0, abs(float(np.log10(b / a)))) if ok else 1.0)
    return float(np.mean(d)) if d else float("nan")


def _rendezvous_job(name: str, reading: dict) -> dict:
    """One rendezvous run under ``reading`` (the seed's check): its spikes and energy."""
    from neuroedge.sim import run

    s = run(name, reading=reading, overrides=dict(SEED_CHECK), compare_free=False).summary
    return {"scenario": name, "reading": reading, "label": label(reading),
            "spikes": int(s["spikes"]), "energy_pJ": float(s["energy_pJ"]),
            "normalized_control_error": float(s["normalized_control_error"]),
            "link_duty_cycle": float(s["link_duty_cycle"])}


def rendezvous_readings() -> list[dict]:
    """The readings the rendezvous is run under: text, figures, and figures with each of its
    axes put back to the scenario's value.

    Returns
    -------
    list of dict
    """
    fig = READINGS["figures"]
    out = [{}, dict(fig)]
    for axis in fig:
        out.append({a: v for a, v in fig.items() if a != axis})
    return out


def search(out: Path, grid: dict | None = None, seeds: int = WB_SEEDS, jobs: int = 1,
           rendezvous: bool = True, progress=print, wide: bool = False) -> dict:
    """Run the reading search; write ``out/readings.json`` (resumable), ``out/readings.nc``
    and ``out/rendezvous.json``.

    Parameters
    ----------
    out : Path
        Output folder (created).
    grid : dict, optional
        Axis -> values (default :data:`GRID`; :data:`WIDE` for the wide one).
    seeds : int
        Seeds of every claim about N (>= 5).
    jobs : int
        Worker processes (-1: one per CPU).
    rendezvous : bool
        Also run the three rendezvous scenarios under :func:`rendezvous_readings`.
    progress : callable
        ``progress(line)``.
    wide : bool
        Then widen: score the readings one axis away from the grid's best (:func:`widen`).

    Returns
    -------
    dict
        ``workbench`` (one record per reading, see :func:`score_reading`), ``best``
        (the best reading per metric), ``rendezvous`` (records), ``dataset`` (xarray).
    """
    import os

    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 5:
        raise NeuroedgeError(f"seeds must be an integer >= 5 (every claim about N), got {seeds!r}")
    if jobs == -1:
        jobs = os.cpu_count() or 1
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise NeuroedgeError(f"jobs must be an integer >= 1 (or -1: one per CPU), got {jobs!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    todo = readings_of(grid or GRID)
    store = out / "readings.json"
    import json

    done = {r["label"]: r for r in (json.loads(store.read_text()) if store.is_file() else [])
            if r.get("seeds") == seeds and "distance" in r["scores"]["control"]}
    left = [r for r in todo if label(r) not in done]
    progress(f"{len(todo)} readings, {len(todo) - len(left)} already in {store}, "
             f"{len(left)} to run with {seeds} seeds, {jobs} job(s)")
    pool = _executor(jobs)
    try:
        futs = {pool.submit(score_reading, r, seeds): r for r in left}
        for f in as_completed(futs):
            rec = {**f.result(), "seeds": seeds}
            done[rec["label"]] = rec
            write_json(store, list(done.values()))
            progress(f"  {rec['label']}: " + ", ".join(
                f"{m} {v['reproduced']}/{N_WORKBENCH_CLAIMS}" for m, v in rec["scores"].items())
                + f" ({rec['seconds']:.1f} s)")
        rv = []
        if rendezvous:
            rstore = out / "rendezvous.json"
            rdone = {(r["scenario"], r["label"]): r for r in (
                json.loads(rstore.read_text()) if rstore.is_file() else [])}
            jobs_ = [(n, r) for r in rendezvous_readings() for n in RENDEZVOUS
                     if (n, label(r)) not in rdone]
            progress(f"rendezvous: {len(jobs_)} runs to go")
            rf = [pool.submit(_rendezvous_job, n, r) for n, r in jobs_]
            for f in as_completed(rf):
                rec = f.result()
                rdone[(rec["scenario"], rec["label"])] = rec
                write_json(rstore, list(rdone.values()))
                progress(f"  {rec['scenario']}, {rec['label']}: {rec['spikes']} spikes")
            rv = rendezvous_table(list(rdone.values()))
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    if wide:
        extra = widen([done[label(r)] for r in todo], grid or GRID)
        new = [r for r in extra if label(r) not in done]
        progress(f"widening around the best reading: {len(new)} readings, one axis changed")
        pool = _executor(jobs)
        try:
            for f in as_completed([pool.submit(score_reading, r, seeds) for r in new]):
                rec = {**f.result(), "seeds": seeds}
                done[rec["label"]] = rec
                write_json(store, list(done.values()))
                progress(f"  {rec['label']}: " + ", ".join(
                    f"{m} {v['reproduced']}/{N_WORKBENCH_CLAIMS}"
                    for m, v in rec["scores"].items()))
        finally:
            pool.shutdown()
        todo = todo + extra
    wanted = {label(r) for r in todo}
    records = [done[k] for k in sorted(done) if k in wanted]
    ds = to_dataset(records)
    ds.to_netcdf(out / "readings.nc", engine="scipy")
    best = best_readings(records)
    write_json(out / "best.json", best)
    return {"workbench": records, "best": best, "rendezvous": rv, "dataset": ds}


def widen(records: list[dict], grid: dict) -> list[dict]:
    """The readings one axis away from the best of ``records`` (control error), over every
    value of :data:`AXES` the grid did not try: a coordinate step beyond the grid.

    Parameters
    ----------
    records : list of dict
        The grid's scored readings.
    grid : dict
        The grid they come from.

    Returns
    -------
    list of dict
    """
    best = best_readings(records)["control"]["reading"]
    out = []
    for axis, values in AXES.items():
        for v in values:
            if v in grid.get(axis, (next(iter(values)),)):
                continue
            r = {**best, axis: v}
            out.append({a: r[a] for a in AXES if a in r})
    return out


def best_readings(records: list[dict]) -> dict:
    """The reading with the most workbench claims reproduced, per metric (ties: the
    smallest :func:`distance` to the seed's numbers, then the fewest axes changed).

    Parameters
    ----------
    records : list of dict

    Returns
    -------
    dict
        ``metric -> {"label", "reading", "reproduced"}``.
    """
    out = {}
    for m in METRICS:
        def key(r, m=m):
            changed = sum(v != next(iter(AXES[a])) for a, v in r["reading"].items())
            return (-r["scores"][m]["reproduced"], round(r["scores"][m]["distance"], 6),
                    changed, r["label"])

        b = min(records, key=key)
        out[m] = {"label": b["label"], "reading": b["reading"],
                  "reproduced": b["scores"][m]["reproduced"],
                  "distance": b["scores"][m]["distance"]}
    return out


def rendezvous_table(records: list[dict]) -> list[dict]:
    """Per reading: the three scenarios' spikes against the seed's, and the energy increase
    of each obstacle run over the obstacle-free run of the same reading.

    Parameters
    ----------
    records : list of dict
        From the rendezvous runs.

    Returns
    -------
    list of dict
    """
    by = {}
    for r in records:
        by.setdefault(r["label"], {})[r["scenario"]] = r
    rows = []
    for lab, runs in by.items():
        if set(runs) != set(RENDEZVOUS):
            continue
        row = {"reading": lab}
        for n, short in zip(RENDEZVOUS, ("free", "static", "moving"), strict=True):
            row[f"{short} spikes (seed {SEED_SPIKES[n]})"] = runs[n]["spikes"]
        free = runs["rendezvous"]["energy_pJ"]
        for n, short in (("rendezvous-static", "static"), ("rendezvous-moving", "moving")):
            row[f"{short} energy +% (seed {100 * SEED_INCREASE[n]:.1f})"] = 100 * (
                runs[n]["energy_pJ"] / free - 1)
        row["duty cycle"] = runs["rendezvous"]["link_duty_cycle"]
        rows.append(row)
    return rows


def to_dataset(records: list[dict]):
    """The search as an xarray dataset: dimensions ``reading``, ``metric``, ``claim``; the
    axes' values as coordinates of ``reading``.

    Parameters
    ----------
    records : list of dict

    Returns
    -------
    xarray.Dataset
    """
    import xarray as xr

    labels = [r["label"] for r in records]
    metrics = list(METRICS)
    claims = next((list(r["scores"][metrics[0]]["claims"]) for r in records
                   if r["scores"][metrics[0]]["claims"]), [])
    n_rep = np.array([[r["scores"][m]["reproduced"] for m in metrics] for r in records])
    dist = np.array([[r["scores"][m]["distance"] for m in metrics] for r in records])
    ok = np.array([[[r["scores"][m]["claims"].get(c, ("",))[0] == "reproduced" for c in claims]
                    for m in metrics] for r in records], dtype=np.int8)

    def value(v):
        v = v[1] if v else None
        if isinstance(v, list):
            v = v[0]
        return float(v) if isinstance(v, int | float) else np.nan

    val = np.array([[[value(r["scores"][m]["claims"].get(c)) for c in claims]
                     for m in metrics] for r in records])
    coords = {"reading": labels, "metric": metrics, "claim": claims}
    for axis in AXES:
        coords[axis] = ("reading", [r["reading"].get(axis, next(iter(AXES[axis])))
                                    for r in records])
    ds = xr.Dataset({"reproduced": (("reading", "metric"), n_rep),
                     "distance": (("reading", "metric"), dist),
                     "claim_reproduced": (("reading", "metric", "claim"), ok),
                     "measured": (("reading", "metric", "claim"), val)}, coords=coords)
    ds.attrs["description"] = ("The reading search of neuroedge: the seed's 16 workbench "
                               "claims under each reading of the axes it leaves open")
    ds.attrs["seeds"] = int(records[0]["seeds"]) if records else 0
    return ds


def main(argv: list[str] | None = None) -> int:
    """``python -m neuroedge.studies.readings``: the same search as ``neuroedge readings``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: the command line's).

    Returns
    -------
    int
        The exit code.
    """
    ap = argparse.ArgumentParser(prog="python -m neuroedge.studies.readings",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/readings"))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=WB_SEEDS)
    ap.add_argument("--wide", action="store_true",
                    help="then score the readings one axis away from the grid's best")
    ap.add_argument("--no-rendezvous", action="store_true")
    a = ap.parse_args(argv)
    res = search(a.out, GRID, a.seeds, a.jobs, not a.no_rendezvous, wide=a.wide)
    for m, b in res["best"].items():
        print(f"best for {m}: {b['label']} ({b['reproduced']}/{N_WORKBENCH_CLAIMS})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
