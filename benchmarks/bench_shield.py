"""The edge shield's cost per control step: wall time (µs) and counted energy (pJ), for the
closed-form projection and the OSQP CBF-QP, side by side in one process, with one tracked
obstacle active (the constraint binding) and inactive (far away), and with no track.

    make bench            # or: .venv/bin/python benchmarks/bench_shield.py [--quick]

The network's own per-step cost on the rendezvous (compiled kernel, the state-input network,
1 ms sub-steps) is timed in the same run for scale. The cloud's CBF-QP filter is timed too:
one call with OSQP, one call of the closed form, and a step of the compiled closed loop
(``CBFSafetyFilter.rollout``, what the cloud's reference and rehearsal episodes use) on the
rendezvous-static geometry. Writes benchmarks/results/bench_shield.json.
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
    shield(x, 0.0, u, tracks)  # load the compiled code before timing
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


def cloud_filter_us(steps: int) -> dict:
    """µs per step of the cloud's CBF-QP (rendezvous-static sphere, LQR nominal): a call with
    OSQP, a call in closed form, and a step of the compiled closed loop."""
    from neuroedge.control.cbf import CBFSafetyFilter
    from neuroedge.control.obstacles import SphereObstacle
    from neuroedge.plants.lti import zoh

    A, B = cw_matrices(mean_motion())
    Ad, Bd = zoh(A, B, DT)
    lqr = LQRController(A, B, 1e-6 * np.eye(6), np.eye(3))
    ob = SphereObstacle([8.23, 1.20, -1.33], 4.5)
    x0 = np.array([70.0, 30.0, -5.0, -1.7, -0.9, 0.25])
    out = {}
    for solver in ("osqp", "closed-form"):
        f = CBFSafetyFilter(lqr, [ob], A, B, DT, 0.12, 0.27, margin=0.5, solver=solver)
        x = x0.copy()
        f(x, 0.0)
        t0 = time.perf_counter()
        for k in range(steps):  # through the interaction window (22.6-61.7 s)
            x = Ad @ x + Bd @ f(x, k * DT)
        out[f"call_{solver}"] = (time.perf_counter() - t0) / steps * 1e6
    f = CBFSafetyFilter(lqr, [ob], A, B, DT, 0.12, 0.27, margin=0.5, solver="closed-form")
    f.rollout(x0, Ad, Bd, 10)  # compile
    t0 = time.perf_counter()
    f.rollout(x0, Ad, Bd, 36000)
    out["rollout_closed-form"] = (time.perf_counter() - t0) / 36000 * 1e6
    return out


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
    cloud = cloud_filter_us(2000 if a.quick else 7000)
    print(f"edge shield per control step ({calls} calls x {repeats}; network for scale: "
          f"{net_us:.1f} µs per step of the state network, kernel)")
    print(f"{'method':11s} {'case':9s} {'µs/step':>8s} {'pJ/step':>8s}  x network time")
    for r in rows:
        print(f"{r['method']:11s} {r['case']:9s} {r['us_per_step_median']:8.2f} "
              f"{r['pJ_per_step']:8.0f}  {r['us_per_step_median'] / net_us:6.2f}")
    print("cloud's CBF-QP, µs per step (Python loop of calls, plant step included; the "
          "compiled closed loop):")
    for k, v in cloud.items():
        print(f"  {k:22s} {v:8.2f}")
    OUT.mkdir(exist_ok=True)
    (OUT / "bench_shield.json").write_text(json.dumps(
        {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
         "network_us_per_step": net_us, "rows": rows, "cloud_cbf_us_per_step": cloud},
        indent=1))
    print(f"wrote {OUT / 'bench_shield.json'}")


if __name__ == "__main__":
    main()
