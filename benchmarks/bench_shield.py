"""The edge shield's cost per control step: wall time (µs) and counted energy (pJ), for the
closed-form projection and the OSQP CBF-QP, side by side in one process, with one tracked
obstacle active (the constraint binding) and inactive (far away), and with no track.

    make bench            # or: .venv/bin/python benchmarks/bench_shield.py [--quick]

The network's own per-step cost on the rendezvous (compiled kernel, the state-input network,
1 ms sub-steps) is timed in the same run for scale. Writes benchmarks/results/bench_shield.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from neuroedge.control.lqr import LQRController
from neuroedge.control.sensor import Track
from neuroedge.control.shield import EdgeShield, ShieldParams
from neuroedge.energy import EnergyModel
from neuroedge.plants.cw import cw_matrices, mean_motion

OUT = Path(__file__).parent / "results"
DT = 0.01


def time_calls(shield, x, u, tracks, calls: int, repeats: int) -> tuple[float, float, float]:
    """Median µs per call over ``repeats`` timings of ``calls`` calls, and pJ per call."""
    times = []
    em = EnergyModel()
    for _ in range(repeats):
        e0 = shield.energy_pJ(em)
        t0 = time.perf_counter()
        for _ in range(calls):
            shield(x, 0.0, u, tracks)
        times.append((time.perf_counter() - t0) / calls * 1e6)
        pj = (shield.energy_pJ(em) - e0) / calls
    return statistics.median(times), min(times), pj


def network_step_us(steps: int) -> float:
    """µs per control step of the rehearsed state network's live run (kernel, fast path)."""
    import neuroedge as ne

    ov = {"teaching.design": "live", "simulation.duration": steps * DT}
    ne.run("rendezvous-autonomy", overrides=ov, compare_free=False)  # compile
    res = ne.run("rendezvous-autonomy", overrides=ov, compare_free=False)
    return res.summary["wall_s"] / res.summary["steps"] * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    calls, repeats = (500, 3) if a.quick else (3000, 5)
    A, B = cw_matrices(mean_motion())
    lqr = LQRController(A, B, 1e-6 * np.eye(6), np.eye(3))
    x = np.array([14.0, 3.0, -1.0, -1.0, -0.3, 0.1])
    u = lqr(x, 0.0)
    near = [Track(np.array([8.23, 1.2, -1.33]), np.zeros(3), 4.5, 0.0)]  # binding
    far = [Track(np.array([-200.0, 0.0, 0.0]), np.zeros(3), 4.5, 0.0)]  # inactive
    rows = []
    for method in ("projection", "osqp"):
        for label, tracks in (("binding", near), ("inactive", far), ("no track", [])):
            sh = EdgeShield(ShieldParams(method=method), A, B, DT)
            med, best, pj = time_calls(sh, x, u, tracks, calls, repeats)
            rows.append({"method": method, "case": label, "us_per_step_median": med,
                         "us_per_step_min": best, "pJ_per_step": pj,
                         "intervened": sh.interventions > 0})
    net_us = network_step_us(2000 if a.quick else 6000)
    print(f"edge shield per control step ({calls} calls x {repeats}; network for scale: "
          f"{net_us:.1f} µs per step of the state network, kernel)")
    print(f"{'method':11s} {'case':9s} {'µs/step':>8s} {'pJ/step':>8s}  x network time")
    for r in rows:
        print(f"{r['method']:11s} {r['case']:9s} {r['us_per_step_median']:8.2f} "
              f"{r['pJ_per_step']:8.0f}  {r['us_per_step_median'] / net_us:6.2f}")
    OUT.mkdir(exist_ok=True)
    (OUT / "bench_shield.json").write_text(json.dumps(
        {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
         "network_us_per_step": net_us, "rows": rows}, indent=1))
    print(f"wrote {OUT / 'bench_shield.json'}")


if __name__ == "__main__":
    main()
