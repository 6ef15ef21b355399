"""How the cost grows: CPU time per control step against N (10 to 1,000) and against the
number of plants in a batch, both bases, both integrators; peak memory of a full rendezvous
run and of a 200-run sweep.

    .venv/bin/python benchmarks/bench_growth.py [--quick]

The network is stepped by :meth:`neuroedge.EdgeNetwork.run` on the rendezvous-autonomy plant
(6 states, 3 inputs, stepped inside the kernel), N = Nb, teacher (the cloud's LQR input along
the nominal path) and plasticity on at every step, rendezvous-autonomy's other parameters.
Expected: ``O(m (N + Nb) + nx Nb)`` per control step (the basis, ``Omega_s psi = D^T (W psi)``
and the update of the factor ``W``, see :class:`neuroedge.snn.kernel.State`; the rate basis does
them every sub-step), plus ``O(N)`` per sub-step and per spike: slope 1 in N = Nb, drawn through
the largest N beside the slope 2 of the dense ``N x Nb`` formulation the kernels used before.
A batch of B plants is B kernel calls one after the other (no batched kernel yet): expected
slope 1 in B.

Peak RSS: a fresh process runs ``neuroedge.run("rendezvous")`` (360 s, result in memory), and
another a 200-run sweep (``linear``, N = 5:100:5 x 10 seeds, 1 job, stored to a temporary
folder); the child's own ``ru_maxrss``. Writes benchmarks/results/bench_growth.json and
bench_growth.png.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import neuroedge as ne
from neuroedge.sim import assemble
from neuroedge.snn import NetworkParams

OUT = Path(__file__).parent / "results"
CASES = {"state basis, substep (10)": {"basis_input": "state", "integrator": "substep"},
         "state basis, event": {"basis_input": "state", "integrator": "event"},
         "rate basis, substep (10)": {"basis_input": "rate", "integrator": "substep"}}


def _setup(seconds: float):
    scn = ne.load_scenario("rendezvous-autonomy", {"simulation.duration": seconds})
    system = assemble(scn)
    plant, policy = system.plant, system.policy
    n = scn.n_steps
    x, U = plant.state.copy(), np.zeros((n, 3))
    for i in range(n):
        U[i] = policy(x, i * scn.dt)
        x = plant.Ad @ x + plant.Bd @ U[i]
    return scn, plant, U


def per_step(scn, plant, U, N: int, case: dict, n: int, repeats: int = 3) -> tuple[float, int]:
    """Median CPU time per control step of ``n`` steps (process time: less disturbed than
    wall time by the other processes of a shared machine) and the spikes of one run."""
    d = {**scn.network.to_dict(), **case, "N": N, "n_basis": N, "k_anneal": None}
    p = NetworkParams(**d)
    walls, spikes = [], 0
    for _ in range(repeats):
        net = ne.EdgeNetwork(p, 3, 6, scn.dt)
        rec = {"x": np.zeros((n + 1, 6)), "u_hat": np.zeros((n, 3)),
               "u_applied": np.zeros((n, 3)), "spikes": np.zeros((n, N), np.int16),
               "omega_row": np.zeros((n, N))}
        rec["x"][0] = plant.state
        kw = dict(lti=True, Ad=plant.Ad, Bd=plant.Bd, u_teacher=U[:n],
                  taught=np.ones(n, np.uint8), k_step=np.full(n, p.k), rec=rec)
        t0 = time.process_time()
        net.run(0, n, **kw)
        walls.append(time.process_time() - t0)
        spikes = net.spike_count
    return float(np.median(walls)) / n, spikes


def peak_rss(code: str) -> float:
    """Peak resident memory (MB) of a fresh Python process running ``code`` (its own
    ``ru_maxrss``, printed by the child: the children's maximum would mix the two runs)."""
    tail = "; import resource; print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    out = subprocess.run([sys.executable, "-c", code + tail], check=True, capture_output=True,
                         text=True).stdout
    return int(out.strip().splitlines()[-1]) / 1024.0  # ru_maxrss is in kB on Linux


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer sizes, no sweep RSS")
    args = ap.parse_args()
    sizes = [10, 50, 200, 1000] if args.quick else [10, 20, 50, 100, 200, 500, 1000]
    batches = [1, 2, 4, 8, 16]
    scn, plant, U = _setup(60.0)
    for case in CASES.values():  # compile or load the cache
        per_step(scn, plant, U, 10, case, 10, 1)
    res = {"N": {}, "batch": {}, "sizes": sizes, "batches": batches}
    print(f"{'case':28s} " + " ".join(f"{'N=' + str(N):>10s}" for N in sizes)
          + "   (CPU us per control step)")
    for label, case in CASES.items():
        rows = []
        for N in sizes:
            n = int(min(6000, max(200, 2e6 / N)))  # about as many operations per size
            t, spk = per_step(scn, plant, U, N, case, n)
            rows.append({"N": N, "steps": n, "s_per_step": t, "spikes": spk})
        res["N"][label] = rows
        print(f"{label:28s} " + " ".join(f"{r['s_per_step'] * 1e6:10.2f}" for r in rows),
              flush=True)
    N0, n0 = 50, 1000
    print(f"\nbatch of B plants, N = {N0}, {n0} steps each (B kernel calls one after another)")
    for label, case in CASES.items():
        rows = []
        for B in batches:
            tot = sum(per_step(scn, plant, U, N0, case, n0, 1)[0] for _ in range(B))
            rows.append({"B": B, "s_per_step_batch": tot})
        res["batch"][label] = rows
        print(f"{label:28s} " + " ".join(f"B={r['B']}: {r['s_per_step_batch'] * 1e6:7.1f}"
                                         for r in rows) + "  us per control step of the batch")
    # slopes fitted on the three largest sizes
    res["slopes"] = {}
    for label, rows in res["N"].items():
        x = np.log([r["N"] for r in rows[-3:]])
        y = np.log([r["s_per_step"] for r in rows[-3:]])
        res["slopes"][label] = float(np.polyfit(x, y, 1)[0])
    print("\nfitted log-log slope over the 3 largest N: " + ", ".join(
        f"{k} {v:.2f}" for k, v in res["slopes"].items()))
    code_run = "import neuroedge as ne; ne.run('rendezvous')"
    res["peak_rss_MB"] = {"rendezvous_run": peak_rss(code_run)}
    if not args.quick:
        with tempfile.TemporaryDirectory() as tmp:
            code_sweep = ("import neuroedge as ne; "
                          f"ne.sweep('linear', '5:100:5', 10, jobs=1, out={tmp!r})")
            res["peak_rss_MB"]["sweep_200_runs"] = peak_rss(code_sweep)
    print("peak RSS: " + ", ".join(f"{k} {v:.0f} MB" for k, v in res["peak_rss_MB"].items()))
    OUT.mkdir(exist_ok=True)
    (OUT / "bench_growth.json").write_text(json.dumps(res, indent=2) + "\n")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
        for label, rows in res["N"].items():
            Ns = np.array([r["N"] for r in rows], float)
            ts = np.array([r["s_per_step"] for r in rows])
            a1.loglog(Ns, ts * 1e6, "o-", label=f"{label} (slope {res['slopes'][label]:.2f})")
        Ns = np.array(sizes, float)
        top = max(rows[-1]["s_per_step"] for rows in res["N"].values()) * 1e6
        a1.loglog(Ns, top * (Ns / Ns[-1]) ** 2, "k--", lw=1,
                  label="slope 2: O(N Nb), dense Omega_s (before)")
        a1.loglog(Ns, top * (Ns / Ns[-1]) ** 1, "k:", lw=1,
                  label="slope 1: O(m (N + Nb)), factored (expected)")
        a1.set_xlabel("N (= Nb)")
        a1.set_ylabel("CPU time per control step (us)")
        a1.legend(fontsize=7)
        for label, rows in res["batch"].items():
            Bs = np.array([r["B"] for r in rows], float)
            ts = np.array([r["s_per_step_batch"] for r in rows]) * 1e6
            a2.loglog(Bs, ts, "o-", label=label)
        a2.loglog(Bs, ts[0] * Bs, "k:", lw=1, label="slope 1")
        a2.set_xlabel("plants in the batch B (N = 50)")
        a2.set_ylabel("CPU time per control step of the batch (us)")
        a2.legend(fontsize=7)
        fig.savefig(OUT / "bench_growth.png", dpi=110, bbox_inches="tight")
    except Exception as exc:  # the numbers matter more than the plot
        print(f"(plot skipped: {exc})")
    print(f"\nwrote {OUT / 'bench_growth.json'}")


if __name__ == "__main__":
    main()
