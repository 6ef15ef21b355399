"""Brian2 on neuroedge's task, run inside Brian2's own environment (never the project's venv).

    python3.11 -m venv benchmarks/.venv-brian2
    benchmarks/.venv-brian2/bin/pip install -r benchmarks/brian2-requirements.txt
    benchmarks/.venv-brian2/bin/python benchmarks/bench_brian2.py --task T.json --mode closed \
        --out R.json

Called by benchmarks/bench_peers.py, which writes the task (the plant's zero-order hold, the
LQR gain, the network's matrices drawn by neuroedge) and reads the result. This file imports
no neuroedge: Brian2 2.9.0 needs numpy < 2.4, the project pins 2.4.

The network is the same EBN as neuroedge's (seed eq. 1, 2, 5, 6, 9, 10) with the state basis,
written as Brian2 equations (integrated by Brian2's ``exponential_euler`` method, the inputs
held over a step as in neuroedge's kernel, at its clock dt = the sub-step h):

* ``dV/dt = -lam V + I_s + k (a - Gr)``, ``dGr/dt = -lam Gr`` (``Gr = D^T D r``),
  ``dr/dt = -lam r``, ``dacc/dt = a - Gr`` (the integral of ``D^T e`` for eq. (10));
* threshold ``V > T``, reset ``r += incr``; all-to-all synapses (self included) apply the fast
  reset ``V_post -= incr Omega_f[post, pre]`` and ``Gr_post += incr G[post, pre]`` at the spike.
  Brian2 fires every neuron above threshold in a time step (neuroedge's ``all`` rule).

Modes:

* ``closed``: the rendezvous closed loop on the ``cython`` runtime target. A
  ``network_operation`` every control step dt reads ``u_hat = u_s D r``, steps the plant
  ``x <- Ad x + Bd u_hat`` (zero-order hold), applies the weight update
  ``Omega_s += eta acc psi^T`` (exact integral over the step, as neuroedge's state basis),
  forms ``psi = tanh(W_x^T (x / x_s) + theta)``, ``I_s = Omega_s psi`` and the teacher
  ``a = D^T (-K x) / u_s`` (the cloud's LQR on the measured state, on for the whole run).
* ``open``: the open tracking network (no plant, no learning) on ``cpp_standalone``: the
  teacher ``a(t) = D^T u(t) / u_s`` from a ``TimedArray`` of the rendezvous's LQR input.

Output JSON: wall times (``wall_s`` of ``run()``; for standalone also code generation and
compilation separately), spikes, normalized error ``||u - u_hat|| / ||u||`` (``u_hat`` at the
end of each control step), final position error; for ``closed`` also the causal error
``normalized_control_error_applied`` (``u_hat`` replaced by the u the plant was stepped with
over each control step: the ``u_hat`` read at the end of the previous step, 0 over step 0).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", required=True)
    ap.add_argument("--mode", choices=("closed", "open"), required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    task = json.loads(open(args.task).read())
    import brian2 as b2

    t_import = time.perf_counter()
    net_p = task["network"]
    N = int(net_p["N"])
    lam, k, eta, us, incr = (float(net_p[n]) for n in ("lam", "k", "eta", "u_s", "incr"))
    D = np.array(net_p["D"])
    G = D.T @ D
    Of = np.array(net_p["Omega_f"])
    thr = np.array(net_p["T"])
    h = float(task["h"])
    dt = float(task["dt"])
    n_steps = int(task["n_steps"])
    duration = n_steps * dt
    if args.mode == "open":
        tmp = tempfile.mkdtemp(prefix="brian2-standalone-")
        b2.set_device("cpp_standalone", directory=tmp, build_on_run=True)
    else:
        b2.prefs.codegen.target = "cython"
    b2.defaultclock.dt = h * b2.second
    eqs = """
    dV/dt = (-lam_ * V + Is + kk * (a - Gr)) / second : 1
    dGr/dt = -lam_ * Gr / second : 1
    dr/dt = -lam_ * r / second : 1
    dacc/dt = (a - Gr) / second : 1
    Is : 1
    T : 1 (constant)
    """
    ns = {"lam_": lam, "kk": k, "incr": incr}
    if args.mode == "open":
        U = np.array(task["u"])  # (n_steps, m)
        A = (U @ D) / us  # a(t) per neuron: D^T u / u_s
        a_arr = b2.TimedArray(A, dt=dt * b2.second)
        ns["a_arr"] = a_arr
        eqs += "a = a_arr(t, i) : 1\n"
    else:
        eqs += "a : 1\n"
    grp = b2.NeuronGroup(N, eqs, threshold="V > T", reset="r += incr", method="exponential_euler",
                         namespace=ns)
    grp.T = thr
    syn = b2.Synapses(grp, grp, "wf : 1\nwg : 1", on_pre="V_post -= wf\nGr_post += wg")
    pre, post = np.repeat(np.arange(N), N), np.tile(np.arange(N), N)
    syn.connect(i=pre, j=post)  # all to all, self included
    syn.wf = incr * Of[post, pre]
    syn.wg = incr * G[post, pre]
    spk = b2.SpikeMonitor(grp, record=False)
    objs = [grp, syn, spk]
    out = {"mode": args.mode, "brian2": b2.__version__, "N": N, "h": h, "dt": dt,
           "n_steps": n_steps}
    if args.mode == "closed":
        Ad, Bd, K = (np.array(task[n]) for n in ("Ad", "Bd", "K"))
        Wx, theta, xs = (np.array(net_p[n]) for n in ("Wx", "theta", "x_scale"))
        Os = np.zeros((N, Wx.shape[1]))
        st = {"x": np.array(task["x0"], float), "n": 0, "psi": None}
        U_rec = np.zeros((n_steps, D.shape[0]))
        Uh_rec = np.zeros((n_steps, D.shape[0]))
        Ua_rec = np.zeros((n_steps, D.shape[0]))  # the u the plant was stepped with

        def control_step():
            n = st["n"]
            r = np.asarray(grp.r[:])
            u_hat = us * (D @ r)
            if n > 0:  # the end of step n - 1: its reproduction, its weight update, the plant
                Uh_rec[n - 1] = u_hat
                Os[:] += eta * np.outer(np.asarray(grp.acc[:]), st["psi"])
                Ua_rec[n - 1] = st["u_app"]
                st["x"] = Ad @ st["x"] + Bd @ Ua_rec[n - 1]
            if n >= n_steps:
                return
            x = st["x"]
            psi = np.tanh(Wx.T @ (x / xs) + theta)
            u = -K @ x
            U_rec[n] = u
            grp.acc = 0.0
            grp.Is = Os @ psi
            grp.a = D.T @ (u / us)
            st["psi"], st["u_app"], st["n"] = psi, u_hat, n + 1

        objs.append(b2.NetworkOperation(control_step, dt=dt * b2.second, when="start"))
        net = b2.Network(*objs)
        t0 = time.perf_counter()
        net.run(duration * b2.second)
        out["wall_s"] = time.perf_counter() - t0
        control_step()  # close the last step (the operation runs at the start of each step)
        out["normalized_control_error"] = float(np.linalg.norm(U_rec - Uh_rec)
                                                / np.linalg.norm(U_rec))
        out["normalized_control_error_applied"] = float(np.linalg.norm(U_rec - Ua_rec)
                                                        / np.linalg.norm(U_rec))
        out["final_position_error_m"] = float(np.linalg.norm(st["x"][:3]))
        out["target"] = "cython (runtime)"
    else:
        mon = b2.StateMonitor(grp, "r", record=True, dt=dt * b2.second, when="end")
        objs.append(mon)
        net = b2.Network(*objs)
        t0 = time.perf_counter()
        net.run(duration * b2.second)
        out["wall_s"] = time.perf_counter() - t0  # code generation + compile + run
        dev = b2.get_device()
        out["run_s"] = float(getattr(dev, "_last_run_time", float("nan")))
        out["codegen_compile_s"] = out["wall_s"] - out["run_s"]
        Uh = us * (D @ np.asarray(mon.r[:]))  # (m, n_steps)
        U = np.array(task["u"])
        n_rec = min(Uh.shape[1], U.shape[0])
        out["normalized_control_error"] = float(
            np.linalg.norm(U[:n_rec] - Uh[:, :n_rec].T) / np.linalg.norm(U[:n_rec]))
        out["target"] = "cpp_standalone"
    out["spikes"] = int(spk.num_spikes)
    out["setup_s"] = time.perf_counter() - t_import - out["wall_s"]
    open(args.out, "w").write(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
