"""Peers side by side in one run (SPEC.md section 6, issue 13): neuroedge (both integrators),
Nengo PES, Brian2 and the plain NumPy reference, on the rendezvous (360 s, 36,000 control
steps of 10 ms), on one machine, one after the other in this process.

    make bench                                         # builds Brian2's venv first
    .venv/bin/python benchmarks/bench_peers.py         # Nengo at 10 ms, 3 timing repeats
    .venv/bin/python benchmarks/bench_peers.py --fine  # also Nengo at 1 ms steps (~30 s)
    .venv/bin/python benchmarks/bench_peers.py --seeds 0 1 2 3 4 --repeats 1

Closed loop (plant, teacher, network with plasticity):

1. Nengo PES, N = 100 LIF neurons, Nengo dt = 10 ms, the teacher on for the whole run
   (:func:`neuroedge.peers.run_pes` with its defaults; see its module docstring for the choices).
2. neuroedge ``rendezvous`` (the seed's rate basis, sub-stepped): link always, and the seed's
   schedule.
3. neuroedge ``rendezvous-autonomy`` live run (state basis, N = 50; rehearsal not timed):
   ``network.integrator = "substep"`` (1 ms) and ``"event"``.
4. Brian2 2.9 (its own venv, ``benchmarks/bench_brian2.py``): the same EBN as 3 written as Brian2
   equations, 1 ms clock, the plant stepped by a ``network_operation`` every 10 ms, runtime
   ``cython`` target, teacher ``-K x`` on the measured state for the whole run; over
   ``--brian2-seconds`` (default 36 s: Brian2 needs ~0.3 ms per control step of Python
   per network operation and more); compared by steps/s.
5. The NumPy reference (:mod:`neuroedge.snn.reference`) in neuroedge's closed loop on 3 (36 s),
   beside the compiled kernel on the same 36 s.

Open tracking network (no plant, no learning, the rendezvous's LQR input as the teacher):
Brian2 ``cpp_standalone`` (its best case; code generation and compilation reported apart) and
neuroedge's kernel (both integrators) on the same network and input. Brian2's open network has
no dendritic basis and no slow weights; neuroedge's kernel still forms ``psi`` and
``Omega_s psi`` (N x Nb multiply-adds) every control step, so a row with Nb = 1 shows what that
pass costs.

Reported for each: steps/s, wall, spikes, normalized error ``||u - u_hat|| / ||u||`` (``u_hat``
at the end of each step) and the causal one (``normalized_control_error_applied``: ``u_hat``
replaced by the u the plant held over the step: ours ``u_applied``; Nengo's the u its plant
node stepped with, the decoded u sampled at the start of the step, so the two are equal by
construction; Brian2's the u its ``network_operation`` stepped the plant with), final
position error; ratios: steps/s of ours over each peer's. Nengo's wall is the simulator's build
plus run; neuroedge's is its closed loop (``summary["wall_s"]``). Errors and spikes are
deterministic for a seed; walls are medians over ``--repeats``. Writes
benchmarks/results/bench_peers.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import neuroedge as ne
from neuroedge.link import InProcessLink
from neuroedge.peers import available, run_pes
from neuroedge.sim import assemble
from neuroedge.sim.loop import closed_loop
from neuroedge.sim.metrics import normalized_error
from neuroedge.snn import NetworkParams
from neuroedge.studies.speed import provenance

sys.path.insert(0, str(Path(__file__).parent))  # bench_loop's helpers

OUT = Path(__file__).parent / "results"
BRIAN2_PY = Path(__file__).parent / ".venv-brian2" / "bin" / "python"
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
    u, u_hat = res["u_teacher"], res["u_hat"]
    # causal: against the u each plant.step received (Nengo's u_hat sampled at the start of the
    # step and held over it, so equal to normalized_control_error by construction); the decoded
    # u at the end of step k is the one sampled at the start of step k + 1 (steps 0..n-2)
    out["normalized_control_error_applied"] = normalized_error(u, res["u_applied"])
    out["normalized_control_error_decoded_end_of_step"] = normalized_error(u[:-1], u_hat[1:])
    out.update({
        "wall_s": statistics.median(walls), "walls": walls, "build_s": m["build_s"],
        "nengo_dt": res["params"]["dt"], "nengo_steps": m["nengo_steps"],
        "nengo_steps_per_s": m["nengo_steps"] / statistics.median(runs),
        "nengo_steps_per_s_incl_build": m["nengo_steps"] / statistics.median(walls),
        "spike_fraction": m["spike_fraction"], "params": res["params"], "seed": seed,
    })
    return out


def ours_case(overrides: dict | None, repeats: int, scenario: str = SCENARIO) -> dict:
    walls, calls, res = [], [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = ne.run(scenario, overrides=overrides)
        calls.append(time.perf_counter() - t0)
        walls.append(res.summary["wall_s"])
    s = res.summary
    out = {k: s.get(k) for k in KEYS}
    out["normalized_control_error_applied"] = s["normalized_control_error_applied"]
    out["spikes"] = int(s["spikes"] - s.get("rehearsal_spikes", 0))  # the live run's
    wall = statistics.median(walls)
    out.update({
        "scenario": scenario, "overrides": overrides or {},
        "wall_s": wall, "walls": walls, "call_s": statistics.median(calls),
        "steps": s["steps"], "substeps": s["substeps"], "N": s["N"],
        "steps_per_s": s["steps"] / wall, "link_schedule": s["link_schedule"],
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



def _task(seconds: float) -> tuple[dict, object]:
    """The rendezvous-autonomy network and plant as plain arrays (for Brian2's venv), and the
    cloud's LQR input along the nominal trajectory (the open tracking network's teacher)."""
    scn = ne.load_scenario("rendezvous-autonomy", {"simulation.duration": seconds})
    system = assemble(scn)
    plant, policy = system.plant, system.policy
    net = ne.EdgeNetwork(scn.network, plant.n_inputs, plant.n_states, scn.dt)
    n = scn.n_steps
    x, U = plant.state.copy(), np.zeros((n, plant.n_inputs))
    for i in range(n):
        U[i] = policy(x, i * scn.dt)
        x = plant.Ad @ x + plant.Bd @ U[i]
    p = scn.network
    task = {"dt": scn.dt, "h": net.h, "n_steps": n, "Ad": plant.Ad.tolist(),
            "Bd": plant.Bd.tolist(), "K": np.asarray(policy.K).tolist(),
            "x0": plant.state.tolist(), "u": U.tolist(),
            "network": {"N": p.N, "lam": p.lam, "k": p.k, "eta": p.eta, "u_s": p.output_scale,
                        "incr": net.incr, "D": net.D.tolist(), "Omega_f": net.Omega_f.tolist(),
                        "T": net.T.tolist(), "Wx": net.M.tolist(), "theta": net.theta.tolist(),
                        "x_scale": net.x_scale.tolist()}}
    return task, scn


def brian2_case(mode: str, seconds: float) -> dict:
    """Run benchmarks/bench_brian2.py in Brian2's own venv; a dict with ``error`` if it fails."""
    if not BRIAN2_PY.exists():
        return {"error": f"{BRIAN2_PY} not found: build it with `make bench` (python3.11 -m venv "
                         "benchmarks/.venv-brian2; pip install -r "
                         "benchmarks/brian2-requirements.txt)"}
    task, _ = _task(seconds)
    with tempfile.TemporaryDirectory() as tmp:
        tp, op = Path(tmp) / "task.json", Path(tmp) / "out.json"
        tp.write_text(json.dumps(task))
        t0 = time.perf_counter()
        proc = subprocess.run([str(BRIAN2_PY), str(Path(__file__).parent / "bench_brian2.py"),
                               "--task", str(tp), "--mode", mode, "--out", str(op)],
                              capture_output=True, text=True)
        if proc.returncode != 0 or not op.exists():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            return {"error": f"bench_brian2.py --mode {mode} failed: {' | '.join(tail)}"}
        out = json.loads(op.read_text())
    out["process_s"] = time.perf_counter() - t0
    wall = out["run_s"] if mode == "open" else out["wall_s"]
    out["steps"] = out["n_steps"]
    out["steps_per_s"] = out["n_steps"] / wall
    return out


def open_ours(integrator: str, repeats: int, n_basis: int | None = None) -> dict:
    """neuroedge's kernel on Brian2's open tracking task: the same network and input
    (``n_basis``: override Nb, to show what the slow-weight pass costs)."""
    seconds = 360.0
    task, scn = _task(seconds)
    d = {**scn.network.to_dict(), "integrator": integrator, "eta": 0.0}
    if n_basis is not None:
        d["n_basis"] = n_basis
    p = NetworkParams(**d)
    U = np.array(task["u"])
    n = U.shape[0]
    walls, rec = [], None
    for _ in range(repeats):
        net = ne.EdgeNetwork(p, 3, 6, scn.dt)
        rec = {"x": np.zeros((n + 1, 6)), "u_hat": np.zeros((n, 3)),
               "u_applied": np.zeros((n, 3)), "spikes": np.zeros((n, p.N), np.int16),
               "omega_row": np.zeros((n, p.nb))}
        kw = dict(lti=False, Ad=np.zeros((6, 6)), Bd=np.zeros((6, 3)), u_teacher=U,
                  taught=np.ones(n, np.uint8), k_step=np.full(n, p.k), rec=rec)
        t0 = time.perf_counter()
        net.run(0, n, **kw)
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    return {"integrator": integrator, "steps": n, "seconds": seconds, "wall_s": wall,
            "walls": walls, "steps_per_s": n / wall, "spikes": int(rec["spikes"].sum()),
            "normalized_control_error": float(np.linalg.norm(U - rec["u_hat"])
                                              / np.linalg.norm(U))}


def _loop_errors(scn, net_cls) -> dict:
    """Both errors and the spikes of bench_loop's closed loop (run again, untimed): against the
    cloud's u (``u_ref``, the scenario's cloud is ``model``), of the end-of-step ``u_hat`` and
    of the ``u_applied`` the plant held over each step."""
    sysm = assemble(scn)
    net = net_cls(scn.network, sysm.plant.n_inputs, sysm.plant.n_states, scn.dt)
    rec = closed_loop(net, sysm.plant, InProcessLink(sysm.cloud, scn.faults, seed=0),
                      scn.schedule, n_steps=scn.n_steps, dt=scn.dt, e_th=np.asarray(scn.e_th),
                      cloud_mode=scn.cloud, k_anneal=scn.network.k_anneal)
    if scn.cloud != "model":
        raise SystemExit(f"bench_peers: {scn.name}'s cloud is {scn.cloud!r}, expected 'model'")
    u = sysm.cloud.u_ref[:scn.n_steps]
    return {"normalized_control_error": normalized_error(u, rec.u_hat),
            "normalized_control_error_applied": normalized_error(u, rec.u_applied),
            "spikes": int(rec.spikes.sum()),
            "final_position_error_m": float(np.linalg.norm(rec.x[-1, :3]))}


def numpy_case(seconds: float) -> dict:
    """The NumPy reference and the compiled kernel in neuroedge's closed loop (36 s; no
    rehearsal: bench_loop's loop, the network learning from zero weights)."""
    from bench_loop import NumpyNetwork, loop_once

    scn = ne.load_scenario("rendezvous-autonomy", {"simulation.duration": seconds})
    w_np, _ = loop_once(scn, NumpyNetwork)
    w_k = statistics.median(loop_once(scn)[0] for _ in range(3))
    n = scn.n_steps
    return {"steps": n,
            "numpy": {"wall_s": w_np, "steps_per_s": n / w_np, **_loop_errors(scn, NumpyNetwork)},
            "kernel": {"wall_s": w_k, "steps_per_s": n / w_k, **_loop_errors(scn, ne.EdgeNetwork)}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="Nengo seeds")
    ap.add_argument("--repeats", type=int, default=3, help="timing repeats (median)")
    ap.add_argument("--fine", action="store_true", help="also Nengo at 1 ms steps (once)")
    ap.add_argument("--brian2-seconds", type=float, default=36.0,
                    help="simulated seconds of Brian2's closed loop (compared by steps/s)")
    ap.add_argument("--no-brian2", action="store_true")
    args = ap.parse_args()
    if not available():
        raise SystemExit("nengo is not installed: pip install 'neuroedge[peers]'")
    import nengo

    t0 = time.perf_counter()
    for ov in ({}, {"network.integrator": "event"}):  # numba compile or cache load
        ne.run("rendezvous-autonomy", overrides={**ov, "simulation.duration": 0.5,
                                                 "teaching.episodes": 1})
    ne.run(SCENARIO, overrides={"simulation.duration": 0.5})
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
        "neuroedge_state_substep": ours_case({}, args.repeats, "rendezvous-autonomy"),
        "neuroedge_state_event": ours_case({"network.integrator": "event"}, args.repeats,
                                           "rendezvous-autonomy"),
    }
    print("neuroedge: done", flush=True)
    results["numpy_reference"] = numpy_case(36.0)
    print("numpy reference: done", flush=True)
    if not args.no_brian2:
        # untimed: Brian2 compiles its cython code objects into its on-disk cache on first use
        # (about 20 s on a fresh machine); the timed run below then loads them
        warm = brian2_case("closed", 0.1)
        results["warmup_s"]["brian2_cython"] = warm.get("process_s")
        peers["brian2_cython_closed"] = brian2_case("closed", args.brian2_seconds)
        print("brian2 closed loop: done", flush=True)
    open_rows = {"neuroedge_open_substep": open_ours("substep", args.repeats),
                 "neuroedge_open_event": open_ours("event", args.repeats),
                 "neuroedge_open_substep_Nb1": open_ours("substep", args.repeats, n_basis=1)}
    if not args.no_brian2:
        open_rows["brian2_cpp_standalone_open"] = brian2_case("open", 360.0)
        print("brian2 standalone: done", flush=True)
    results["nengo"] = {k: v for k, v in peers.items() if k.startswith("nengo")}
    results["brian2"] = {k: v for k, v in {**peers, **open_rows}.items()
                         if k.startswith("brian2")}
    results["neuroedge"] = ours
    results["open_tracking"] = open_rows
    ref_key = f"nengo_pes_dt10ms_seed{args.seeds[0]}"
    results["ratios"] = {k: ratios(peers[ref_key], v) for k, v in ours.items()}
    if len(args.seeds) > 1:
        errs = [peers[f"nengo_pes_dt10ms_seed{s}"]["normalized_control_error"]
                for s in args.seeds]
        spk = [peers[f"nengo_pes_dt10ms_seed{s}"]["spikes"] for s in args.seeds]
        results["nengo_seeds"] = {"seeds": args.seeds, "error_median": float(np.median(errs)),
                                  "error_max": float(np.max(errs)),
                                  "spikes_median": float(np.median(spk))}

    print(f"\nrendezvous, 10 ms control steps; warm-up: neuroedge {warm_ours:.2f} s, "
          f"nengo {warm_nengo:.2f} s\n")
    hdr = (f"{'closed loop':34s} {'steps':>6s} {'steps/s':>9s} {'wall s':>8s} {'spikes':>9s} "
           f"{'norm.err':>8s} {'causal':>8s} {'final pos m':>11s}")
    print(hdr)
    npr = results["numpy_reference"]
    rows = [(k, v) for k, v in peers.items() if "error" not in v]
    rows += list(ours.items())
    rows += [("numpy_reference (36 s)", {**npr["numpy"], "steps": npr["steps"]}),
             ("kernel beside it (36 s)", {**npr["kernel"], "steps": npr["steps"]})]
    for k, v in rows:
        sps = v.get("nengo_steps_per_s", v.get("steps_per_s"))
        steps = v.get("steps", v.get("nengo_steps", 0))
        fpe = v.get("final_position_error_m")
        err = v.get("normalized_control_error")
        cerr = v.get("normalized_control_error_applied")
        print(f"{k:34s} {steps:6d} {sps:9,.0f} {v['wall_s']:8.3f} "
              f"{v.get('spikes', 0) or 0:9,d} "
              f"{'' if err is None else f'{err:8.4f}':>8s} "
              f"{'' if cerr is None else f'{cerr:8.4f}':>8s} "
              f"{'' if fpe is None else f'{fpe:11.3f}':>11s}")
    print(f"\n{'open tracking network (360 s)':34s} {'steps':>6s} {'steps/s':>9s} "
          f"{'wall s':>8s} {'spikes':>9s} {'norm.err':>8s}")
    for k, v in open_rows.items():
        if "error" in v:
            continue
        wall = v.get("run_s", v["wall_s"])
        print(f"{k:34s} {v['steps']:6d} {v['steps_per_s']:9,.0f} {wall:8.3f} "
              f"{v['spikes']:9,d} {v['normalized_control_error']:8.4f}")
        if "codegen_compile_s" in v:
            print(f"{'':34s} (+ code generation and compilation {v['codegen_compile_s']:.1f} s)")
    for k, v in {**peers, **open_rows}.items():
        if "error" in v:
            print(f"\n{k}: NOT MEASURED: {v['error']}")
    print("\nratios, steps/s of ours over the peer's (same machine, this run):")
    peer_sps = {k: v.get("nengo_steps_per_s", v.get("steps_per_s")) for k, v in peers.items()
                if "error" not in v}
    peer_sps["numpy_reference"] = npr["numpy"]["steps_per_s"]
    results["steps_per_s_ratios"] = {}
    for k, v in ours.items():
        rr = {pk: v["steps_per_s"] / ps for pk, ps in peer_sps.items()}
        results["steps_per_s_ratios"][k] = rr
        print(f"  {k:26s} " + "   ".join(f"{pk} {x:7.1f}x" for pk, x in rr.items()))
    ob = open_rows.get("brian2_cpp_standalone_open", {})
    if "error" not in ob and ob:
        for k in ("neuroedge_open_substep", "neuroedge_open_event"):
            x = open_rows[k]["steps_per_s"] / ob["steps_per_s"]
            results["steps_per_s_ratios"][f"{k}_over_brian2_cpp_standalone"] = x
            print(f"  {k:26s} brian2_cpp_standalone_open {x:7.2f}x")
    print(f"\nwall ratios against {ref_key} (Nengo / ours, closed loop; whole neuroedge.run):")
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
    results["provenance"] = provenance()
    (OUT / "bench_peers.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    print(f"\nwrote {OUT / 'bench_peers.json'}")


if __name__ == "__main__":
    main()
