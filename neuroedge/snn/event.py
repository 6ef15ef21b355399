"""The event-driven integrator of the edge network (state basis): cost follows spikes.

With the state basis, ``psi = tanh(W_x^T (x / x_s) + theta)`` sees the plant's state once per
control step, so over a control step the teacher ``u``, the gain ``k``, ``psi`` and the command
input are constant and, between two spikes, the equations the sub-stepped kernel
(:func:`neuroedge.snn.kernel.run_steps`) approximates are linear with a closed-form solution.
With ``s`` the time since the last event, ``E(s) = exp(-lam s)``, ``a = D^T u / u_s``,
``g = D^T D r(0)``, ``l = eta |psi|^2`` (0 when not learning) and ``k`` (0 when not taught):

* (2)   ``r(s) = r(0) E(s)``, so ``D^T D r(s) = g E(s)`` and ``D^T e(s) = a - g E(s)``;
* (10)  ``Omega_s(s) = Omega_s(0) + eta (a s - g P1(s)) psi^T`` exactly, hence
  ``Omega_s psi`` moves by ``l (a s - g P1(s))``;
* (9)   ``V(s) = E V(0) + (F c + Omega_s(0) psi + k a) P1 - k g s E + l (a P2 - g Q)``,

with ``P1(s) = int_0^s E``, ``P2(s) = int_0^s E(s - t) t dt``, ``Q(s) = int_0^s E(s - t) P1(t)
dt`` (evaluated by series where ``lam s`` is small, so ``lam = 0`` is exact too). In the basis
``{1, s, E, s E}`` the second derivative of ``V_i(s) - T_i`` is ``E(s)`` times a linear function
of ``s``: it changes sign at most once, so each neuron's trajectory over the rest of the step
has at most three monotone pieces. The first threshold crossing (5) of each neuron is found
exactly: the step is split at the inflection point; on each piece an up-crossing exists iff
the piece ends above threshold, or it is concave and its maximum (the root of ``V'``) is above
threshold; the crossing time is then found by safeguarded Newton iteration to ~1e-15 s.
Without feedback and learning (``k = 0``, ``l = 0``: an autonomous edge) ``V(s) = V(0) E +
be P1`` relaxes monotonically to ``be / lam``: it crosses iff it ends the interval above
threshold, at ``s = -log1p(-(T - V(0)) / (be / lam - V(0))) / lam`` in closed form.

Spike rule (continuous time has no sub-step): the neuron that crosses first fires at that
instant; its fast reset ``-incr Omega_f[:, i]`` and ``r_i += incr`` are applied then, and any
neuron that the reset leaves above threshold fires at the same instant, the one furthest
above first (as the ``greedy`` rule), until none is above. The weights (10) are integrated
exactly: ``Omega_s += eta (int D^T e dt) psi^T`` once per control step, with the integral
accumulated in closed form over the intervals between spikes. The update lies in the column
space of ``D^T``, so it is applied to the factor of ``Omega_s = Omega_0 + D^T W``
(:class:`~neuroedge.snn.kernel.State`): ``W += eta (int e dt) psi^T``, with
``int e dt = (u / u_s) s - D r(0) P1(s)`` per interval. The counter of learning updates counts
one rank-1 update per learning control step (the work done).

Cost per control step: ``O(nx Nb)`` for the basis, ``O(m (N + Nb))`` for ``Omega_s psi`` and
the weight update, ``O(N)`` per spike (reset and the next crossing of every neuron), and
``O(N)`` for the step's end.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from neuroedge.snn.kernel import (
    C_LEARN_SUBSTEPS,
    C_SPIKES,
    _dt_times,
    _end_of_step,
    _gram_times,
    _learn,
    _omega_row0,
    _slow_input,
    _state_basis,
)

_NSERIES = 14  # terms of the series below lam s = 0.1: truncation < 0.1^14 / 16!
_ROOT_ITERS = 80


@njit(cache=True, inline="always")
def _scalars(lam, s):
    """``E(s), P1(s), P2(s), Q(s)`` (see the module docstring), stable for ``lam s -> 0``."""
    x = lam * s
    E = np.exp(-x)
    if x < 0.1:
        f1 = 0.0
        f2 = 0.0
        f3 = 0.0
        # f1 = sum (-x)^n / (n+1)!, f2 = sum (-x)^n / (n+2)!, f3 = sum (n+1) (-x)^n / (n+2)!
        term = 0.5  # (-x)^n / (n+2)! at n = 0
        for n in range(_NSERIES):
            f2 += term
            f3 += (n + 1) * term
            f1 += (n + 2) * term
            term *= -x / (n + 3)
        return E, s * f1, s * s * f2, s * s * f3
    em1 = -np.expm1(-x)  # 1 - E
    f1 = em1 / x
    f2 = (x - em1) / (x * x)
    f3 = (em1 - x * E) / (x * x)
    return E, s * f1, s * s * f2, s * s * f3


@njit(cache=True, inline="always")
def _eval(al, be, ga, de, ep, lam, s):
    """``V(s), V'(s), V''(s)`` of one neuron from its interval coefficients."""
    E, P1, P2, Q = _scalars(lam, s)
    v = al * E + be * P1 + ga * s * E + de * P2 + ep * Q
    d = be + ga * E + de * s + ep * P1
    v1 = d - lam * v
    v2 = de + (ep - lam * ga) * E - lam * v1
    return v, v1, v2


@njit(cache=True)
def _root(al, be, ga, de, ep, lam, Ti, lo, hi, order, tol):
    """Root of ``V - T`` (order 0; ``V(lo) <= T < V(hi)``) or of ``V'`` (order 1;
    ``V'(lo) > 0 > V'(hi)``) on ``[lo, hi]``: Newton steps kept inside the bracket,
    bisection where Newton leaves it."""
    s = 0.5 * (lo + hi)
    for _ in range(_ROOT_ITERS):
        v, v1, v2 = _eval(al, be, ga, de, ep, lam, s)
        if order == 0:
            f, df = v - Ti, v1
        else:  # -V' increases through 0 on a concave piece
            f, df = -v1, -v2
        if f > 0.0:
            hi = s
        else:
            lo = s
        if hi - lo < tol:
            break
        nxt = s - f / df if df != 0.0 else 0.5 * (lo + hi)
        if not (lo < nxt < hi):
            nxt = 0.5 * (lo + hi)
        if nxt == s:
            break
        s = nxt
    return hi if order == 0 else s


@njit(cache=True, inline="always")
def _relax_crossing(al, be, lam, Ti):
    """When ``V(s) = al E(s) + be P1(s)`` (no feedback ``k``, no learning: a relaxation to
    ``be / lam``) reaches ``Ti``, given ``al <= Ti`` and that it does: in closed form,
    ``E(s) = (Ti - be / lam) / (al - be / lam)`` (``s = (Ti - al) / be`` at ``lam = 0``)."""
    if lam == 0.0:
        return (Ti - al) / be
    return -np.log1p(-(Ti - al) / (be / lam - al)) / lam


@njit(cache=True, inline="always")
def _ends(al, be, ga, de, ep, lam, H, EH, P1H, P2H, QH):
    """``V'(0)``, ``V(H)``, ``V'(H)`` and ``V'' e^{lam s}`` at ``s = 0`` and ``s = H`` of one
    neuron from its interval coefficients (at 0: E = 1, P1 = P2 = Q = 0)."""
    v1_0 = be + ga - lam * al
    v2_0 = de + ep - lam * ga - lam * v1_0
    vH = al * EH + be * P1H + ga * H * EH + de * P2H + ep * QH
    v1_H = be + ga * EH + de * H + ep * P1H - lam * vH
    v2_H = de + (ep - lam * ga) * EH - lam * v1_H
    return v1_0, vH, v1_H, v2_0, v2_H / EH


@njit(cache=True, inline="always")
def _stays_below(al, Ti, H, v1_0, vH, h0, hH):
    """The cheap screen: ``V`` stays at or below ``Ti`` on ``[0, H]``. ``V'' e^{lam s}`` is
    linear in ``s``, so ``|V''| <= M = max(|h0|, |hH|)`` on ``[0, H]``, and either of two bounds
    suffices: Taylor's from the start, ``V(s) <= V(0) + max(V'(0), 0) s + M s^2 / 2``, or the
    interpolation error of the chord, ``V(s) <= max(V(0), V(H)) + M H^2 / 8``. What stays below
    over an interval stays below over any shorter one from the same start."""
    bound = max(abs(h0), abs(hH))
    return (al <= Ti) & (vH <= Ti) & (
        (al + max(v1_0, 0.0) * H + 0.5 * H * H * bound <= Ti)
        | (max(al, vH) + 0.125 * H * H * bound <= Ti))


@njit(cache=True, inline="always")
def _first_crossing(al, be, ga, de, ep, lam, Ti, H, EH, P1H, P2H, QH, tol):
    """Time of the first up-crossing of ``T`` by ``V`` on ``(0, H]`` (``V(0) <= T``), or -1;
    0 if ``V(0) > T`` already."""
    if al > Ti:
        return 0.0
    v1_0, vH, v1_H, h0, hH = _ends(al, be, ga, de, ep, lam, H, EH, P1H, P2H, QH)
    if _stays_below(al, Ti, H, v1_0, vH, h0, hH):
        return -1.0
    # V'' e^{lam s} is linear in s: split at its zero if it changes sign
    if h0 * hH < 0.0:
        sm = H * h0 / (h0 - hH)
        vm, v1_m, v2_m = _eval(al, be, ga, de, ep, lam, sm)
        # piece 1: [0, sm], curvature sign of h0
        c = _piece(al, be, ga, de, ep, lam, Ti, 0.0, sm, al, vm, v1_0, v1_m, h0 < 0.0, tol)
        if c >= 0.0:
            return c
        return _piece(al, be, ga, de, ep, lam, Ti, sm, H, vm, vH, v1_m, v1_H, hH < 0.0, tol)
    concave = h0 < 0.0 or hH < 0.0
    return _piece(al, be, ga, de, ep, lam, Ti, 0.0, H, al, vH, v1_0, v1_H, concave, tol)


@njit(cache=True)
def _piece(al, be, ga, de, ep, lam, Ti, p, q, vp, vq, v1p, v1q, concave, tol):
    """First up-crossing on a piece ``[p, q]`` of one curvature sign (``V(p) <= T``), or -1."""
    if vq > Ti:
        return _root(al, be, ga, de, ep, lam, Ti, p, q, 0, tol)
    if concave and v1p > 0.0 and v1q < 0.0:
        sm = _root(al, be, ga, de, ep, lam, Ti, p, q, 1, tol)
        vm, _, _ = _eval(al, be, ga, de, ep, lam, sm)
        if vm > Ti:
            return _root(al, be, ga, de, ep, lam, Ti, p, sm, 0, tol)
    return -1.0


@njit(cache=True, fastmath={"reassoc", "contract", "nsz"}, error_model="numpy", nogil=True)
def run_events(n0, n1, net, state, inputs, plant, rec):
    """Step the edge network (state basis) and the plant over control steps ``n0 <= n < n1``
    event by event: exact between spikes, spikes at their threshold-crossing times.

    Equations (seed numbering) and the spike rule: see the module docstring of
    :mod:`neuroedge.snn.event`; read-out (1), the plant's zero-order hold and the records are
    as in :func:`neuroedge.snn.kernel.run_steps`. ``net.substeps`` and ``net.h`` are unused;
    ``net.spike_rule`` is replaced by the event rule; ``net.basis_mode`` must be the state
    basis (checked by :class:`~neuroedge.snn.NetworkParams`).

    Parameters
    ----------
    n0, n1 : int
        Control steps ``n0 <= n < n1``.
    net : kernel.Net
        Fixed scalars and matrices.
    state : kernel.State
        ``V``, ``r``, ``W``, ``Omega_0``, ``counters`` (``Omega_0`` is read only).
    inputs : kernel.Inputs
        Teacher, taught flags, gain, learning rate, optional command input.
    plant : kernel.Plant
        ``lti``, ``Ad``, ``Bd``, ``hold_end``.
    rec : kernel.Rec
        Per-step records (written in place).
    """
    lam, incr, max_greedy, u_scale = net.lam, net.incr, net.max_greedy, net.u_scale
    D, G_cols, Omega_f_cols, T, M, theta, x_scale = (
        net.D, net.G_cols, net.Omega_f_cols, net.T, net.M, net.theta, net.x_scale)
    V, r, W, O0, counters = state.V, state.r, state.W, state.Omega_0, state.counters
    u_teacher, taught, k_step, eta, c_in = (
        inputs.u_teacher, inputs.taught, inputs.k_step, inputs.eta, inputs.c_in)
    has_c = c_in.shape[0] > 0
    lti, Ad, Bd = plant.lti, plant.Ad, plant.Bd
    rec_x, rec_uhat, rec_uapp, rec_spikes, rec_omega_row = (
        rec.x, rec.u_hat, rec.u_applied, rec.spikes, rec.omega_row)
    N = D.shape[1]
    m = D.shape[0]
    Nb = W.shape[1]
    nx = rec_x.shape[1]
    dt = net.h * net.substeps
    tol = 1e-13 * dt
    uhat = np.zeros(m)
    Gr = np.zeros(N)  # D^T D r, kept up to date
    psi = np.zeros(Nb)
    I_s = np.zeros(N)  # Omega_s psi
    wpsi = np.zeros(m)  # W psi
    a = np.zeros(N)  # D^T u / u_s
    um = np.zeros(m)  # u / u_s
    Fc = np.zeros(N)
    accm = np.zeros(m)  # int e dt over the control step
    be = np.zeros(N)
    quiet = np.zeros(N, dtype=np.bool_)  # V stays below threshold over the whole interval
    xs = np.zeros(nx)
    _gram_times(G_cols, r, Gr)

    for n in range(n0, n1):
        for j in range(m):
            s_ = 0.0
            for i in range(N):
                s_ += D[j, i] * r[i]
            uhat[j] = s_
            rec_uapp[n, j] = u_scale * s_
        teach = taught[n] != 0
        k = k_step[n] if teach else 0.0
        learn = teach and eta != 0.0
        for j in range(m):
            um[j] = u_teacher[n, j] / u_scale
            accm[j] = 0.0
        _dt_times(D, u_teacher[n], a, u_scale)
        if has_c:
            _dt_times(D, c_in[n], Fc, u_scale)
        psi2 = _state_basis(M, theta, x_scale, rec_x[n], xs, psi)
        _slow_input(D, W, O0, psi, wpsi, I_s)
        ell = eta * psi2 if learn else 0.0
        relax = k == 0.0 and not learn  # no feedback, no learning: pure relaxation

        t = 0.0
        while True:
            H = dt - t
            if H <= 0.0:
                break
            EH, P1H, P2H, QH = _scalars(lam, H)
            best = -1
            # interval coefficients: V = al E + be P1 + ga s E + de P2 + ep Q
            for i in range(N):
                be[i] = Fc[i] + I_s[i] + k * a[i]
            if not relax:  # one pass without branches (it vectorizes): who stays below
                for i in range(N):
                    ga, de, ep = -k * Gr[i], ell * a[i], -ell * Gr[i]
                    v1_0, vH, v1_H, h0, hH = _ends(V[i], be[i], ga, de, ep, lam, H, EH, P1H,
                                                   P2H, QH)
                    quiet[i] = _stays_below(V[i], T[i], H, v1_0, vH, h0, hH)
            for i in range(N):
                if relax:  # V = al E + be P1 is monotone: it crosses iff it ends above
                    al = V[i]
                    if al > T[i]:
                        sc = 0.0
                    elif al * EH + be[i] * P1H > T[i]:
                        sc = min(_relax_crossing(al, be[i], lam, T[i]), H)
                    else:
                        sc = -1.0
                elif quiet[i]:  # screened out over the whole interval (pass above)
                    sc = -1.0
                else:
                    sc = _first_crossing(V[i], be[i], -k * Gr[i], ell * a[i], -ell * Gr[i],
                                         lam, T[i], H, EH, P1H, P2H, QH, tol)
                if sc >= 0.0:
                    best = i
                    if sc < H:  # later neurons need only be searched up to here
                        H = sc
                        EH, P1H, P2H, QH = _scalars(lam, H)
            # ---- advance every neuron to t + H (the next spike or the end of the step)
            for i in range(N):
                al, ga = V[i], -k * Gr[i]
                V[i] = (al * EH + be[i] * P1H + ga * H * EH + ell * a[i] * P2H
                        - ell * Gr[i] * QH)
                if learn:  # Omega_s psi moves by l int D^T e over the interval
                    I_s[i] += ell * (a[i] * H - Gr[i] * P1H)
                Gr[i] *= EH
                r[i] *= EH
            for j in range(m):
                if learn:  # int e dt over the interval (uhat = D r at its start)
                    accm[j] += um[j] * H - uhat[j] * P1H
                uhat[j] *= EH
            t += H
            if best < 0:
                break
            # ---- spikes at this instant: the crossing neuron, then any left above threshold
            i = best
            fired = 0
            while True:
                r[i] += incr
                for l in range(N):
                    V[l] -= incr * Omega_f_cols[i, l]
                    Gr[l] += incr * G_cols[i, l]
                for j in range(m):
                    uhat[j] += incr * D[j, i]
                counters[C_SPIKES] += 1
                if rec_spikes.shape[0] > 0:
                    rec_spikes[n, i] += 1
                fired += 1
                if fired >= max_greedy:
                    break
                i = -1
                zbest = 0.0
                for l in range(N):
                    z = V[l] - T[l]
                    if z > zbest:
                        zbest = z
                        i = l
                if i < 0:
                    break

        if learn:
            counters[C_LEARN_SUBSTEPS] += 1
            for j in range(m):
                accm[j] *= eta
            _learn(W, accm, psi)
        if rec_omega_row.shape[0] > 0:
            _omega_row0(D, W, O0, rec_omega_row[n])
        _end_of_step(n, uhat, u_scale, rec_uhat, lti, Ad, Bd, rec_x, rec_uapp, plant.hold_end)
