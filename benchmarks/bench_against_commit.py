"""One scenario, this tree against an earlier commit, side by side (interleaved, each run in a
fresh interpreter on this venv; the commit checked out into a temporary git worktree and put
first on ``PYTHONPATH``).

    .venv/bin/python benchmarks/bench_against_commit.py 420e751 rendezvous-autonomy \
        --set network.integrator=event --repeats 3

``--set`` applies to this tree's runs only (an earlier commit may not know the key);
``--old-set`` to the commit's. Prints, per side, the closed loop's wall (``summary["wall_s"]``)
and the whole ``neuroedge.run`` call (medians), the ratios old / new, and whether the runs'
results agree (verdict, spikes of the live run, final position error, normalized control
error). Writes ``benchmarks/results/bench_against_<commit>.json``. Used for issue 13's "10x
faster than the sub-stepped kernel when the issue was filed": 420e751 is the last commit
before the event integrator.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results"
KEYS = ("verdict", "spikes_live", "final_position_error_m", "normalized_control_error")

CHILD = r"""
import json, sys, time
import neuroedge as ne
name, overrides, keys = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
ne.run(name, overrides={**overrides, "simulation.duration": 1.0})  # kernels loaded
t0 = time.perf_counter()
r = ne.run(name, overrides=overrides)
call = time.perf_counter() - t0
s = r.summary
print(json.dumps({"call_s": call, "wall_s": s["wall_s"],
                  **{k: s.get(k) for k in keys}}))
"""


def parse_set(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        if not _:
            sys.exit(f"--set {item!r}: expected key=value")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def one(path: Path | None, name: str, overrides: dict) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    if path is not None:
        env["PYTHONPATH"] = str(path)
    res = subprocess.run([sys.executable, "-c", CHILD, name, json.dumps(overrides),
                          json.dumps(KEYS)],
                         capture_output=True, text=True, env=env, cwd=tempfile.gettempdir())
    if res.returncode != 0:
        sys.exit(f"run failed ({'commit' if path else 'this tree'}):\n{res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("commit")
    ap.add_argument("scenario")
    ap.add_argument("--set", action="append", default=[], help="key=value, this tree's runs")
    ap.add_argument("--old-set", action="append", default=[], help="key=value, the commit's")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    new_ov, old_ov = parse_set(args.set), parse_set(args.old_set)
    with tempfile.TemporaryDirectory(prefix="bench_against_") as tmp:
        wt = Path(tmp) / "old"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(wt),
                        args.commit], check=True)
        try:
            rows = {"old": [], "new": []}
            for i in range(args.repeats):
                rows["old"].append(one(wt, args.scenario, old_ov))
                rows["new"].append(one(None, args.scenario, new_ov))
                print(f"  repeat {i + 1}/{args.repeats}: closed loop old "
                      f"{rows['old'][-1]['wall_s']:.3f} s, new {rows['new'][-1]['wall_s']:.3f} s",
                      flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)],
                           check=False)
    med = {side: {k: statistics.median(r[k] for r in rs) for k in ("wall_s", "call_s")}
           for side, rs in rows.items()}
    same = {k: (rows["old"][0][k], rows["new"][0][k]) for k in KEYS}
    print(f"\n{args.scenario}: {args.commit} {old_ov or ''} against this tree {new_ov or ''}")
    for side in ("old", "new"):
        print(f"  {side}: closed loop {med[side]['wall_s']:.3f} s, whole run "
              f"{med[side]['call_s']:.3f} s (medians of {args.repeats})")
    print(f"  old / new: closed loop {med['old']['wall_s'] / med['new']['wall_s']:.1f}x, "
          f"whole run {med['old']['call_s'] / med['new']['call_s']:.1f}x")
    for k, (a, b) in same.items():
        print(f"  {k:28s} old {a!r:24s} new {b!r}")
    OUT.mkdir(exist_ok=True)
    out = OUT / f"bench_against_{args.commit}.json"
    out.write_text(json.dumps({"commit": args.commit, "scenario": args.scenario,
                               "new_overrides": new_ov, "old_overrides": old_ov,
                               "runs": rows, "medians": med}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
