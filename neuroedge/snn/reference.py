"""A plain NumPy implementation of the same equations as :func:`kernel.run_steps`.

Written directly from the seed's equations, dense and without the kernel's incremental
bookkeeping (``D^T D r``, ``M^T r`` and the lazy rank-1 weight update are recomputed or applied
literally every sub-step). It is slow on purpose: tests check the compiled kernel against it,
and benchmarks measure the kernel against it side by side.
"""

from __future__ import annotations

import numpy as np

from neuroedge.snn.kernel import (
    BASIS_RATE,
    C_LEARN_SUBSTEPS,
    C_SPIKES,
    SPIKE_ALL,
    SPIKE_ONE,
)


def reference_steps(net, n0, n1, *, lti, Ad, Bd, u_teacher, taught, k_step, rec, c_in=None,
                    max_greedy=10_000):
    """Step ``net`` (an :class:`~neuroedge.snn.EdgeNetwork`) over control steps [n0, n1).

    Parameters
    ----------
    net : EdgeNetwork
        The network (its ``V``, ``r``, ``counters`` are updated in place; ``Omega_s`` is
        stepped dense, as an N x Nb matrix, and assigned back at the end).
    n0, n1 : int
        Control steps ``n0 <= n < n1``.
    lti, Ad, Bd, u_teacher, taught, k_step, rec, c_in
        As in :meth:`EdgeNetwork.run`.
    max_greedy : int
        Guard on spikes per sub-step (greedy rule).
    """
    from neuroedge.snn.network import BASIS_INPUTS, SPIKE_RULES

    p = net.params
    rule = SPIKE_RULES[p.effective_spike_rule]
    mode = BASIS_INPUTS[p.basis_input]
    h, lam, a, us, eta = net.h, p.lam, net.incr, p.output_scale, p.eta
    D, Of, T, M, th = net.D, net.Omega_f, net.T, net.M, net.theta
    V, r, Os = net.V, net.r, net.Omega_s  # a copy: stepped dense here
    dec = np.exp(-lam * h)
    phi = h if lam * h < 1e-12 else -np.expm1(-lam * h) / lam
    for n in range(n0, n1):
        rec["u_applied"][n] = us * (D @ r)  # eq. (1), held on the plant over step n
        teach = bool(taught[n])
        x = rec["x"][n]
        for _ in range(p.effective_substeps):
            if mode == BASIS_RATE:
                psi = np.tanh(M.T @ r + th)
            else:
                psi = np.tanh(M.T @ (x / net.x_scale) + th)
            e = u_teacher[n] / us - D @ r
            drive = Os @ psi
            if c_in is not None:
                drive = D.T @ (c_in[n] / us) + drive
            if teach:
                drive = drive + k_step[n] * (D.T @ e)
            V[:] = dec * V + phi * drive  # eq. (9) between spikes
            if teach and eta != 0.0:
                net.counters[C_LEARN_SUBSTEPS] += 1
                Os += eta * h * np.outer(D.T @ e, psi)  # eq. (10)
            r *= dec  # eq. (2)
            z = V - T
            if rule == SPIKE_ALL:  # every neuron above threshold, all at once
                fire = list(np.flatnonzero(z > 0))
                for i in fire:
                    V -= a * Of[:, i]
                    r[i] += a
            else:  # one, or greedy: each reset is felt before the next choice
                fire = []
                while len(fire) < (1 if rule == SPIKE_ONE else max_greedy):
                    i = int(np.argmax(z))
                    if z[i] <= 0:
                        break
                    fire.append(i)
                    V -= a * Of[:, i]
                    r[i] += a
                    z = V - T
            for i in fire:
                rec["spikes"][n, i] += 1
            net.counters[C_SPIKES] += len(fire)
        rec["omega_row"][n] = Os[0]
        rec["u_hat"][n] = us * (D @ r)  # the reproduction of u at the end of step n
        if lti:
            rec["x"][n + 1] = Ad @ x + Bd @ rec["u_applied"][n]
    net.Omega_s = Os
