"""Sweep speed: the workbench sweep ``linear`` over N = 5:100:5 x 10 seeds (200 full 10 s runs),
with 1 and 2 jobs (forked workers and loky's), side by side in one process, through
:func:`neuroedge.studies.sweep.sweep` with every run stored as in the CLI.

    .venv/bin/python benchmarks/bench_sweep.py [--grid 5:100:5] [--seeds 10]

Four timings in this process: ``jobs=1``; ``jobs=2`` with workers forked from this process
(what the sweep does in a process that can fork and runs no other thread: the workers start
with neuroedge imported and the kernels loaded); ``jobs=2`` on joblib's loky with a cold pool
(worker processes started, neuroedge imported and the numba kernel loaded from its on-disk
cache inside the timed call: what a threaded process gets); and loky again with the pool warm
(loky keeps its workers between calls). The datasets must agree. Then the CLI end to end
in a fresh process, with its figures and with ``--no-figures``: what a user waits for (the
second pays what the in-process timings do not: the first import of xarray, dask and
h5netcdf). Also prints the seed Fig. 5b numbers of the sweep: the region boundary and the
N = 5 -> N = 30 changes of the normalized control error and of the MSE. Writes
benchmarks/results/bench_sweep.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import xarray as xr

from neuroedge.report.sweep_figures import nearest_N, plateau, reduction, region_boundary
from neuroedge.sim.runner import run
from neuroedge.studies.speed import provenance
from neuroedge.studies.sweep import backends, parse_grid, sweep, without_timing

OUT = Path(__file__).parent / "results"
#: issue 13: the workbench sweep 20 sizes x 10 seeds on 2 cores, process start-up included
TARGET_S = 1.5


def startup_s(repeats: int = 3, code: str = "import neuroedge") -> float:
    """Median wall time of a fresh interpreter running ``code`` (default: importing neuroedge,
    what any CLI call pays before its first run)."""
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        walls.append(time.perf_counter() - t0)
    return sorted(walls)[len(walls) // 2]


#: a fresh interpreter's import and first (short) run: imports a run needs, kernels loaded
FIRST_RUN = ("import neuroedge; neuroedge.run('linear', overrides="
             "{'simulation.duration': 0.1})")


def cli_wall(grid: str, seeds: int, *extra: str) -> float:
    """Wall time of ``neuroedge sweep linear`` with 2 jobs in a fresh process, as a user types
    it: start-up, the runs, the stores, sweep.nc and the two figures (none with
    ``--no-figures`` in ``extra``)."""
    exe = Path(sys.executable).with_name("neuroedge")
    with tempfile.TemporaryDirectory(prefix="bench_sweep_cli_") as tmp:
        t0 = time.perf_counter()
        subprocess.run([str(exe), "sweep", "linear", "--N", grid, "--seeds", str(seeds),
                        "--jobs", "2", "--out", str(Path(tmp) / "out"), *extra], check=True,
                       stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0


def timed(grid, seeds, jobs, scratch: Path, label: str) -> tuple[float, xr.Dataset]:
    """Wall time of one sweep into a fresh folder (nothing to resume)."""
    out = scratch / label
    t0 = time.perf_counter()
    ds = sweep("linear", grid, seeds, jobs=jobs, backend="loky", out=out)
    wall = time.perf_counter() - t0
    print(f"  {label:26s} {wall:7.2f} s   (sum of per-run times "
          f"{ds.attrs['run_time_total_s']:.2f} s)")
    return wall, ds


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="5:100:5", help="N grid (default 5:100:5)")
    ap.add_argument("--seeds", type=int, default=10, help="number of seeds (default 10)")
    args = ap.parse_args()
    grid = parse_grid(args.grid)
    n_runs = len(grid) * args.seeds

    t0 = time.perf_counter()
    run("linear", overrides={"simulation.duration": 0.1}, compare_free=False)
    warm = time.perf_counter() - t0
    print(f"sweep linear: N = {args.grid} ({len(grid)} sizes) x {args.seeds} seeds = "
          f"{n_runs} runs of 1,000 control steps; {os.cpu_count()} CPUs")
    print(f"  warm-up in this process (numba cache load or compile): {warm:.2f} s")
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        scratch = Path(tmp)
        wall1, ds1 = timed(grid, args.seeds, 1, scratch, "jobs=1")
        if not backends.can_fork():
            sys.exit("bench_sweep: this process cannot fork its workers (a thread runs)")
        wall2f, ds2f = timed(grid, args.seeds, 2, scratch, "jobs=2 (forked)")
        fork, backends.can_fork = backends.can_fork, lambda: False  # loky, as a threaded process
        try:
            wall2, ds2 = timed(grid, args.seeds, 2, scratch, "jobs=2 (loky, cold pool)")
            wall2w, ds2w = timed(grid, args.seeds, 2, scratch, "jobs=2 (loky, warm pool)")
        finally:
            backends.can_fork = fork
    for ds in (ds2f, ds2, ds2w):
        xr.testing.assert_identical(without_timing(ds1), without_timing(ds))
    start = startup_s()
    first = startup_s(code=FIRST_RUN)
    cli = cli_wall(args.grid, args.seeds)
    cli_bare = cli_wall(args.grid, args.seeds, "--no-figures")
    print(f"  the CLI end to end, a fresh process (`neuroedge sweep linear --N {args.grid} "
          f"--seeds {args.seeds} --jobs 2`, figures 5b and 5c included): {cli:.2f} s; with "
          f"--no-figures (start-up, runs, stores, sweep.nc: the sweep as a user starts it) "
          f"{cli_bare:.2f} s against the target {TARGET_S} s: "
          f"{'met' if cli_bare < TARGET_S else 'MISSED'}")
    print(f"  a fresh interpreter: import neuroedge {start:.2f} s; import and a first 0.1 s "
          f"run {first:.2f} s (medians of 3)")
    per_run = ds1.attrs["run_time_total_s"] / n_runs
    print(f"  speed-up jobs=2 vs jobs=1: {wall1 / wall2f:.2f}x (forked), {wall1 / wall2:.2f}x "
          f"(loky, cold pool), {wall1 / wall2w:.2f}x (loky, warm pool)")
    print(f"  start-up (a fresh interpreter importing neuroedge): {start:.2f} s; one run "
          f"{1e3 * per_run:.1f} ms in this process; start-up + forked jobs=2 = "
          f"{start + wall2f:.2f} s against the target {TARGET_S} s: "
          f"{'met' if start + wall2f < TARGET_S else 'MISSED'}")

    n0, n30 = min(grid), nearest_N(ds1, 30)
    fig5 = {
        "region_boundary_N": region_boundary(ds1),
        "plateau_normalized_control_error": plateau(ds1),
        "from_N": n0, "to_N": n30,
        "change_normalized_control_error": reduction(ds1, "normalized_control_error", n0, n30),
        "change_control_mse": reduction(ds1, "control_mse", n0, n30),
        "change_energy_pJ": reduction(ds1, "energy_pJ", n0, n30),
    }
    print(f"\nseed Fig. 5b on this sweep: region boundary N = {fig5['region_boundary_N']} "
          f"(plateau of the normalized error {fig5['plateau_normalized_control_error']:.4f}); "
          f"N={n0} -> N={n30}: normalized error {fig5['change_normalized_control_error']:+.2%}, "
          f"MSE {fig5['change_control_mse']:+.2%}, energy {fig5['change_energy_pJ']:+.2%}")

    results = {
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "scenario": "linear",
        "grid_N": grid,
        "seeds": args.seeds,
        "runs": n_runs,
        "warmup_s": warm,
        "startup_s": start,
        "startup_and_first_run_s": first,
        "cli_end_to_end_s": cli,
        "cli_no_figures_s": cli_bare,
        "per_run_s": per_run,
        "wall_s": {"jobs1": wall1, "jobs2_forked": wall2f, "jobs2_loky_cold": wall2,
                   "jobs2_loky_warm": wall2w},
        "sum_run_time_s": {"jobs1": ds1.attrs["run_time_total_s"],
                           "jobs2_forked": ds2f.attrs["run_time_total_s"],
                           "jobs2_loky_cold": ds2.attrs["run_time_total_s"],
                           "jobs2_loky_warm": ds2w.attrs["run_time_total_s"]},
        "speedup": {"forked": wall1 / wall2f, "loky_cold": wall1 / wall2,
                    "loky_warm": wall1 / wall2w},
        "target_s": TARGET_S,
        "target_met": start + wall2f < TARGET_S,
        "fig5b": fig5,
    }
    OUT.mkdir(exist_ok=True)
    results["provenance"] = provenance()
    (OUT / "bench_sweep.json").write_text(json.dumps(results, indent=2) + "\n")
    print(f"\nwrote {OUT / 'bench_sweep.json'}")


if __name__ == "__main__":
    main()
