"""The compiled per-step kernel of the edge network. Everything hot lives in :func:`run_steps`.

The kernel's arguments are five named tuples, defined here and nowhere else: :class:`Net`
(what is fixed for a run), :class:`State` (what the kernel updates in place), :class:`Inputs`
(what arrives per control step), :class:`Plant` (the plant's exact zero-order hold) and
:class:`Rec` (the per-step records it writes). Numba compiles one specialisation per tuple
type; field access is resolved at compile time, so the hot loop is the same code as with
positional arguments.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

SPIKE_ONE = 0  # at most one spike per sub-step: the neuron furthest above threshold
SPIKE_ALL = 1  # every neuron above threshold fires (the seed's literal scheme)
SPIKE_GREEDY = 2  # fire the furthest above threshold, reset, repeat until none is above
SPIKE_CAPPED = 3  # greedy, but each neuron fires at most once per sub-step

BASIS_RATE = 0  # psi = tanh(M^T r + theta)       (seed, below eq. 7)
BASIS_STATE = 1  # psi = tanh(W_x^T (x / x_s) + theta)   (the state basis)

# counters[] slots
C_SPIKES = 0
C_LEARN_SUBSTEPS = 1


class Net(NamedTuple):
    """What is fixed over a run: scalars of the scheme and the network's fixed matrices.

    Attributes
    ----------
    substeps : int
        Sub-steps per control step.
    h : float
        Sub-step (s).
    lam : float
        Leak rate lambda (1/s), eq. (2), (9).
    incr : float
        What one spike adds to ``r_i``.
    spike_rule : int
        ``SPIKE_ONE``, ``SPIKE_ALL``, ``SPIKE_GREEDY`` or ``SPIKE_CAPPED``.
    max_greedy : int
        Guard on spikes per sub-step (greedy rule).
    basis_mode : int
        ``BASIS_RATE`` or ``BASIS_STATE``.
    u_scale : float
        ``u_s``: the network encodes ``u / u_s``.
    D : ndarray (m, N)
        Decoder, eq. (1).
    G_cols : ndarray (N, N)
        ``(D^T D)^T``: row i is column i of ``D^T D``, so a spike's update reads contiguous
        memory (the matrix is symmetric only up to rounding, so it is transposed, not assumed).
    Omega_f_cols : ndarray (N, N)
        ``Omega_f^T``, of the fast weights ``Omega_f = D^T D + mu I``, eq. (6); row i is the
        reset of neuron i's spike.
    T : ndarray (N,)
        Thresholds, eq. (5).
    M : ndarray (N or nx, Nb)
        Basis gains (``M`` in rate mode, ``W_x`` in state mode).
    theta : ndarray (Nb,)
        Basis biases.
    x_scale : ndarray (nx,)
        ``x_s`` (state mode).
    """

    substeps: int
    h: float
    lam: float
    incr: float
    spike_rule: int
    max_greedy: int
    basis_mode: int
    u_scale: float
    D: np.ndarray
    G_cols: np.ndarray
    Omega_f_cols: np.ndarray
    T: np.ndarray
    M: np.ndarray
    theta: np.ndarray
    x_scale: np.ndarray


class State(NamedTuple):
    """What the kernel updates in place.

    The slow weights are kept factored: ``Omega_s = Omega_0 + D^T W``. Eq. (10) changes
    ``Omega_s`` by ``eta (D^T e) psi^T``, always in the column space of ``D^T`` (N x m), so
    everything the network learns is the m x Nb matrix ``W`` (``dW/dt = eta e psi^T``), and
    ``Omega_s psi = D^T (W psi)`` costs ``m (N + Nb)`` instead of ``N Nb`` (exact in exact
    arithmetic; the rounding differs). ``Omega_0`` is the part set from outside (an upload),
    none when the weights start at zero as the seed's do.

    Attributes
    ----------
    V : ndarray (N,)
        Membrane potentials.
    r : ndarray (N,)
        Filtered spike trains (rates), eq. (2).
    W : ndarray (m, Nb)
        Learned slow weights in the decoder's span, ``Omega_s = Omega_0 + D^T W``.
    Omega_0 : ndarray (N, Nb) or (0, Nb)
        Slow weights set from outside (zero rows: none).
    counters : ndarray (2,) int64
        ``counters[C_SPIKES]``, ``counters[C_LEARN_SUBSTEPS]``.
    """

    V: np.ndarray
    r: np.ndarray
    W: np.ndarray
    Omega_0: np.ndarray
    counters: np.ndarray


class Inputs(NamedTuple):
    """What arrives per control step ``n``.

    Attributes
    ----------
    u_teacher : ndarray (n_steps, m)
        The teacher's ``u`` (0 where none).
    taught : ndarray (n_steps,) uint8
        1 where feedback ``k D^T e`` and learning act.
    k_step : ndarray (n_steps,)
        Feedback gain per step.
    eta : float
        Learning rate of eq. (10).
    c_in : ndarray (n_steps, m) or (0, m)
        Command input ``c`` of eq. (9) (enters as ``F c``, ``F = D^T``); zero rows: none
        (the closed loop has none; the term is then skipped).
    """

    u_teacher: np.ndarray
    taught: np.ndarray
    k_step: np.ndarray
    eta: float
    c_in: np.ndarray


class Plant(NamedTuple):
    """The plant stepped inside the kernel.

    Attributes
    ----------
    lti : bool
        True: ``x[n+1] = Ad x[n] + Bd u_app[n]`` in the kernel; False: the caller steps the plant.
    Ad : ndarray (nx, nx)
        Exact zero-order-hold state matrix.
    Bd : ndarray (nx, m)
        Exact zero-order-hold input matrix.
    hold_end : bool
        False (causal): the plant holds the output read at the start of step ``n``, before
        the network has seen the teacher's ``u[n]``. True: it holds the output at the end of
        step ``n`` (``u`` computed, the network stepped toward it, then ``u_hat`` applied):
        the naive simulation order, not causal for a real edge (``u_applied[n]`` is then the
        end-of-step output).
    """

    lti: bool
    Ad: np.ndarray
    Bd: np.ndarray
    hold_end: bool


class Rec(NamedTuple):
    """Per-step records, written at index ``n``.

    Attributes
    ----------
    x : ndarray (n_steps + 1, nx)
        Plant state (read at ``n``; written at ``n + 1`` when the plant is LTI).
    u_hat : ndarray (n_steps, m)
        Output at the end of step ``n``.
    u_applied : ndarray (n_steps, m)
        Output held on the plant over step ``n``: the one at its start (at its end when
        :attr:`Plant.hold_end`).
    spikes : ndarray (n_steps, N) int16 or (0, N)
        Spikes per neuron and step (zero rows: not recorded; ``counters`` still count).
    omega_row : ndarray (n_steps, Nb) or (0, Nb)
        First row of ``Omega_s`` at the end of each step (zero rows: not recorded).
    """

    x: np.ndarray
    u_hat: np.ndarray
    u_applied: np.ndarray
    spikes: np.ndarray
    omega_row: np.ndarray


#: 1 / k! for k = 13 down to 1: the Taylor polynomial of expm1 below
_EXPM1_TAYLOR = tuple(1.0 / math.factorial(k) for k in range(13, 0, -1))


@njit(cache=True, inline="always", fastmath={"reassoc", "contract", "nsz"},
      error_model="numpy")
def _tanh(x):
    """tanh in arithmetic only (no libm call, no branch), so a loop of it vectorizes: about
    2.5x faster than one exp per element here. ``tanh(x) = E / (E + 2)`` with
    ``E = expm1(2 |x|)``, ``2 |x|`` clamped at 40 (tanh = 1 in double precision); ``E`` is the
    Taylor polynomial of ``expm1`` to degree 13 at ``2 |x| / 128 <= 0.3125`` (truncation below
    1e-16 relative), doubled seven times by ``expm1(2 u) = expm1(u) (expm1(u) + 2)``, which
    keeps the relative error small near 0. Against NumPy's tanh: absolute error below 5e-16,
    relative below 1e-15 (``tests/test_snn.py``); NaN stays NaN."""
    a = x if x >= 0.0 else -x
    a = a if a < 20.0 else 20.0
    t = a * (2.0 / 128.0)
    p = 0.0
    for c in _EXPM1_TAYLOR:
        p = p * t + c
    E = p * t
    for _ in range(7):
        E = E * (E + 2.0)
    th = E / (E + 2.0)
    return th if x >= 0.0 else (-th if x < 0.0 else x)


@njit(cache=True, inline="always")
def _end_of_step(n, uhat, u_scale, rec_uhat, lti, Ad, Bd, rec_x, rec_uapp, hold_end):
    """The end of control step ``n``, shared by both integrators: eq. (1) ``u_hat = u_s D r``
    into ``rec_uhat[n]`` (``uhat``: ``D r``, kept up to date through the step's leak and
    spikes); with ``hold_end`` it also becomes the held output ``rec_uapp[n]``; then (LTI
    plants) the exact zero-order-hold step ``x[n+1] = Ad x[n] + Bd u_app[n]`` on the held
    output (read at the start of the step unless ``hold_end``)."""
    m = uhat.shape[0]
    nx = rec_x.shape[1]
    for j in range(m):
        rec_uhat[n, j] = u_scale * uhat[j]
        if hold_end:
            rec_uapp[n, j] = rec_uhat[n, j]
    if lti:
        for q in range(nx):
            s_ = 0.0
            for p in range(nx):
                s_ += Ad[q, p] * rec_x[n, p]
            for j in range(m):
                s_ += Bd[q, j] * rec_uapp[n, j]
            rec_x[n + 1, q] = s_


@njit(cache=True, inline="always")
def _gram_times(G_cols, r, out):
    """``out = D^T D r``, column by column of ``D^T D`` (rows of ``G_cols``, contiguous);
    columns of silent neurons (``r_l = 0``) are skipped."""
    N = r.shape[0]
    for i in range(N):
        out[i] = 0.0
    for l in range(N):
        rl = r[l]
        if rl != 0.0:
            for i in range(N):
                out[i] += G_cols[l, i] * rl


@njit(cache=True, inline="always")
def _dt_times(D, v, out, scale):
    """``out = D^T v / scale``, row by row of ``D`` (the long loop innermost, no chain of
    dependent additions across the short one); also ``M^T r`` of the rate basis."""
    m, N = D.shape
    for i in range(N):
        out[i] = 0.0
    for j in range(m):
        vj = v[j]
        for i in range(N):
            out[i] += D[j, i] * vj
    if scale != 1.0:
        for i in range(N):
            out[i] /= scale


@njit(cache=True, inline="always")
def _state_basis(M, theta, x_scale, x, xs, psi):
    """The state basis ``psi = tanh(W_x^T (x / x_s) + theta)`` into ``psi`` (``xs`` receives
    ``x / x_s``); returns ``|psi|^2``."""
    nx, Nb = M.shape
    for q in range(nx):
        xs[q] = x[q] / x_scale[q]
    for b in range(Nb):
        psi[b] = theta[b]
    for q in range(nx):
        for b in range(Nb):
            psi[b] += M[q, b] * xs[q]
    psi2 = 0.0
    for b in range(Nb):
        psi[b] = _tanh(psi[b])
        psi2 += psi[b] * psi[b]
    return psi2


@njit(cache=True, inline="always")
def _slow_input(D, W, O0, psi, wpsi, I_s):
    """``I_s = Omega_s psi = Omega_0 psi + D^T (W psi)`` (``wpsi`` receives ``W psi``)."""
    m, N = D.shape
    Nb = W.shape[1]
    for j in range(m):
        s_ = 0.0
        for b in range(Nb):
            s_ += W[j, b] * psi[b]
        wpsi[j] = s_
    _dt_times(D, wpsi, I_s, 1.0)
    if O0.shape[0] > 0:
        for i in range(N):
            s_ = 0.0
            for b in range(Nb):
                s_ += O0[i, b] * psi[b]
            I_s[i] += s_


@njit(cache=True, inline="always")
def _learn(W, g, psi):
    """Eq. (10) on the factor: ``W += g psi^T`` (``g`` in units of e, length m)."""
    m, Nb = W.shape
    for j in range(m):
        gj = g[j]
        for b in range(Nb):
            W[j, b] += gj * psi[b]


@njit(cache=True, inline="always")
def _omega_row0(D, W, O0, out):
    """The first row of ``Omega_s = Omega_0 + D^T W`` into ``out``."""
    m = D.shape[0]
    Nb = W.shape[1]
    for b in range(Nb):
        out[b] = O0[0, b] if O0.shape[0] > 0 else 0.0
    for j in range(m):
        d = D[j, 0]
        for b in range(Nb):
            out[b] += d * W[j, b]


@njit(cache=True, fastmath={"reassoc", "contract", "nsz"}, error_model="numpy")
def omega_s(D, W, O0):
    """``Omega_s = Omega_0 + D^T W`` (N x Nb), with the arithmetic of the kernels' records.

    Parameters
    ----------
    D : ndarray (m, N)
        Decoder.
    W : ndarray (m, Nb)
        Learned factor.
    O0 : ndarray (N, Nb) or (0, Nb)
        Slow weights set from outside (zero rows: none).

    Returns
    -------
    ndarray (N, Nb)
    """
    N = D.shape[1]
    out = np.zeros((N, W.shape[1]))
    for i in range(N):
        _omega_row0(D[:, i:i + 1], W, O0[i:i + 1], out[i])
    return out


@njit(cache=True, fastmath={"reassoc", "contract", "nsz"}, error_model="numpy", nogil=True)
def run_steps(n0, n1, net, state, inputs, plant, rec):
    """Step the edge network and the plant over control steps ``n0 <= n < n1``.

    Each control step of length ``dt = substeps * h`` runs ``substeps`` sub-steps of the
    network. Symbols are the seed's (``m`` outputs, ``N`` neurons, ``Nb`` basis functions);
    the network works in units of ``u / u_scale``.

    Equations stepped (seed numbering):

    * (1)  ``u_hat = u_scale * D r``: read out at the start of control step n and held
      (zero-order hold) on the plant over the step (``rec_uapp[n]``, causal: the network has
      seen the teacher up to step n - 1), and at the end of the step (``rec_uhat[n]``: the
      network's reproduction of the u of step n, what the seed's error figures compare).
      With ``plant.hold_end`` the plant holds the end-of-step output instead (the naive,
      non-causal simulation order: ``rec_uapp[n] = rec_uhat[n]``).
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
      The update lies in the column space of ``D^T``, so it is stepped on the factor
      (:class:`State`): ``W += eta h e psi^T`` with ``e = u / u_s - D r`` (m x Nb per update)
      and ``Omega_s psi = Omega_0 psi + D^T (W psi)``. In rate mode the update is applied at
      every sub-step. In state mode ``psi`` is fixed over the control step, so ``Omega_s psi``
      moves by ``eta h |psi|^2 D^T e`` per sub-step and the rank-1 update of ``W`` with the
      step's ``sum h e`` is applied once at the end of the step (exactly equal).

    Spike rule: ``SPIKE_ONE`` lets at most one neuron (the one furthest above threshold) fire
    per sub-step; ``SPIKE_ALL`` fires every neuron above threshold; ``SPIKE_GREEDY`` fires the
    neuron furthest above threshold, applies its fast reset, and repeats until no neuron is
    above threshold (at most ``max_greedy`` spikes per sub-step): every spike still lowers the
    coding cost, and the output is not rate-limited to one spike per sub-step.
    ``SPIKE_CAPPED`` is the greedy rule with each neuron firing at most once per sub-step: a
    sub-step moves ``u_hat`` by at most ``incr * sum_i |D_i|``, a slew-rate ceiling that
    grows with N.

    The plant: if ``lti`` is true, ``x[n+1] = Ad x[n] + Bd u_app[n]`` (exact ZOH); otherwise the
    caller steps the plant and writes ``rec_x[n]`` before calling with ``n1 = n0 + 1``.

    State ``V``, ``r``, ``W`` and ``counters`` are updated in place; per-step records
    are written at index ``n``.

    Parameters
    ----------
    n0, n1 : int
        Control steps ``n0 <= n < n1``.
    net : Net
        Fixed scalars and matrices.
    state : State
        ``V``, ``r``, ``W``, ``Omega_0``, ``counters`` (``Omega_0`` is read only).
    inputs : Inputs
        Teacher, taught flags, gain, learning rate, optional command input.
    plant : Plant
        ``lti``, ``Ad``, ``Bd``, ``hold_end``.
    rec : Rec
        Per-step records (written in place).
    """
    substeps, h, lam, incr = net.substeps, net.h, net.lam, net.incr
    spike_rule, max_greedy, basis_mode, u_scale = (
        net.spike_rule, net.max_greedy, net.basis_mode, net.u_scale)
    D, G_cols, Omega_f_cols, T, M, theta, x_scale = (
        net.D, net.G_cols, net.Omega_f_cols, net.T, net.M, net.theta, net.x_scale)
    V, r, W, O0, counters = state.V, state.r, state.W, state.Omega_0, state.counters
    u_teacher, taught, k_step, eta, c_in = (
        inputs.u_teacher, inputs.taught, inputs.k_step, inputs.eta, inputs.c_in)
    has_c = c_in.shape[0] > 0
    lti, Ad, Bd, hold_end = plant.lti, plant.Ad, plant.Bd, plant.hold_end
    rec_x, rec_uhat, rec_uapp, rec_spikes, rec_omega_row = (
        rec.x, rec.u_hat, rec.u_applied, rec.spikes, rec.omega_row)
    N = D.shape[1]
    m = D.shape[0]
    Nb = W.shape[1]
    nx = rec_x.shape[1]
    spent = np.zeros(N, dtype=np.int64)  # capped rule: the neurons fired in this sub-step
    dec = np.exp(-lam * h)
    # exact integral of exp(-lam s) over one sub-step (-> h as lam -> 0)
    phi = h if lam * h < 1e-12 else -np.expm1(-lam * h) / lam
    uhat = np.zeros(m)
    Gr = np.zeros(N)  # D^T D r, kept up to date
    y = np.zeros(Nb)  # M^T r (rate mode)
    psi = np.zeros(Nb)
    I_s = np.zeros(N)  # Omega_s psi
    wpsi = np.zeros(m)  # W psi
    DTu = np.zeros(N)  # D^T u / u_scale
    um = np.zeros(m)  # u / u_scale
    Fc = np.zeros(N)
    accm = np.zeros(m)  # state mode: sum over sub-steps of h e (lazy rank-1 update of W)
    xs = np.zeros(nx)
    gm = np.zeros(m)
    z = np.zeros(N)
    # D^T D r and M^T r at the start of the block; kept up to date through leak and spikes
    _gram_times(G_cols, r, Gr)
    if basis_mode == BASIS_RATE:
        _dt_times(M, r, y, 1.0)  # M^T r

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
        if teach:  # D^T u enters only through the feedback and the learning of a taught step
            for j in range(m):
                um[j] = u_teacher[n, j] / u_scale
            _dt_times(D, u_teacher[n], DTu, u_scale)
        if has_c:
            _dt_times(D, c_in[n], Fc, u_scale)
        psi2 = 0.0
        if basis_mode == BASIS_STATE:
            psi2 = _state_basis(M, theta, x_scale, rec_x[n], xs, psi)
            _slow_input(D, W, O0, psi, wpsi, I_s)
            for j in range(m):
                accm[j] = 0.0

        for _ in range(substeps):
            # ---- dendritic basis and slow input Omega_s psi
            if basis_mode == BASIS_RATE:
                for b in range(Nb):
                    psi[b] = _tanh(y[b] + theta[b])
                _slow_input(D, W, O0, psi, wpsi, I_s)
            # ---- plasticity (10): e = u / u_s - D r (uhat holds D r here)
            drift = 0.0  # state mode: Omega_s psi moves by eta h |psi|^2 D^T e
            if learn:
                counters[C_LEARN_SUBSTEPS] += 1
                if basis_mode == BASIS_RATE:
                    for j in range(m):
                        gm[j] = eta * h * (um[j] - uhat[j])
                    _learn(W, gm, psi)
                else:
                    for j in range(m):
                        accm[j] += h * (um[j] - uhat[j])
                    drift = eta * h * psi2
            # ---- one pass over the neurons: error projection D^T e = D^T u - D^T D r,
            # membrane potentials (9), the slow input's drift, the leak of r (2) and of D^T D r,
            # and the distance to threshold (5)
            above = 0  # neurons above threshold (most sub-steps: none, no search below)
            for i in range(N):
                drive = Fc[i] + I_s[i]
                if teach:
                    dte = DTu[i] - Gr[i]
                    drive += k * dte
                    I_s[i] += drift * dte
                v = dec * V[i] + phi * drive
                V[i] = v
                r[i] *= dec
                Gr[i] *= dec
                zi = v - T[i]
                z[i] = zi
                above += zi > 0.0
            for j in range(m):
                uhat[j] *= dec
            if basis_mode == BASIS_RATE:
                for b in range(Nb):
                    y[b] *= dec
            # ---- spikes and fast reset Omega_f
            fired = 0
            while above > 0:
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
                    V[l] -= incr * Omega_f_cols[i, l]
                    Gr[l] += incr * G_cols[i, l]
                for j in range(m):
                    uhat[j] += incr * D[j, i]
                if basis_mode == BASIS_RATE:
                    for b in range(Nb):
                        y[b] += incr * M[i, b]
                counters[C_SPIKES] += 1
                if rec_spikes.shape[0] > 0:
                    rec_spikes[n, i] += 1
                fired += 1
                if spike_rule == SPIKE_ONE:
                    break
                if spike_rule == SPIKE_ALL:
                    z[i] = 0.0  # each neuron above threshold fires once, all at the same time
                elif fired < max_greedy:
                    for l in range(N):  # greedy: the reset is felt before the next choice
                        z[l] = V[l] - T[l]
                    if spike_rule == SPIKE_CAPPED:  # ... by the neurons yet to fire only
                        spent[fired - 1] = i
                        for q in range(fired):
                            z[spent[q]] = 0.0
                else:
                    break

        if learn and basis_mode == BASIS_STATE:
            for j in range(m):
                gm[j] = eta * accm[j]
            _learn(W, gm, psi)
        if rec_omega_row.shape[0] > 0:
            _omega_row0(D, W, O0, rec_omega_row[n])
        _end_of_step(n, uhat, u_scale, rec_uhat, lti, Ad, Bd, rec_x, rec_uapp, hold_end)
