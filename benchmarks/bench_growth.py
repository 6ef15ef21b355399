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
from pathlib import Path

import numpy as np

from neuroedge.studies.speed import CASES, cpu_per_step, growth, provenance, teacher_path

OUT = Path(__file__).parent / "results"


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
    g = growth(sizes, ops=2e6, seconds=60.0, repeats=3)
    scn, plant, U = teacher_path(60.0)
    res = {"N": g["N"], "slopes": g["slopes"], "batch": {}, "sizes": sizes, "batches": batches}
    print(f"{'case':28s} " + " ".join(f"{'N=' + str(N):>10s}" for N in sizes)
          + "   (CPU us per control step)")
    for label, rows in res["N"].items():
        print(f"{label:28s} " + " ".join(f"{r['s_per_step'] * 1e6:10.2f}" for r in rows),
              flush=True)
    N0, n0 = 50, 1000
    print(f"\nbatch of B plants, N = {N0}, {n0} steps each (B kernel calls one after another)")
    for label, case in CASES.items():
        rows = []
        for B in batches:
            tot = sum(cpu_per_step(scn, plant, U, N0, case, n0, 1)[0] for _ in range(B))
            rows.append({"B": B, "s_per_step_batch": tot})
        res["batch"][label] = rows
        print(f"{label:28s} " + " ".join(f"B={r['B']}: {r['s_per_step_batch'] * 1e6:7.1f}"
                                         for r in rows) + "  us per control step of the batch")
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
    res["provenance"] = provenance()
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
