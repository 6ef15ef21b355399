"""The event-driven integrator against the sub-stepped kernel as its sub-step shrinks.

    .venv/bin/python benchmarks/bench_integrators.py          # linear- and rendezvous-autonomy
    .venv/bin/python benchmarks/bench_integrators.py --quick  # linear-autonomy only

For each scenario (state basis, where ``network.integrator = "event"`` applies), runs the whole
scenario (rehearsal included where it has one) with the sub-stepped kernel at h = 1, 0.1 and
0.01 ms (``network.substeps`` = 10, 100, 1000 at dt = 10 ms) and with the event integrator, and
prints one markdown table: spikes (live run and rehearsal), final position error, normalized
control error, the learned weights' relative distance to the event run's, the wall time of
the live closed loop (network, plant, link and monitor) and of the rehearsal, and the CPU time
of the live run's network alone (every :meth:`EdgeNetwork.run` call of the live loop, the
kernel and its call overhead: issue 13's "live run" measure; best of 3 runs for the 1 ms kernel
and the event integrator, whose ratio is the issue's), measured one after the other in this
process; the machine is shared, so read the ratios, not the absolute times. Writes
benchmarks/results/bench_integrators.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import neuroedge as ne
from neuroedge.studies.speed import live_network_cpu, provenance

OUT = Path(__file__).parent / "results"
CASES = [("substep, h = 1 ms", {"network.substeps": 10}),
         ("substep, h = 0.1 ms", {"network.substeps": 100}),
         ("substep, h = 0.01 ms", {"network.substeps": 1000}),
         ("event", {"network.integrator": "event"})]
#: not an integrator to use (one sub-step of 10 ms: k h = 5, and its runs drift from the
#: reference): the work each control step needs whatever integrates the network within it
#: (the basis, the slow input, one pass over the neurons, the read-out, the plant), so the
#: bound on what any integrator can gain over the 1 ms kernel
FLOOR = ("floor: 1 sub-step (h = 10 ms)", {"network.substeps": 1})
TIMED = (CASES[0][0], CASES[-1][0], FLOOR[0])  # best of 3: the ratios compare these


def bound(sub: dict, floor: dict) -> float:
    """How many times less network CPU than the 1 ms kernel (``sub``) a live run could take at
    best: its taught steps free, and each autonomous step costing what one sub-step costs
    (``floor``; at k h = 5 its taught steps spike more than the kernel's, so they are left
    out rather than taken as a least cost)."""
    least = floor["us_per_step_autonomous"] * sub["steps_autonomous"]
    return 1e6 * sub["cpu_live_network_s"] / max(least, 1e-300)


def _spikes_per_untaught_step(rec) -> float:
    n = rec.n_run
    untaught = rec.taught[:n] == 0
    return float(rec.spikes[:n][untaught].sum() / max(int(untaught.sum()), 1))


def one(name: str, ov: dict) -> dict:
    c0 = time.process_time()
    with live_network_cpu() as net_cpu:
        res = ne.run(name, overrides=ov)
    cpu = time.process_time() - c0
    s = res.summary
    reh = s.get("rehearsal_spikes", 0)
    return {
        "spikes_live": int(s["spikes"] - reh), "spikes_rehearsal": int(reh),
        "final_position_error_m": s.get("final_position_error_m"),
        "normalized_control_error": s["normalized_control_error"],
        "normalized_control_error_after_cut": s.get("normalized_control_error_after_cut"),
        "state_deviation_final": s["state_deviation_final"],
        "wall_live_s": s["wall_s"], "wall_rehearsal_s": s.get("rehearsal_wall_s", 0.0),
        "cpu_whole_run_s": cpu, "cpu_live_network_s": net_cpu["network"],
        "live_network_calls": net_cpu["calls"],
        "us_per_step_taught": 1e6 * net_cpu["taught_s"] / max(net_cpu["taught_steps"], 1),
        "us_per_step_autonomous": (1e6 * net_cpu["autonomous_s"]
                                   / max(net_cpu["autonomous_steps"], 1)),
        "steps_taught": net_cpu["taught_steps"], "steps_autonomous": net_cpu["autonomous_steps"],
        "spikes_per_untaught_step": _spikes_per_untaught_step(res.records),
        "omega_s": res.dataset["omega_s"].values,
    }


def table(name: str, rows: dict) -> str:
    ev = rows["event"]
    w_ev = ev["omega_s"]
    fine = rows["substep, h = 0.01 ms"]
    lines = [f"**{name}** (differences: against the event run)", "",
             "| integrator | spikes live (diff) | spikes rehearsal (diff) | final position error "
             "m (diff) | normalized control error | weights: rel. distance | live loop wall s | "
             "live network CPU s | rehearsal wall s |", "|" + "---|" * 9]

    def pct(a, b):
        return f"{100.0 * (a - b) / b:+.2f} %" if b else "n/a"

    for label, r in rows.items():
        if label == FLOOR[0]:
            continue  # its accuracy is not the point: below, its cost per step
        fpe = r["final_position_error_m"]
        fpe_s = "n/a" if fpe is None else (
            f"{fpe:.4f} ({fpe - ev['final_position_error_m']:+.4f})")
        wd = np.linalg.norm(r["omega_s"] - w_ev) / max(np.linalg.norm(w_ev), 1e-300)
        lines.append(
            f"| {label} | {r['spikes_live']} ({pct(r['spikes_live'], ev['spikes_live'])}) | "
            f"{r['spikes_rehearsal']} ({pct(r['spikes_rehearsal'], ev['spikes_rehearsal'])}) | "
            f"{fpe_s} | {r['normalized_control_error']:.5f} | {wd:.2e} | "
            f"{r['wall_live_s']:.3f} | {r['cpu_live_network_s']:.4f} | "
            f"{r['wall_rehearsal_s']:.3f} |")
    lines.append("")
    lines.append("Live network CPU by phase (us per control step; calls of the network):")
    for label, r in rows.items():
        lines.append(f"  {label:22s} taught {r['us_per_step_taught']:6.2f} "
                     f"({r['steps_taught']} steps)   autonomous "
                     f"{r['us_per_step_autonomous']:6.2f} ({r['steps_autonomous']} steps, "
                     f"{r['spikes_per_untaught_step']:.3f} spikes per untaught step)   "
                     f"{r['live_network_calls']} calls")
    lines.append("")
    dfpe = ("" if fine["final_position_error_m"] is None else
            f", final position error "
            f"{ev['final_position_error_m'] - fine['final_position_error_m']:+.4f} m")
    lines.append(
        f"Event against the finest sub-step (0.01 ms): live spikes "
        f"{pct(ev['spikes_live'], fine['spikes_live'])}"
        + dfpe
        + f"; live loop {rows['substep, h = 1 ms']['wall_live_s'] / ev['wall_live_s']:.2f}x "
        f"faster than the default sub-step (1 ms), "
        f"{fine['wall_live_s'] / ev['wall_live_s']:.1f}x faster than 0.01 ms; live network "
        f"CPU {rows['substep, h = 1 ms']['cpu_live_network_s'] / ev['cpu_live_network_s']:.2f}x "
        f"less than the default sub-step (issue 13's target: 10x).")
    fl = rows[FLOOR[0]]
    sub = rows["substep, h = 1 ms"]
    lines.append(
        f"The bound on any integrator: an autonomous control step with one sub-step costs "
        f"{fl['us_per_step_autonomous']:.2f} us (the 1 ms kernel's "
        f"{sub['us_per_step_autonomous']:.2f} us): with its taught steps free, a live run's "
        f"network could take at most {bound(sub, fl):.2f}x less CPU than the 1 ms kernel's, "
        f"whatever integrates within the step.")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="linear-autonomy only")
    args = ap.parse_args()
    names = ["linear-autonomy"] if args.quick else ["linear-autonomy", "rendezvous-autonomy"]
    for ov in (CASES[0][1], CASES[-1][1]):  # numba compile or cache load
        ne.run("linear-autonomy", overrides={**ov, "simulation.duration": 0.2})
    out = {}
    for name in names:
        rows = {}
        for label, ov in (*CASES, FLOOR):  # those compared for speed: best of 3 (same run)
            reps = 3 if label in TIMED else 1
            rows[label] = min((one(name, ov) for _ in range(reps)),
                              key=lambda r: r["cpu_live_network_s"])
        print(table(name, rows) + "\n", flush=True)
        out[name] = {k: {kk: vv for kk, vv in v.items() if kk != "omega_s"}
                     for k, v in rows.items()}
        out[name]["bound_any_integrator_x"] = bound(rows[CASES[0][0]], rows[FLOOR[0]])
    OUT.mkdir(exist_ok=True)
    out["provenance"] = provenance()
    (OUT / "bench_integrators.json").write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {OUT / 'bench_integrators.json'}")


if __name__ == "__main__":
    main()
