"""Rehearsal CPU of ``rendezvous-autonomy`` (40 episodes of 60 s, N = Nb = 50): the cloud's
table (its closed loop from 40 initial states) and the edge's teaching (240,000 control steps
of the kernel), in CPU seconds of this process; then the teaching cost per control step with
10 sub-steps, 1 sub-step, Nb = 1 and the event integrator, which bounds what a faster
integrator can gain (the per-step work they share).

    .venv/bin/python benchmarks/bench_rehearsal.py

Writes benchmarks/results/bench_rehearsal.json. Issue 13's target: the whole rehearsal under
0.3 s of CPU.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import neuroedge.sim.runner as runner
from neuroedge.sim import run
from neuroedge.studies.speed import provenance

OUT = Path(__file__).parent / "results"
TARGET_CPU_S = 0.3
CASES = {"substeps 10 (the scenario)": {}, "substeps 1": {"network.substeps": 1},
         "Nb = 1": {"network.n_basis": 1}, "event integrator": {"network.integrator": "event"}}


def main() -> None:
    cpu = {}

    def timed(name, fn):
        def wrapper(*a, **k):
            t0 = time.process_time()
            out = fn(*a, **k)
            cpu[name] = time.process_time() - t0
            return out
        return wrapper

    runner.rehearsal_table = timed("table", runner.rehearsal_table)
    runner.rehearse = timed("teaching", runner.rehearse)
    run("linear")  # kernels loaded
    short = {"simulation.duration": 1.0}  # the rehearsal is whole; the live run is cut short
    rows = {}
    for label, ov in CASES.items():
        best = None
        for _ in range(2):
            r = run("rendezvous-autonomy", overrides={**short, **ov})
            if best is None or cpu["table"] + cpu["teaching"] < sum(best[:2]):
                best = (cpu["table"], cpu["teaching"], r.summary["rehearsal_steps"])
        table, teach, steps = best
        rows[label] = {"table_cpu_s": table, "teaching_cpu_s": teach, "steps": steps,
                       "teaching_us_per_step": 1e6 * teach / steps}
        print(f"{label:28s} table {table:.3f} s  teaching {teach:.3f} s  "
              f"({1e6 * teach / steps:.2f} us per control step, {steps} steps)")
    main_row = rows["substeps 10 (the scenario)"]
    total = main_row["table_cpu_s"] + main_row["teaching_cpu_s"]
    print(f"rehearsal CPU {total:.3f} s against the target {TARGET_CPU_S} s: "
          f"{'met' if total < TARGET_CPU_S else 'MISSED'}")
    OUT.mkdir(exist_ok=True)
    (OUT / "bench_rehearsal.json").write_text(json.dumps(
        {"cases": rows, "total_cpu_s": total, "target_cpu_s": TARGET_CPU_S,
         "target_met": total < TARGET_CPU_S, "provenance": provenance()}, indent=2) + "\n")
    print(f"wrote {OUT / 'bench_rehearsal.json'}")


if __name__ == "__main__":
    main()
