"""The compiled per-step kernel of the edge network. Everything hot lives in :func:`run_steps`."""

from __future__ import annotations

import numpy as np
from numba import njit

SPIKE_ONE = 0  # at most one spike per sub-step: the neuron furthest above threshold
SPIKE_ALL = 1  # every neuron above threshold fires (the seed's literal scheme)
SPIKE_GREEDY = 2  # fire the furthest above threshold, reset, repeat until none is above

BASIS_RATE = 0  # psi = tanh(M^T r + theta)       (seed, below eq. 7)
BASIS_STATE = 1  # psi = tanh(W_x^T (x / x_s) + theta)   (SPEC "Edge autonomy")

# counters[] slots
C_SPIKES = 0
C_LEARN_SUBSTEPS = 1


@njit(cache=True, inline="always")
def _tanh(x):
    """tanh through one exp (about twice as fast as libm's tanh here); absolute error
    below 3e-16, which is all that matters for a basis function entering linearly."""
    if x > 20.0:
        return 1.0
    if x < -20.0:
        return -1.0
    e = np.exp(2.0 * x)
    return (e - 1.0) / (e + 1.0)


@njit(cache=True, fastmath={"reassoc", "contract", "nsz"}, error_model="numpy", nogil=True)
def run_steps(
    n0, n1, substeps, h, lam, incr, spike_rule, max_greedy, basis_mode, u_scale,
    D, G, Omega_f, Omega_s, T, M, theta, x_scale,
    V, r,
    lti, Ad, Bd,
    u_teacher, taught, k_step, eta, c_in,
    rec_x, rec_uhat, rec_uapp, rec_spikes, rec_omega_row, counters,
):
    """Step the edge network and the plant over control steps ``n0 <= n < n1``.

    Each control step of length ``dt = substeps * h`` runs ``substeps`` sub-steps of the
    network. Symbols are the seed's (``m`` outputs, ``N`` neurons, ``Nb`` basis functions);
    the network works in units of ``u / u_scale``.

    Equations stepped (seed numbering):

    * (1)  ``u_hat = u_scale * D r``: read out at the start of control step n and held
      (zero-order hold) on the plant over the step (``rec_uapp[n]``, causal: the network has
      seen the teacher up to step n - 1), and at the end of the step (``rec_uhat[n]``: the
      network's reproduction of the u of step n, what the seed's error figures compare).
    * (2)  ``dr/dt = -lam r + s``: exact exponential decay over a sub-step; a spike of neuron i
      adds ``incr`` to ``r_i`` (``incr = 1``: delta spikes; ``incr = dt``: the seed authors'
      0/1 spike held over a control step).
    * (5)  thresholds ``T_i`` (precomputed by the caller, generalised to ``incr``).
    * (9)  ``dV/dt = -lam V + F c - Omega_f s + Omega_s psi + k D^T e``, ``F = D^T``,
      ``Omega_f = D^T D + mu I``, ``e = u/u_scale - D r``; exponential integrator for the leak
      with the inputs held over the sub-step; the fast reset ``-incr * Omega_f[:, i]`` is
      applied at the spike. ``k D^T e`` and learning act only at steps where ``taught`` is 1.
    * the dendritic basis ``psi = tanh(M^T r + theta)`` (rate mode, per sub-step, with
      ``M^T r`` kept up to date incrementally) or ``psi = tanh(M^T (x / x_scale) + theta)``
      (state mode, from the plant's measured state, once per control step).
    * (10) ``dOmega_s/dt = eta (D^T e) psi^T``: explicit Euler per sub-step. Row i changes only
      through neuron i's error projection ``(D^T e)_i`` and the presynaptic basis ``psi``.
      In rate mode a sub-step's update is applied at the start of the next one, in the same
      pass over ``Omega_s`` that forms ``Omega_s psi`` (the same arithmetic, one memory pass),
      and flushed at the end of each control step. In state mode ``psi`` is fixed over the
      control step, so ``Omega_s psi`` moves by ``eta h |psi|^2 D^T e`` per sub-step and the
      rank-1 update of ``Omega_s`` is applied once at the end of the step (exactly equal).

    Spike rule: ``SPIKE_ONE`` lets at most one neuron (the one furthest above threshold) fire
    per sub-step; ``SPIKE_ALL`` fires every neuron above threshold; ``SPIKE_GREEDY`` fires the
    neuron furthest above threshold, applies its fast reset, and repeats until no neuron is
    above threshold (at most ``max_greedy`` spikes per sub-step): every spike still lowers the
    coding cost, and the output is not rate-limited to one spike per sub-step.

    The plant: if ``lti`` is true, ``x[n+1] = Ad x[n] + Bd u_app[n]`` (exact ZOH); otherwise the
    caller steps the plant and writes ``rec_x[n]`` before calling with ``n1 = n0 + 1``.

    State ``V``, ``r``, ``Omega_s`` and ``counters`` are updated in place; per-step records
    (``rec_*``) are written at index ``n``.
    """
    N = D.shape[1]
    m = D.shape[0]
    Nb = Omega_s.shape[1]
    nx = rec_x.shape[1]
    dec = np.exp(-lam * h)
    # exact integral of exp(-lam s) over one sub-step (-> h as lam -> 0)
    phi = h if lam * h < 1e-12 else -np.expm1(-lam * h) / lam
    uhat = np.zeros(m)
    Gr = np.zeros(N)  # D^T D r, kept up to date
    y = np.zeros(Nb)  # M^T r (rate mode)
    psi = np.zeros(Nb)
    I_s = np.zeros(N)  # Omega_s psi
    DTu = np.zeros(N)  # D^T u / u_scale
    DTe = np.zeros(N)
    Fc = np.zeros(N)
    acc = np.zeros(N)  # sum over sub-steps of h * D^T e (state mode, lazy rank-1 update)
    z = np.zeros(N)
    gpend = np.zeros(N)  # rate mode: eta h D^T e of the previous sub-step, not yet applied
    psi_prev = np.zeros(Nb)
    pending = False
    # D^T D r and M^T r at the start of the block; kept up to date through leak and spikes
    for i in range(N):
        s_ = 0.0
        for l in range(N):
            s_ += G[i, l] * r[l]
        Gr[i] = s_
    if basis_mode == BASIS_RATE:
        for b in range(Nb):
            y[b] = 0.0
        for i in range(N):
            ri = r[i]
            for b in range(Nb):
                y[b] += M[i, b] * ri

    for n in range(n0, n1):
        # ---- read-out (1) and the state the sub-steps start from
        for j in range(m):
            s_ = 0.0
            for i in range(N):
                s_ += D[j, i] * r[i]
            uhat[j] = s_
            rec_uapp[n, j] = u_scale * s_
        teach = taught[n] != 0
        k = k_step[n]
        learn = teach and eta != 0.0
        for i in range(N):
            s_ = 0.0
            c_ = 0.0
            for j in range(m):
                s_ += D[j, i] * u_teacher[n, j]
                c_ += D[j, i] * c_in[n, j]
            DTu[i] = s_ / u_scale
            Fc[i] = c_ / u_scale
        if basis_mode == BASIS_STATE:
            for b in range(Nb):
                s_ = theta[b]
                for q in range(nx):
                    s_ += M[q, b] * rec_x[n, q] / x_scale[q]
                psi[b] = np.tanh(s_)
            for i in range(N):
                s_ = 0.0
                for b in range(Nb):
                    s_ += Omega_s[i, b] * psi[b]
                I_s[i] = s_
                acc[i] = 0.0
        psi2 = 0.0
        if basis_mode == BASIS_STATE:
            for b in range(Nb):
                psi2 += psi[b] * psi[b]

        for _ in range(substeps):
            # ---- dendritic basis and slow input Omega_s psi
            if basis_mode == BASIS_RATE:
                for b in range(Nb):
                    psi[b] = _tanh(y[b] + theta[b])
                # one pass over Omega_s: the previous sub-step's update (10), deferred to here,
                # then the slow input with the new basis
                for i in range(N):
                    s_ = 0.0
                    if pending:
                        g = gpend[i]
                        for b in range(Nb):
                            w = Omega_s[i, b] + g * psi_prev[b]
                            Omega_s[i, b] = w
                            s_ += w * psi[b]
                    else:
                        for b in range(Nb):
                            s_ += Omega_s[i, b] * psi[b]
                    I_s[i] = s_
                pending = False
            # ---- error projection D^T e = D^T u - D^T D r
            if teach:
                for i in range(N):
                    DTe[i] = DTu[i] - Gr[i]
            # ---- membrane potentials (9)
            for i in range(N):
                drive = Fc[i] + I_s[i]
                if teach:
                    drive += k * DTe[i]
                V[i] = dec * V[i] + phi * drive
            # ---- plasticity (10)
            if learn:
                counters[C_LEARN_SUBSTEPS] += 1
                if basis_mode == BASIS_RATE:
                    # applied at the start of the next sub-step (or the end of the step)
                    for i in range(N):
                        gpend[i] = eta * h * DTe[i]
                    for b in range(Nb):
                        psi_prev[b] = psi[b]
                    pending = True
                else:
                    # psi is fixed over the control step: Omega_s psi moves by eta h |psi|^2 D^T e
                    for i in range(N):
                        acc[i] += h * DTe[i]
                        I_s[i] += eta * h * psi2 * DTe[i]
            # ---- leak of r (2) and of the quantities derived from it
            for i in range(N):
                r[i] *= dec
                Gr[i] *= dec
            for j in range(m):
                uhat[j] *= dec
            if basis_mode == BASIS_RATE:
                for b in range(Nb):
                    y[b] *= dec
            # ---- spikes (threshold (5)) and fast reset Omega_f
            for i in range(N):
                z[i] = V[i] - T[i]
            fired = 0
            while True:
                best = -1
                zbest = 0.0
                for i in range(N):
                    if z[i] > zbest:
                        zbest = z[i]
                        best = i
                if best < 0:
                    break
                i = best
                r[i] += incr
                for l in range(N):
                    V[l] -= incr * Omega_f[l, i]
                    Gr[l] += incr * G[l, i]
                for j in range(m):
                    uhat[j] += incr * D[j, i]
                if basis_mode == BASIS_RATE:
                    for b in range(Nb):
                        y[b] += incr * M[i, b]
                counters[C_SPIKES] += 1
                rec_spikes[n, i] += 1
                fired += 1
                if spike_rule == SPIKE_ONE:
                    break
                if spike_rule == SPIKE_ALL:
                    z[i] = 0.0  # each neuron above threshold fires once, all at the same time
                elif fired < max_greedy:
                    for l in range(N):  # greedy: the reset is felt before the next choice
                        z[l] = V[l] - T[l]
                else:
                    break

        if learn and basis_mode == BASIS_STATE:
            for i in range(N):
                g = eta * acc[i]
                for b in range(Nb):
                    Omega_s[i, b] += g * psi[b]
        if pending:  # rate mode: the last sub-step's update
            for i in range(N):
                g = gpend[i]
                for b in range(Nb):
                    Omega_s[i, b] += g * psi_prev[b]
            pending = False
        for b in range(Nb):
            rec_omega_row[n, b] = Omega_s[0, b]
        for j in range(m):
            s_ = 0.0
            for i in range(N):
                s_ += D[j, i] * r[i]
            rec_uhat[n, j] = u_scale * s_
        # ---- plant, exact zero-order hold on the output read at t_n
        if lti:
            for q in range(nx):
                s_ = 0.0
                for p in range(nx):
                    s_ += Ad[q, p] * rec_x[n, p]
                for j in range(m):
                    s_ += Bd[q, j] * rec_uapp[n, j]
                rec_x[n + 1, q] = s_
