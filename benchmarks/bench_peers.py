"""Peers side by side (SPEC.md section 6): Nengo's PES-learned controller against neuroedge's
own network on the rendezvous (360 s, 36,000 control steps of 10 ms), in one process.

    .venv/bin/python benchmarks/bench_peers.py            # Nengo at 10 ms, 3 timing repeats
    .venv/bin/python benchmarks/bench_peers.py --fine     # also Nengo at 1 ms steps (~30 s)
    .venv/bin/python benchmarks/bench_peers.py --seeds 0 1 2 3 4 --repeats 1

Runs

1. Nengo PES, N = 100 LIF neurons, Nengo dt = 10 ms, the teacher on for the whole run
   (:func:`neuroedge.peers.run_pes` with its defaults; see its module docstring for the choices).
2. neuroedge, ``neuroedge.run("rendezvous", overrides={"link.schedule": "always"})``.
3. neuroedge, ``neuroedge.run("rendezvous")`` (the seed's schedule).

Reported for each: normalized control error (against the teacher each got: the cloud's LQR on
the plant's measured state for Nengo, the cloud's u on its own model for neuroedge; both are
``-K x`` on nearly the same trajectory), spikes, wall time, messages. Wall time: Nengo's is the
simulator build plus run, neuroedge's is its closed loop (``summary["wall_s"]``); the whole
``neuroedge.run`` call (cloud reference, metrics, dataset) is reported too. The median over
``--repeats`` is used; errors and spikes are deterministic for a seed. Ratios: Nengo / ours.
Steps/s: Nengo steps per second of ``sim.run_steps`` (build excluded; ``_incl_build`` with it),
neuroedge control steps per second of its closed loop.
Writes benchmarks/results/bench_peers.json.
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
from neuroedge.peers import available, run_pes

OUT = Path(__file__).parent / "results"
SCENARIO = "rendezvous"
KEYS = ("normalized_control_error", "control_mse", "state_deviation_max",
        "state_deviation_max_rel_x0", "final_position_error_m", "spikes", "energy_pJ",
        "messages_down", "messages_up", "link_duty_cycle")


def nengo_case(seed: int, repeats: int, dt: float | None = None) -> dict:
    walls, runs, res = [], [], None
    for _ in range(repeats):
        res = run_pes(SCENARIO, seed=seed, dt=dt)
        walls.append(res["metrics"]["wall_s"])
        runs.append(res["metrics"]["wall_s"] - res["metrics"]["build_s"])
    m = res["metrics"]
    out = {k: m[k] for k in KEYS}
    out.update({
        "wall_s": statistics.median(walls), "walls": walls, "build_s": m["build_s"],
        "nengo_dt": res["params"]["dt"], "nengo_steps": m["nengo_steps"],
        "nengo_steps_per_s": m["nengo_steps"] / statistics.median(runs),
        "nengo_steps_per_s_incl_build": m["nengo_steps"] / statistics.median(walls),
        "spike_fraction": m["spike_fraction"], "params": res["params"], "seed": seed,
    })
    return out


def ours_case(overrides: dict | None, repeats: int) -> dict:
    walls, calls, res = [], [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = ne.run(SCENARIO, overrides=overrides)
        calls.append(time.perf_counter() - t0)
        walls.append(res.summary["wall_s"])
    s = res.summary
    out = {k: s[k] for k in KEYS}
    wall = statistics.median(walls)
    out.update({
        "wall_s": wall, "walls": walls, "call_s": statistics.median(calls),
        "steps": s["steps"], "substeps": s["substeps"], "N": s["N"],
        "steps_per_s": s["steps"] / wall, "substeps_per_s": s["steps"] * s["substeps"] / wall,
        "link_schedule": s["link_schedule"],
    })
    return out


def ratios(peer: dict, ours: dict) -> dict:
    def div(a, b):
        return a / b if b else float("inf")

    return {
        "spikes_nengo_over_ours": div(peer["spikes"], ours["spikes"]),
        "wall_nengo_over_ours": div(peer["wall_s"], ours["wall_s"]),
        "wall_nengo_over_ours_whole_call": div(peer["wall_s"], ours["call_s"]),
        "error_ours_over_nengo": div(ours["normalized_control_error"],
                                     peer["normalized_control_error"]),
        "accuracy_at_least_nengo": ours["normalized_control_error"]
        <= peer["normalized_control_error"],
        "spikes_100x_fewer": div(peer["spikes"], ours["spikes"]) >= 100,
        "wall_100x_less": div(peer["wall_s"], ours["wall_s"]) >= 100,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="Nengo seeds")
    ap.add_argument("--repeats", type=int, default=3, help="timing repeats (median)")
    ap.add_argument("--fine", action="store_true", help="also Nengo at 1 ms steps (once)")
    args = ap.parse_args()
    if not available():
        raise SystemExit("nengo is not installed: pip install 'neuroedge[peers]'")
    import nengo

    t0 = time.perf_counter()
    ne.run(SCENARIO, overrides={"simulation.duration": 0.5})  # numba compile or cache load
    warm_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    run_pes(ne.load_scenario("linear", {"simulation.duration": 0.1}))  # imports, first build
    warm_nengo = time.perf_counter() - t0

    results = {
        "machine": platform.processor() or platform.machine(),
        "python": platform.python_version(), "nengo": nengo.__version__,
        "scenario": SCENARIO, "repeats": args.repeats,
        "warmup_s": {"neuroedge": warm_ours, "nengo": warm_nengo},
    }
    peers = {}
    for seed in args.seeds:
        peers[f"nengo_pes_dt10ms_seed{seed}"] = nengo_case(seed, args.repeats)
        print(f"nengo seed {seed}: done", flush=True)
    if args.fine:
        peers["nengo_pes_dt1ms_seed0"] = nengo_case(0, 1, dt=0.001)
    ours = {
        "neuroedge_always": ours_case({"link.schedule": "always"}, args.repeats),
        "neuroedge_seed_schedule": ours_case(None, args.repeats),
    }
    results["nengo"] = peers
    results["neuroedge"] = ours
    ref_key = f"nengo_pes_dt10ms_seed{args.seeds[0]}"
    results["ratios"] = {k: ratios(peers[ref_key], v) for k, v in ours.items()}
    if len(args.seeds) > 1:
        errs = [peers[f"nengo_pes_dt10ms_seed{s}"]["normalized_control_error"]
                for s in args.seeds]
        spk = [peers[f"nengo_pes_dt10ms_seed{s}"]["spikes"] for s in args.seeds]
        results["nengo_seeds"] = {"seeds": args.seeds, "error_median": float(np.median(errs)),
                                  "error_max": float(np.max(errs)),
                                  "spikes_median": float(np.median(spk))}

    print(f"\nrendezvous, 36,000 control steps of 10 ms; warm-up: neuroedge {warm_ours:.2f} s, "
          f"nengo {warm_nengo:.2f} s\n")
    hdr = (f"{'run':34s} {'norm. err':>9s} {'spikes':>10s} {'wall s':>8s} {'steps/s':>9s} "
           f"{'msg down':>8s} {'msg up':>7s} {'duty':>5s}")
    print(hdr)
    rows = [(k, v, v.get("nengo_steps_per_s", v.get("steps_per_s"))) for k, v in peers.items()]
    rows += [(k, v, v["steps_per_s"]) for k, v in ours.items()]
    for k, v, sps in rows:
        print(f"{k:34s} {v['normalized_control_error']:9.4f} {v['spikes']:10,d} "
              f"{v['wall_s']:8.3f} {sps:9,.0f} {v['messages_down']:8,d} "
              f"{v['messages_up']:7,d} {v['link_duty_cycle']:5.2f}")
    print(f"\nratios against {ref_key} (Nengo / ours):")
    for k, r in results["ratios"].items():
        print(f"  {k:26s} spikes {r['spikes_nengo_over_ours']:7.1f}x   wall (closed loop) "
              f"{r['wall_nengo_over_ours']:5.2f}x   wall (whole neuroedge.run) "
              f"{r['wall_nengo_over_ours_whole_call']:5.2f}x   error ours/nengo "
              f"{r['error_ours_over_nengo']:5.2f}")
    if "nengo_seeds" in results:
        ns = results["nengo_seeds"]
        print(f"\nnengo over seeds {ns['seeds']}: error median {ns['error_median']:.4f}, "
              f"max {ns['error_max']:.4f}; spikes median {ns['spikes_median']:,.0f}")
    OUT.mkdir(exist_ok=True)
    (OUT / "bench_peers.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    print(f"\nwrote {OUT / 'bench_peers.json'}")


if __name__ == "__main__":
    main()
