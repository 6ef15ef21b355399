"""Closed-loop speed: SNN sub-steps per second of the whole loop (plant, LQR cloud, link,
SNN with plasticity), the compiled kernel against the plain NumPy implementation of the same
equations, side by side in one process, over a range of network sizes.

    make bench            # or: .venv/bin/python benchmarks/bench_loop.py [--quick]

Writes benchmarks/results/bench_loop.json and bench_loop.png.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

import neuroedge as ne
from neuroedge.link import InProcessLink
from neuroedge.sim import assemble
from neuroedge.sim.loop import closed_loop
from neuroedge.snn import EdgeNetwork
from neuroedge.snn.reference import reference_steps

OUT = Path(__file__).parent / "results"


class NumpyNetwork(EdgeNetwork):
    """The same network stepped by the NumPy reference instead of the compiled kernel."""

    def run(self, n0, n1, **kw):
        reference_steps(self, n0, n1, **kw)


def loop_once(scn, net_cls=EdgeNetwork) -> tuple[float, int]:
    """Time one closed loop (cloud reference precomputed outside the timer, as in ``run``)."""
    system = assemble(scn)
    plant, cloud = system.plant, system.cloud
    link = InProcessLink(cloud, scn.faults, seed=0)
    net = net_cls(scn.network, plant.n_inputs, plant.n_states, scn.dt)
    t0 = time.perf_counter()
    closed_loop(net, plant, link, scn.schedule, n_steps=scn.n_steps, dt=scn.dt,
                e_th=np.asarray(scn.e_th), cloud_mode=scn.cloud, k_anneal=scn.network.k_anneal)
    wall = time.perf_counter() - t0
    return wall, scn.n_steps * scn.network.effective_substeps


def rate(scn, repeats: int, net_cls=EdgeNetwork) -> dict:
    walls = []
    for _ in range(repeats):
        wall, sub = loop_once(scn, net_cls)
        walls.append(wall)
    med = statistics.median(walls)
    return {"wall_s_median": med, "substeps": sub, "substeps_per_s": sub / med,
            "walls": walls}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer sizes and repeats")
    args = ap.parse_args()
    repeats = 3 if args.quick else 7
    sizes = [10, 50, 100] if args.quick else [10, 25, 50, 100, 200]
    cases = {
        "state basis (linear-autonomy)": "linear-autonomy",
        "rate basis (linear, the seed's network)": "linear",
    }
    common = {"link.schedule": "always", "network.eta": 1.0}
    t_compile = time.perf_counter()
    ne.run("linear", overrides={"simulation.duration": 0.1})
    ne.run("linear-autonomy", overrides={"simulation.duration": 0.1})
    t_compile = time.perf_counter() - t_compile
    results = {"machine": platform.processor() or platform.machine(),
               "python": platform.python_version(), "warmup_s": t_compile, "cases": {}}
    print(f"warm-up (numba compile or cache load): {t_compile:.2f} s\n")
    print(f"{'case':42s} {'N':>4s} {'kernel sub-steps/s':>19s} {'numpy sub-steps/s':>18s} "
          f"{'ratio':>7s}")
    for label, name in cases.items():
        rows = []
        for N in sizes:
            scn = ne.load_scenario(name, {**common, "network.N": N, "network.n_basis": N})
            k = rate(scn, repeats)
            short = scn.with_overrides({"simulation.duration": 0.5})
            npy = rate(short, 1, NumpyNetwork)
            rows.append({"N": N, "kernel": k, "numpy": npy,
                         "ratio": k["substeps_per_s"] / npy["substeps_per_s"]})
            print(f"{label:42s} {N:4d} {k['substeps_per_s']:19,.0f} "
                  f"{npy['substeps_per_s']:18,.0f} {rows[-1]['ratio']:7.0f}")
        results["cases"][label] = rows
    # the figure: N = 50, 10 sub-steps, the 10 s workbench run
    scn = ne.load_scenario("linear-autonomy", {**common, "network.N": 50,
                                               "network.n_basis": 50})
    k = rate(scn, repeats)
    results["target"] = {"N": 50, "substeps": 10, "substeps_per_s": k["substeps_per_s"],
                         "wall_s": k["wall_s_median"], "target_substeps_per_s": 1e6}
    full = []
    for _ in range(repeats):
        r = ne.run(scn)
        full.append(r.summary["wall_s"])
    t0 = time.perf_counter()
    ne.run(scn)
    results["target"]["full_run_api_s"] = time.perf_counter() - t0
    print(f"\nN = 50, 10 sub-steps, 10 s workbench (10,000 sub-steps), link always, "
          f"plasticity on:\n  closed loop {k['wall_s_median'] * 1e3:.2f} ms = "
          f"{k['substeps_per_s']:,.0f} sub-steps/s (target >= 1,000,000); whole neuroedge.run "
          f"incl. cloud reference, metrics and dataset: "
          f"{results['target']['full_run_api_s'] * 1e3:.1f} ms")
    OUT.mkdir(exist_ok=True)
    (OUT / "bench_loop.json").write_text(json.dumps(results, indent=2) + "\n")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for label, rows in results["cases"].items():
            Ns = [r["N"] for r in rows]
            ax.loglog(Ns, [r["kernel"]["substeps_per_s"] for r in rows], "o-",
                      label=f"kernel, {label}")
            ax.loglog(Ns, [r["numpy"]["substeps_per_s"] for r in rows], "s--",
                      label=f"numpy, {label}")
        ax.axhline(1e6, color="k", ls=":", lw=1, label="target 1e6")
        ax.set_xlabel("N (= Nb)")
        ax.set_ylabel("closed-loop sub-steps / s")
        ax.legend(fontsize=7)
        fig.savefig(OUT / "bench_loop.png", dpi=110, bbox_inches="tight")
    except Exception as exc:  # the numbers matter more than the plot
        print(f"(plot skipped: {exc})")
    print(f"\nwrote {OUT / 'bench_loop.json'}")


if __name__ == "__main__":
    main()
