"""What users wait for: whole CLI calls of this tree against a base commit, side by side.

Each workflow is the whole command a user types (a fresh Python process: imports, run,
writing, figures), timed as wall clock and as the child's CPU time (user + sys, which a busy
machine inflates less). The base commit is unpacked (``git archive``) into a temporary folder
and run with the same Python; the two trees alternate call by call (ABBA order), so that both
see the same load, and each workflow's ratio is base / this tree of the medians. Each tree's
numba cache is warmed by one untimed call of every workflow first.

Then the first run after a fresh ``neuroedge warmup`` (an empty numba cache, warmed as
``make venv`` warms it) against a warm run, and the first run with an empty cache and no
warm-up (what the warm-up saves).

    .venv/bin/python benchmarks/bench_wait.py [--base COMMIT] [--repeats N] [--quick]

Writes ``benchmarks/results/bench_wait.json``. The load average before and after is in the
file: on a shared machine read the ratios, not the seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_wait.json"
#: the base commit measured beside this tree unless --base is given
BASE = "2df87fb"
ENTRY = "from neuroedge.cli.main import entry; entry()"

#: (label, arguments after `neuroedge`; OUT is replaced by a fresh folder, reps to time)
WORKFLOWS = [
    ("neuroedge --help", ["--help"], 5),
    ("neuroedge run rendezvous", ["run", "rendezvous", "--out", "OUT"], 3),
    ("neuroedge run rendezvous --no-figures",
     ["run", "rendezvous", "--no-figures", "--out", "OUT"], 3),
    ("neuroedge run rendezvous-static", ["run", "rendezvous-static", "--out", "OUT"], 3),
    ("neuroedge run rendezvous-moving", ["run", "rendezvous-moving", "--out", "OUT"], 3),
    ("neuroedge run rendezvous-static-autonomy --set shield.enabled=true",
     ["run", "rendezvous-static-autonomy", "--set", "shield.enabled=true", "--out", "OUT"], 3),
    ("neuroedge reproduce --quick", ["reproduce", "--quick", "--out", "OUT"], 1),
]
#: this tree only, beside the base's default: the obstacle run with its obstacle-free twin
#: (the base ran it by default; this tree on request)
TWIN = ("neuroedge run rendezvous-static --compare-free",
        ["run", "rendezvous-static", "--compare-free", "--out", "OUT"])
#: the run timed first after a fresh warm-up, then warm
FIRST_RUN = ["run", "rendezvous-static-autonomy", "--set", "shield.enabled=true",
             "--no-figures", "--out", "OUT"]


def call(tree: Path, args: list[str], scratch: Path, env: dict | None = None) -> dict:
    """One whole CLI call in a fresh process with ``tree`` first on the path: its wall time
    and CPU time (s) and exit code."""
    out = Path(tempfile.mkdtemp(dir=scratch))
    argv = [a.replace("OUT", str(out / "o")) for a in args]
    env = {**os.environ, **(env or {}), "PYTHONPATH": str(tree)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", ENTRY, *argv], env=env, cwd=out,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    shutil.rmtree(out, ignore_errors=True)
    if proc.returncode not in (0, 3):
        raise SystemExit(f"{tree}: neuroedge {' '.join(argv)} failed ({proc.returncode}): "
                         f"{proc.stderr.strip()[-400:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu}


def unpack(commit: str, where: Path) -> Path:
    """The tree of ``commit`` (``git archive``) in ``where``."""
    where.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "neuroedge"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    return where


def side_by_side(trees: dict, workflows, scratch: Path, repeats: int | None,
                 warm: tuple = ("base", "ours")) -> list[dict]:
    """Each workflow on each tree, alternating (ABBA), after one untimed call on each tree
    named in ``warm``."""
    rows = []
    for label, args, reps in workflows:
        reps = repeats or reps
        for name in warm:
            call(trees[name], args, scratch)  # numba's cache, the OS's file cache
        samples = {name: [] for name in trees}
        order = list(trees)
        for r in range(reps):
            for name in (order if r % 2 == 0 else order[::-1]):
                samples[name].append(call(trees[name], args, scratch))
        row = {"workflow": label, "repeats": reps}
        for name, ss in samples.items():
            row[name] = {k: [s[k] for s in ss] for k in ("wall_s", "cpu_s")}
            row[f"{name}_median_wall_s"] = statistics.median(row[name]["wall_s"])
            row[f"{name}_median_cpu_s"] = statistics.median(row[name]["cpu_s"])
        if "base" in trees:
            row["wall_ratio_base_over_ours"] = row["base_median_wall_s"] / row[
                "ours_median_wall_s"]
            row["cpu_ratio_base_over_ours"] = row["base_median_cpu_s"] / row[
                "ours_median_cpu_s"]
        rows.append(row)
        print(json.dumps({k: v for k, v in row.items() if not isinstance(v, dict)}),
              flush=True)
    return rows


def first_run(tree: Path, scratch: Path) -> dict:
    """The first run after a fresh warm-up against a warm run, and a first run with an empty
    cache and no warm-up; each in its own empty numba cache."""
    warmed = {"NUMBA_CACHE_DIR": str(Path(tempfile.mkdtemp(dir=scratch)))}
    t0 = time.perf_counter()
    call(tree, ["warmup"], scratch, warmed)
    warmup_s = time.perf_counter() - t0
    first = call(tree, FIRST_RUN, scratch, warmed)
    warm = call(tree, FIRST_RUN, scratch, warmed)
    cold = call(tree, FIRST_RUN, scratch,
                {"NUMBA_CACHE_DIR": str(Path(tempfile.mkdtemp(dir=scratch)))})
    return {"command": "neuroedge " + " ".join(FIRST_RUN).replace(" --out OUT", ""),
            "warmup_wall_s": warmup_s, "first_after_warmup": first, "warm": warm,
            "first_without_warmup": cold,
            "first_over_warm_wall": first["wall_s"] / warm["wall_s"],
            "first_over_warm_cpu": first["cpu_s"] / warm["cpu_s"],
            "cold_over_warm_cpu": cold["cpu_s"] / warm["cpu_s"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=BASE, help="the commit measured beside this tree")
    ap.add_argument("--repeats", type=int, default=None, help="timed calls per workflow")
    ap.add_argument("--quick", action="store_true", help="leave out reproduce --quick")
    ap.add_argument("--only", action="append", default=[],
                    help="only the workflows whose label contains this (repeatable)")
    ap.add_argument("--no-first-run", action="store_true",
                    help="leave out the first run after a fresh warm-up")
    ap.add_argument("--ours-warm", action="store_true",
                    help="this tree's numba cache is warm already: no untimed call on it")
    a = ap.parse_args()
    workflows = [w for w in WORKFLOWS if not (a.quick and w[1][0] == "reproduce")
                 and (not a.only or any(o in w[0] for o in a.only))]
    warm = ("base",) if a.ours_warm else ("base", "ours")
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-wait-") as tmp:
        scratch = Path(tmp)
        base = unpack(a.base, scratch / "base")
        trees = {"base": base, "ours": ROOT}
        rows = side_by_side(trees, workflows, scratch, a.repeats, warm)
        twin = (None if a.only else side_by_side({"ours": ROOT}, [(*TWIN, 3)], scratch,
                                                  a.repeats, ())[0])
        first = None if a.no_first_run else first_run(ROOT, scratch)
        if first:
            print(json.dumps({k: v for k, v in first.items() if not isinstance(v, dict)}))
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True).stdout.strip()
    doc = {"base_commit": a.base, "ours_commit": head, "python": platform.python_version(),
           "cpus": os.cpu_count(), "load_before": load0, "load_after": os.getloadavg(),
           "bench_wall_s": time.perf_counter() - t0, "argv": sys.argv[1:], "workflows": rows,
           "ours_with_twin": twin, "first_run": first}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
