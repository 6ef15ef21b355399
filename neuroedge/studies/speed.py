"""What the edge network costs, and what the closed loop around it costs (front-page section).

:func:`cpu_per_step` steps the network alone on the rendezvous-autonomy plant (6 states,
3 inputs, stepped in the kernel; teacher and learning on at every step) and returns its CPU time
per control step; :func:`growth` does it over a range of N (= Nb). The section also times the
compiled kernel against the plain NumPy implementation of the same equations
(:mod:`neuroedge.snn.reference`) on the same inputs, and splits one autonomy run's live loop
into its network and the rest (link, plant, monitor). ``benchmarks/bench_growth.py`` and
``bench_peers.py`` measure the same things at full size and against Nengo and Brian2.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import statistics
import subprocess
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from neuroedge.config.scenario import load_scenario
from neuroedge.sim.assembly import assemble
from neuroedge.snn import EdgeNetwork, NetworkParams
from neuroedge.studies.frontpage import Section, register

#: the cases of :func:`growth`: network parameters beside rendezvous-autonomy's
CASES = {"state basis, substep (10)": {"basis_input": "state", "integrator": "substep"},
         "state basis, event": {"basis_input": "state", "integrator": "event"},
         "rate basis, substep (10)": {"basis_input": "rate", "integrator": "substep"}}


#: where ``make bench`` writes its results, in a checkout of the project
BENCH_RESULTS = Path(__file__).resolve().parents[2] / "benchmarks" / "results"


def provenance() -> dict:
    """What made a benchmark's numbers: when (UTC), which code (the package's version and, in
    a git checkout, its commit, ``+dirty`` with uncommitted changes), which machine.

    Returns
    -------
    dict
    """
    from neuroedge import __version__

    root = Path(__file__).resolve().parents[2]
    commit = None
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        git = ["git", "-C", str(root)]
        head = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        if head.returncode == 0:
            # the benchmarks' own results do not make the code dirty (one bench's JSON, just
            # written, marked the next one's measurement "+dirty")
            dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no", "--",
                                    ".", ":(exclude)benchmarks/results"],
                                   capture_output=True, text=True, timeout=10).stdout.strip()
            commit = head.stdout.strip() + ("+dirty" if dirty else "")
    return {"measured_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "neuroedge_version": __version__, "commit": commit,
            "machine": platform.machine(), "cpus": os.cpu_count(),
            "python": platform.python_version()}


def last_bench(results: Path = BENCH_RESULTS) -> list[dict]:
    """Rows of the last ``make bench`` (its JSON files in ``results``): neuroedge against
    Nengo PES and Brian2 on the rendezvous, the workbench sweep and the rehearsal against
    their targets. Empty when there are none (an installed package has no benchmarks).

    Parameters
    ----------
    results : Path

    Returns
    -------
    list of dict
        ``what``, ``value``, ``measured`` (UTC and commit, or "not recorded").
    """
    def load(name):
        try:
            return json.loads((results / name).read_text())
        except (OSError, ValueError):
            return None

    def when(d):
        p = d.get("provenance") or {}
        return (f"{p.get('measured_utc', '?')}, {p.get('commit') or 'no commit'}"
                if p else "not recorded")

    rows = []
    peers = load("bench_peers.json")
    if peers:
        r, sr = peers.get("ratios", {}), peers.get("steps_per_s_ratios", {})
        for key, label in (("neuroedge_state_substep", "state network (substep)"),
                           ("neuroedge_state_event", "state network (event)"),
                           ("neuroedge_always", "seed's rate network, teacher always")):
            if key in r:
                rows.append({"what": f"rendezvous closed loop, {label}, against Nengo PES",
                             "value": f"{r[key]['wall_nengo_over_ours']:.1f}x less wall, "
                                      f"{r[key]['spikes_nengo_over_ours']:.0f}x fewer spikes, "
                                      f"error ours / Nengo's "
                                      f"{r[key]['error_ours_over_nengo']:.2f}",
                             "measured": when(peers)})
            b = sr.get(key, {}).get("brian2_cython_closed")
            if b is not None:
                rows.append({"what": f"rendezvous closed loop, {label}, against Brian2 "
                                     "(runtime cython, plant in a network_operation)",
                             "value": f"{b:.0f}x the steps per second",
                             "measured": when(peers)})
        o = sr.get("neuroedge_open_substep_over_brian2_cpp_standalone")
        if o is not None:
            rows.append({"what": "open tracking network against Brian2 cpp_standalone (its "
                                 "compilation not counted)",
                         "value": f"{o:.1f}x the steps per second", "measured": when(peers)})
    sw = load("bench_sweep.json")
    if sw and "wall_s" in sw:
        total = sw["startup_s"] + sw["wall_s"]["jobs2_forked"]
        rows.append({"what": f"workbench sweep, {sw['runs']} runs, 2 jobs, with the "
                             f"interpreter's start-up (target: < {sw['target_s']} s)",
                     "value": f"{total:.2f} s ({'met' if total < sw['target_s'] else 'not met'}"
                              f"); the CLI from a fresh process "
                              f"{sw.get('cli_no_figures_s', float('nan')):.2f} s without its "
                              f"figures, {sw.get('cli_end_to_end_s', float('nan')):.2f} s "
                              "with them",
                     "measured": when(sw)})
    integrators = load("bench_integrators.json") or {}
    ig = integrators.get("rendezvous-autonomy")
    if ig and "event" in ig and "substep, h = 1 ms" in ig:
        ratio = (ig["substep, h = 1 ms"]["cpu_live_network_s"]
                 / max(ig["event"]["cpu_live_network_s"], 1e-300))
        bound = ig.get("bound_any_integrator_x")
        rows.append({"what": "rendezvous-autonomy live run's network, event integrator against "
                             "the 1 ms sub-stepped kernel, N = 50 (target: >= 10x)",
                     "value": f"{ratio:.2f}x as fast (network CPU; "
                              f"{'met' if ratio >= 10 else 'not met'})"
                              + ("" if bound is None else
                                 f"; no integrator could reach more than {bound:.2f}x (an "
                                 "autonomous step at the cost of one sub-step, taught steps "
                                 "free)"),
                     "measured": when(integrators)})
    rh = load("bench_rehearsal.json")
    if rh and "total_cpu_s" in rh:
        rows.append({"what": f"rendezvous-autonomy's rehearsal, 40 episodes of 60 s (target: "
                             f"< {rh['target_cpu_s']} s CPU)",
                     "value": f"{rh['total_cpu_s']:.3f} s CPU "
                              f"({'met' if rh['target_met'] else 'not met'})",
                     "measured": when(rh)})
    return rows


def bench_rows(results: Path = BENCH_RESULTS) -> list[dict]:
    """:func:`last_bench`'s rows, or one row saying why there are none (an installed package
    has no ``benchmarks/results``: its front page dropped these rows without a word).

    Parameters
    ----------
    results : Path

    Returns
    -------
    list of dict
    """
    return last_bench(results) or [{
        "what": "make bench's last run (the peers, the sweep, the rehearsal, the integrators)",
        "value": f"not shown: no results in {results} (they are in the source repository, "
                 "not in an installed package; make bench writes them)", "measured": "-"}]


def teacher_path(seconds: float):
    """rendezvous-autonomy's scenario (run for ``seconds``), its plant and the cloud's LQR
    input along the nominal path, the inputs :func:`cpu_per_step` feeds the network.

    Parameters
    ----------
    seconds : float
        Length of the path (s).

    Returns
    -------
    scn : Scenario
    plant : LTIPlant
    U : ndarray (n_steps, 3)
    """
    scn = load_scenario("rendezvous-autonomy", {"simulation.duration": seconds})
    system = assemble(scn)
    plant, policy = system.plant, system.policy
    x, U = plant.state.copy(), np.zeros((scn.n_steps, plant.n_inputs))
    for i in range(scn.n_steps):
        U[i] = policy(x, i * scn.dt)
        x = plant.Ad @ x + plant.Bd @ U[i]
    return scn, plant, U


def cpu_per_step(scn, plant, U, N: int, case: dict, n: int, repeats: int = 3,
                 stepper=None) -> tuple[float, int]:
    """Median CPU time per control step of ``n`` steps of one network of ``N`` neurons
    (``N = Nb``), and its spikes (process time: less disturbed than wall time by the other
    processes of a shared machine).

    Parameters
    ----------
    scn, plant, U
        From :func:`teacher_path` (``n <= len(U)``).
    N : int
        Neurons and basis functions.
    case : dict
        Network parameters over the scenario's (e.g. a value of :data:`CASES`).
    n : int
        Control steps.
    repeats : int
        Timed repetitions (a fresh network each).
    stepper : callable, optional
        ``stepper(net, 0, n, **kw)`` instead of ``net.run`` (e.g. the NumPy reference).

    Returns
    -------
    seconds_per_step : float
    spikes : int
        Of the last repetition.
    """
    d = {**scn.network.to_dict(), **case, "N": int(N), "n_basis": int(N), "k_anneal": None}
    p = NetworkParams(**d)
    m, nx = plant.n_inputs, plant.n_states
    cpu, spikes = [], 0
    for _ in range(repeats):
        net = EdgeNetwork(p, m, nx, scn.dt)
        rec = {"x": np.zeros((n + 1, nx)), "u_hat": np.zeros((n, m)),
               "u_applied": np.zeros((n, m)), "spikes": np.zeros((n, N), np.int16),
               "omega_row": np.zeros((n, N))}
        rec["x"][0] = plant.state
        kw = dict(lti=True, Ad=plant.Ad, Bd=plant.Bd, u_teacher=U[:n],
                  taught=np.ones(n, np.uint8), k_step=np.full(n, p.k), rec=rec)
        t0 = time.process_time()
        if stepper is None:
            net.run(0, n, **kw)
        else:
            stepper(net, 0, n, **kw)
        cpu.append(time.process_time() - t0)
        spikes = net.spike_count
    return statistics.median(cpu) / n, spikes


def growth(sizes, ops: float = 2e6, seconds: float = 60.0, repeats: int = 3) -> dict:
    """CPU time per control step against N (= Nb) for every case of :data:`CASES`, and the
    fitted log-log slope over the three largest sizes.

    Parameters
    ----------
    sizes : sequence of int
        Network sizes.
    ops : float
        About ``ops / N`` control steps per size (at least 200), so each size costs about
        as much.
    seconds : float
        Length of the teacher's path (s): caps the steps.
    repeats : int
        Timed repetitions per size.

    Returns
    -------
    dict
        ``{"N": {case: [{"N", "steps", "s_per_step", "spikes"}, ...]}, "slopes": {case: float}}``.
    """
    scn, plant, U = teacher_path(seconds)
    for case in CASES.values():  # compile or load the cache
        cpu_per_step(scn, plant, U, 10, case, 10, 1)
    res = {"N": {}, "slopes": {}}
    for label, case in CASES.items():
        rows = []
        for N in sizes:
            n = int(min(len(U), max(200, ops / N)))
            t, spk = cpu_per_step(scn, plant, U, N, case, n, repeats)
            rows.append({"N": int(N), "steps": n, "s_per_step": t, "spikes": spk})
        res["N"][label] = rows
        tail = rows[-3:]
        res["slopes"][label] = float(np.polyfit(np.log([r["N"] for r in tail]),
                                                np.log([r["s_per_step"] for r in tail]), 1)[0])
    return res


@contextlib.contextmanager
def live_network_cpu():
    """Within the block, every live-loop call of :meth:`EdgeNetwork.run` (not the rehearsal's,
    which passes ``eta``) adds its CPU time to ``tally["network"]`` and one to
    ``tally["calls"]``: the network's cost, kernel and call overhead, in the closed loop. By
    phase too: a call with a taught step adds its CPU and steps to ``taught_s`` and
    ``taught_steps``, the others to ``autonomous_s`` and ``autonomous_steps``.

    Yields
    ------
    dict
        The tally.
    """
    from neuroedge.snn import network as snn_network

    tally = {"network": 0.0, "calls": 0, "taught_s": 0.0, "taught_steps": 0,
             "autonomous_s": 0.0, "autonomous_steps": 0}
    orig = snn_network.EdgeNetwork.run

    def timed(self, n0, n1, **kw):
        c0 = time.process_time()
        orig(self, n0, n1, **kw)
        if kw.get("eta") is None:
            spent = time.process_time() - c0
            tally["network"] += spent
            tally["calls"] += 1
            phase = "taught" if np.any(kw["taught"][n0:n1]) else "autonomous"
            tally[f"{phase}_s"] += spent
            tally[f"{phase}_steps"] += n1 - n0

    snn_network.EdgeNetwork.run = timed
    try:
        yield tally
    finally:
        snn_network.EdgeNetwork.run = orig


def _live_split(name: str = "rendezvous-autonomy") -> dict:
    """One run of ``name``: the CPU of its live loop's network calls against the loop's wall."""
    from neuroedge.sim.runner import run

    with live_network_cpu() as spent:
        res = run(name)
    return {"scenario": name, "steps": int(res.summary["steps"]),
            "loop_wall_s": float(res.summary["wall_s"]), "network_cpu_s": spent["network"],
            "network_calls": spent["calls"]}


@register("speed", order=70)
def speed_section(out: Path, quick: bool) -> Section:
    """Front-page section: the network's cost against N, the kernel against NumPy, and the
    share of the network in a live loop.

    Parameters
    ----------
    out : Path
        The section's folder.
    quick : bool
        Fewer sizes.

    Returns
    -------
    Section
    """
    from neuroedge.report.speed_figures import growth_figure
    from neuroedge.snn.reference import reference_steps

    sizes = [10, 50, 200, 1000] if quick else [10, 20, 50, 100, 200, 500, 1000]
    g = growth(sizes, repeats=3)
    scn, plant, U = teacher_path(2.0)
    case = CASES["state basis, substep (10)"]
    t_kernel, spk_kernel = cpu_per_step(scn, plant, U, 50, case, len(U), 3)
    t_numpy, spk_numpy = cpu_per_step(scn, plant, U, 50, case, len(U), 1, reference_steps)
    split = _live_split()
    fig = growth_figure(g, Path(out) / "speed_growth.png")
    rows = [{"what": f"network alone, {label}, N = Nb = {r['N']}",
             "value": f"{r['s_per_step'] * 1e6:.2f} us per control step"}
            for label, rs in g["N"].items() for r in rs if r["N"] in (50, sizes[-1])]
    rows += [{"what": f"fitted slope over N = {sizes[-3]}..{sizes[-1]}, {label}",
              "value": f"{s:.2f} (expected 1)"} for label, s in g["slopes"].items()]
    rows.append({"what": "compiled kernel against the NumPy reference, N = 50, 200 steps",
                 "value": f"{t_numpy / t_kernel:.0f}x less CPU ({spk_kernel} and {spk_numpy} "
                          "spikes)"})
    rows.append({"what": f"{split['scenario']}: the live loop's network against the loop",
                 "value": f"{split['network_cpu_s']:.4f} s CPU in {split['network_calls']} "
                          f"calls, of a {split['loop_wall_s']:.4f} s loop "
                          f"({split['steps']} steps)"})
    for r in rows:
        r["measured"] = "this run"
    rows += bench_rows()
    return Section(
        title="Speed",
        text=("The network stepped alone on the rendezvous-autonomy plant (teacher and "
              "learning on at every step): CPU time per control step against N (= Nb). The "
              "kernels keep the slow weights factored (Omega_s = Omega_0 + D^T W, eq. 10's "
              "update lies in D^T's span), so a control step costs O(m (N + Nb)), slope 1. "
              "The last row splits one live loop (rehearsal excluded) into the network's calls "
              "and the rest: the authenticated link's messages, the plant, the monitor. The "
              "comparison with Nengo PES and Brian2 needs their environments and minutes, so "
              "`make run` does not run it: the rows measured at a date are `make bench`'s "
              "last run (benchmarks/results/*.json, with the commit they measured), the peers "
              "side by side in one process on one machine. One run each on a shared machine: "
              "read the ratios."),
        columns=["what", "value", "measured"],
        rows=rows,
        figures={"CPU per control step against N": fig},
        command=".venv/bin/python benchmarks/bench_growth.py; make bench (the peers, the "
                "sweep, the rehearsal)",
    )
