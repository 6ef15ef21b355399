"""The edge learner: an efficient balanced network (EBN) with the local rule of Alemi et al.

The description (:class:`NetworkParams`, frozen and validated) is kept apart from the state and
the compiled kernel that steps it (:class:`EdgeNetwork`, :mod:`neuroedge.snn.kernel`).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, BeforeValidator

from neuroedge._checks import Integer, Number, Numbers, param, spec
from neuroedge.errors import NeuroedgeError
from neuroedge.snn import event as EV
from neuroedge.snn import kernel as K

SPIKE_RULES = {"one": K.SPIKE_ONE, "all": K.SPIKE_ALL, "greedy": K.SPIKE_GREEDY,
               "capped": K.SPIKE_CAPPED}
PLANT_READS = ("start", "end")
MAX_GREEDY_SPIKES = 10_000  # per sub-step; with mu > 0 every spike lowers V, so this is a guard
BASIS_INPUTS = {"rate": K.BASIS_RATE, "state": K.BASIS_STATE}
DECODERS = ("gaussian", "fixed-norm")
SCHEMES = ("substep", "seed-literal")
INTEGRATORS = ("substep", "event")


def _positive_entries(v):
    if v is not None and not all(x > 0 for x in v):
        raise ValueError("entries must be > 0")
    return v


def _increment(v):
    """``spike_increment``: ``"dt"`` or a number > 0."""
    if v == "dt" and isinstance(v, str):
        return v
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) \
            or not (math.isfinite(v) and v > 0):
        raise ValueError("must be 'dt' or a number > 0")
    return float(v)


def _window(v):
    """``k_anneal``: ``[t0, t1]`` with ``t0 <= t1``, or None."""
    if v is None:
        return None
    ts = tuple(v) if isinstance(v, list | tuple) else ()
    if len(ts) != 2 or any(isinstance(t, bool) or not isinstance(t, int | float) for t in ts) \
            or not all(math.isfinite(t) for t in ts) or ts[1] < ts[0]:
        raise ValueError("must be [t0, t1] with t0 <= t1")
    return (float(ts[0]), float(ts[1]))


@spec("network")
class NetworkParams:
    """Parameters of the edge network (seed section 3.1, Tables 1-2; the README)."""

    N: Integer = param(30, "Number of LIF neurons.", ge=1)
    n_basis: Integer | None = param(
        None, "Number of dendritic basis functions ``Nb`` (columns of ``Omega_s``); None: "
        "``N``.", ge=1)
    lam: Number = param(1e-3, "Leak rate lambda of ``V`` and ``r`` (1/s), eq. (2), (9).", ge=0)
    mu: Number = param(1e-3, "Quadratic spike cost, eq. (3), (5); ``Omega_f = D^T D + mu I``.",
                       ge=0)
    nu: Number = param(1e-3, "Linear spike cost, eq. (3), (5).", ge=0)
    k: Number = param(500.0, "Gain of the error feedback ``k D^T e``, eq. (9).", ge=0)
    eta: Number = param(1e-3, "Learning rate of the slow weights, eq. (10).", ge=0)
    decoder: Literal[DECODERS] = param(
        "gaussian", "``gaussian``: entries of ``D`` drawn from N(0, ``decoder_var``) (the seed's "
        "\"covariance\"). ``fixed-norm``: every column ``D_i`` has norm ``decoder_norm`` and a "
        "random direction (random sign when m = 1).")
    decoder_var: Number = param(
        10.0, "Variance of the entries of ``D`` (``gaussian``). ``|D_i| * spike_increment * "
        "output_scale`` is the step a spike moves ``u_hat`` by: it sets the quantisation floor "
        "(rms error ~ 0.3-0.4 of it).", gt=0)
    decoder_norm: Number = param(0.1, "Norm of every column ``D_i`` (``fixed-norm``).", gt=0)
    substeps: Integer = param(
        10, "Network sub-steps per control step (default 10: 1 ms at dt = 10 ms). ``k h`` must "
        "stay well below 1 for the feedback loop to be stable.", ge=1, le=100_000)
    spike_rule: Literal[tuple(SPIKE_RULES)] = param(
        "one", "``one`` (default): at most one spike per sub-step, the neuron furthest above "
        "threshold (Boerlin et al. 2013). ``greedy``: the neuron furthest above threshold "
        "fires, its reset is applied, and the choice repeats until none is above threshold "
        "(no rate limit; each spike still lowers the cost). ``capped``: the greedy rule, but "
        "each neuron fires at most once per sub-step, so a sub-step moves ``u_hat`` by at most "
        "``spike_increment * sum_i |D_i|`` (a slew-rate ceiling that grows with N). ``all``: "
        "every neuron above threshold fires at once (overshoots and \"ping-pongs\" when "
        "several share a direction).")
    plant_reads: Literal[PLANT_READS] = param(
        "start", "When the plant reads ``u_hat`` for control step n. ``start`` (default, "
        "causal): the output at the start of the step, before the network has seen the "
        "teacher's u of that step. ``end``: the output at the end of the step (u computed, the "
        "network stepped toward it, then ``u_hat`` applied): the naive simulation order, not "
        "causal for a real edge, since the edge would need the cloud's u before it could act.")
    spike_increment: Annotated[float | Literal["dt"], BeforeValidator(_increment)] = param(
        "dt", "What one spike adds to ``r_i``: a number (1: delta spikes) or ``\"dt\"``, the "
        "control step (the seed authors' 0/1 spike held over a step). Thresholds follow: eq. "
        "(5) generalised to an increment ``a`` is ``T_i = (a |D_i|^2 + nu + a mu) / 2`` (a "
        "spike fires only if it lowers the cost (3)).")
    scheme: Literal[SCHEMES] = param(
        "substep", "``seed-literal`` forces one Euler step per control step and ``spike_rule = "
        "\"all\"``: the seed's scheme, kept to show its behaviour (with k = 500, k dt = 5 it "
        "is unstable).")
    integrator: Literal[INTEGRATORS] = param(
        "substep", "``substep`` (default): :func:`kernel.run_steps`, ``substeps`` sub-steps per "
        "control step with ``spike_rule``. ``event``: :func:`event.run_events`, exact between "
        "spikes (the closed form of eq. (2), (9), (10) with the basis held over a control "
        "step), each spike at its threshold-crossing time; the first neuron to cross fires "
        "and its fast reset is applied at that instant (``substeps`` and ``spike_rule`` are "
        "then unused). Needs ``basis_input = \"state\"`` and ``scheme = \"substep\"``. See "
        "docs/integrators.md.")
    basis_input: Literal[tuple(BASIS_INPUTS)] = param(
        "rate", "``rate``: ``psi = tanh(M^T r + theta)`` (the seed). ``state``: ``psi = "
        "tanh(W_x^T (x / x_s) + theta)`` from the plant's measured state (never K, A or B).")
    basis_gain_var: Number = param(1.0, "Variance of the entries of ``M`` (or ``W_x``).", ge=0)
    basis_bias_var: Number = param(1.0, "Variance of the entries of ``theta``.", ge=0)
    state_scale: Annotated[Numbers | None, AfterValidator(_positive_entries)] = param(
        None, "``x_s`` (state mode), one entry > 0 per state; None: ones.")
    output_scale: Number = param(1.0, "``u_s``: the network encodes ``u / u_s``.", gt=0)
    k_anneal: Annotated[tuple[float, float] | None, BeforeValidator(_window)] = param(
        None, "``[t0, t1]``: ramp ``k`` linearly from its value at ``t0`` to 0 at ``t1`` (s); "
        "0 after. None: no ramp.")
    seed: Integer = param(0, "Seed of the random decoder, basis and faults.", ge=0,
                          lt=2**63)
    silence: Number = param(
        0.0, "A fault: the fraction of the neurons silenced at ``silence_at`` (drawn at random "
        "from ``seed``; ``round(silence * N)`` of them). A silenced neuron's threshold becomes "
        "+inf: it never spikes again (its decoder column stays).", ge=0, le=1)
    silence_at: Number | None = param(
        None, "Time (s) of the live run at which ``silence`` strikes; None: mid-run.", ge=0)

    def __post_init__(self):
        if self.integrator == "event" and self.basis_input != "state":
            raise NeuroedgeError(
                "network.integrator 'event' needs basis_input = 'state' (the rate basis "
                "psi = tanh(M^T r + theta) moves between spikes: no closed form)")
        if self.integrator == "event" and self.scheme != "substep":
            raise NeuroedgeError(
                f"network.integrator 'event' cannot be combined with scheme = {self.scheme!r}")

    @property
    def nb(self) -> int:
        return self.N if self.n_basis is None else self.n_basis

    @property
    def effective_substeps(self) -> int:
        return 1 if self.scheme == "seed-literal" else self.substeps

    @property
    def effective_spike_rule(self) -> str:
        return "all" if self.scheme == "seed-literal" else self.spike_rule

    def increment(self, dt: float) -> float:
        """What one spike adds to ``r_i`` at control period ``dt``.

        Parameters
        ----------
        dt : float
            Control period (s).

        Returns
        -------
        float
        """
        return float(dt) if self.spike_increment == "dt" else float(self.spike_increment)



class EdgeNetwork:
    """State and fixed matrices of one edge network, stepped by :func:`kernel.run_steps`.

    Parameters
    ----------
    params : NetworkParams
    n_inputs : int
        Control dimension ``m``.
    n_states : int
        Plant state dimension (state-input basis).
    dt : float
        Control period (s).
    """

    def __init__(self, params: NetworkParams, n_inputs: int, n_states: int, dt: float):
        self.params = p = params
        self.m, self.n_states, self.dt = n_inputs, n_states, float(dt)
        rng = np.random.default_rng(p.seed)
        N, Nb = p.N, p.nb
        if p.decoder == "gaussian":
            D = rng.normal(0.0, math.sqrt(p.decoder_var), size=(n_inputs, N))
        else:
            D = rng.normal(size=(n_inputs, N))
            D *= p.decoder_norm / np.linalg.norm(D, axis=0, keepdims=True)
        self.D = D  # decoder, eq. (1)
        G = D.T @ D
        # stored transposed: the kernels read a spike's reset (a column) as a contiguous row;
        # G and Omega_f are views of these (one copy of each matrix)
        self._G_cols = np.ascontiguousarray(G.T)
        self._Omega_f_cols = np.ascontiguousarray((G + p.mu * np.eye(N)).T)  # eq. (6)
        a = p.increment(dt)
        self.incr = a
        self.T = 0.5 * (a * np.sum(D * D, axis=0) + p.nu + a * p.mu)  # thresholds, eq. (5)
        if p.basis_input == "rate":
            self.M = rng.normal(0.0, math.sqrt(p.basis_gain_var), size=(N, Nb))
            self.x_scale = np.ones(n_states)
        else:
            self.M = rng.normal(0.0, math.sqrt(p.basis_gain_var), size=(n_states, Nb))
            xs = p.state_scale if p.state_scale is not None else (1.0,) * n_states
            if len(xs) != n_states:
                raise NeuroedgeError(
                    f"network.state_scale has {len(xs)} entries, the plant has {n_states} states"
                )
            self.x_scale = np.asarray(xs, dtype=float)
        self.theta = rng.normal(0.0, math.sqrt(p.basis_bias_var), size=Nb)
        # slow weights Omega_s = Omega_0 + D^T W (eq. 10 learns W; see kernel.State)
        self.W = np.zeros((n_inputs, Nb))
        self._Omega_0 = np.zeros((0, Nb))
        self.V = np.zeros(N)
        self.r = np.zeros(N)
        self.h = self.dt / p.effective_substeps
        self.counters = np.zeros(2, dtype=np.int64)
        self._silence: tuple[int, np.ndarray] | None = None  # (step, neurons) still to come
        self.silenced: np.ndarray = np.zeros(0, dtype=np.int64)

    def silence_at_step(self, step: int, fraction: float, seed: int) -> np.ndarray:
        """Schedule the silencing of ``round(fraction * N)`` random neurons at control step
        ``step`` of the next :meth:`run` calls: from that step on their thresholds are +inf.

        Parameters
        ----------
        step : int
            The first control step at which they no longer spike.
        fraction : float
            In [0, 1].
        seed : int
            Seed of the draw.

        Returns
        -------
        ndarray of int
            The neurons to be silenced (sorted).
        """
        N = self.params.N
        k = int(round(float(fraction) * N))
        idx = np.sort(np.random.default_rng([int(seed), 0x5113]).choice(N, k, replace=False))
        self._silence = (int(step), idx) if k else None
        return idx

    @property
    def silence_step(self) -> int | None:
        """The control step of a silencing still to come (:meth:`silence_at_step`), or None."""
        return None if self._silence is None else self._silence[0]

    def snapshot(self) -> tuple[np.ndarray, ...]:
        """Copies of what :meth:`run` changes (``V``, ``r``, ``W``, the counters), for
        :meth:`restore`: the closed loop runs an autonomous block ahead of its monitor and goes
        back when the monitor acted inside it. A pending silencing is not part of it (it
        changes the thresholds once); do not step across one between the two calls.

        Returns
        -------
        tuple of ndarray
        """
        return self.V.copy(), self.r.copy(), self.W.copy(), self.counters.copy()

    def restore(self, snap: tuple[np.ndarray, ...]) -> None:
        """Put back a :meth:`snapshot` (in place: the kernel's views stay valid).

        Parameters
        ----------
        snap : tuple of ndarray
        """
        for dst, src in zip((self.V, self.r, self.W, self.counters), snap, strict=True):
            dst[...] = src

    @property
    def G(self) -> np.ndarray:
        """``D^T D`` (N, N): a view of the array the kernels read."""
        return self._G_cols.T

    @property
    def Omega_f(self) -> np.ndarray:
        """The fast weights ``D^T D + mu I`` (N, N), eq. (6): a view of the array the kernels
        read."""
        return self._Omega_f_cols.T

    @property
    def Omega_s(self) -> np.ndarray:
        """The slow weights (N, Nb) of eq. (9)-(10), ``Omega_0 + D^T W``: a new array each time;
        assign to it to set them (which puts them in ``Omega_0`` and zeroes ``W``)."""
        return K.omega_s(self.D, self.W, self._Omega_0)

    @Omega_s.setter
    def Omega_s(self, value) -> None:
        v = np.array(value, dtype=float)
        if v.shape != (self.params.N, self.params.nb):
            raise NeuroedgeError(
                f"Omega_s must have shape {(self.params.N, self.params.nb)}, got {v.shape}")
        self.W[:] = 0.0
        self._Omega_0 = v if np.any(v) else np.zeros((0, self.params.nb))

    @property
    def Omega_0(self) -> np.ndarray:
        """The part of ``Omega_s`` set from outside (:attr:`Omega_s`'s setter), shape
        (N, Nb), or (0, Nb) when none was (the seed's zero start): a view, read only."""
        v = self._Omega_0.view()
        v.flags.writeable = False
        return v

    def set_slow_weights(self, W, Omega_0=None) -> None:
        """Set the slow weights in their factored form, ``Omega_s = Omega_0 + D^T W`` (what
        the kernel steps; :attr:`Omega_s`'s setter puts a dense matrix in ``Omega_0``).

        Parameters
        ----------
        W : array_like (m, Nb)
            The learned part, in the decoder's span.
        Omega_0 : array_like (N, Nb), optional
            The part set from outside; None or zero rows: none.
        """
        nb, N = self.params.nb, self.params.N
        w = np.array(W, dtype=float)
        if w.shape != self.W.shape:
            raise NeuroedgeError(f"W must have shape {self.W.shape}, got {w.shape}")
        o = np.zeros((0, nb)) if Omega_0 is None else np.array(Omega_0, dtype=float)
        if o.shape not in ((0, nb), (N, nb)):
            raise NeuroedgeError(f"Omega_0 must have shape {(N, nb)} or (0, {nb}), got "
                                 f"{o.shape}")
        self.W[:] = w
        self._Omega_0 = o

    @property
    def spike_count(self) -> int:
        """Spikes emitted so far (all neurons)."""
        return int(self.counters[K.C_SPIKES])

    @property
    def learning_substeps(self) -> int:
        """Sub-steps at which eq. (10) was applied (each updates all N x Nb slow weights)."""
        return int(self.counters[K.C_LEARN_SUBSTEPS])

    def readout(self) -> np.ndarray:
        """``u_hat = u_s D r`` now (eq. 1).

        Returns
        -------
        ndarray, shape (m,)
        """
        return self.params.output_scale * (self.D @ self.r)

    def k_schedule(self, t: np.ndarray, k_anneal: tuple[float, float] | None) -> np.ndarray:
        """Per-step feedback gain: ``k`` until t0, linear ramp to 0 at t1, 0 after.

        Parameters
        ----------
        t : ndarray
            Times (s).
        k_anneal : tuple (t0, t1) or None

        Returns
        -------
        ndarray
        """
        k = np.full(t.shape, float(self.params.k))
        if k_anneal is not None:
            t0, t1 = k_anneal
            if t1 > t0:
                k *= np.clip((t1 - t) / (t1 - t0), 0.0, 1.0)
            else:
                k[t >= t0] = 0.0
        return k

    def kernel_net(self) -> K.Net:
        """The fixed part of the kernel's arguments (:class:`kernel.Net`).

        Returns
        -------
        kernel.Net
        """
        p = self.params
        return K.Net(
            int(p.effective_substeps), float(self.h), float(p.lam), float(self.incr),
            SPIKE_RULES[p.effective_spike_rule], MAX_GREEDY_SPIKES, BASIS_INPUTS[p.basis_input],
            float(p.output_scale), self.D, self._G_cols, self._Omega_f_cols, self.T, self.M,
            self.theta, self.x_scale,
        )

    def kernel_state(self) -> K.State:
        """The state the kernel updates in place (:class:`kernel.State`).

        Returns
        -------
        kernel.State
        """
        return K.State(self.V, self.r, self.W, self._Omega_0, self.counters)

    def run(self, n0, n1, *, lti, Ad, Bd, u_teacher, taught, k_step, rec, c_in=None,
            eta: float | None = None) -> None:
        """Step control steps ``n0 <= n < n1`` through the compiled kernel.

        Parameters
        ----------
        n0, n1 : int
            Control steps ``n0 <= n < n1``.
        lti : bool
            Step the plant ``x[n+1] = Ad x[n] + Bd u_app[n]`` in the kernel.
        Ad, Bd : ndarray
            Zero-order-hold matrices (ignored unless ``lti``).
        u_teacher : ndarray (n_steps, m)
            The teacher's ``u``.
        taught : ndarray (n_steps,) uint8
            1 where feedback and learning act.
        k_step : ndarray (n_steps,)
            Feedback gain per step.
        rec : dict
            Records ``x``, ``u_hat``, ``u_applied``, ``spikes``, ``omega_row`` (written in place).
        c_in : ndarray (n_steps, m), optional
            Command input ``c`` of eq. (9); None: none.
        eta : float, optional
            Override the learning rate (e.g. during rehearsal).
        """
        if self._silence is not None:  # split the block at the silencing
            at, idx = self._silence
            kw = dict(lti=lti, Ad=Ad, Bd=Bd, u_teacher=u_teacher, taught=taught,
                      k_step=k_step, rec=rec, c_in=c_in, eta=eta)
            if n0 < at < n1:
                self.run(n0, at, **kw)
                self.run(at, n1, **kw)
                return
            if n0 >= at:
                self.T[idx] = np.inf  # in place: every kernel's Net sees it
                self.silenced, self._silence = idx, None
        p = self.params
        c = np.zeros((0, self.m)) if c_in is None else np.asarray(c_in, dtype=float)
        step = EV.run_events if p.integrator == "event" else K.run_steps
        step(
            n0, n1, self.kernel_net(), self.kernel_state(),
            K.Inputs(u_teacher, taught, k_step, float(p.eta if eta is None else eta), c),
            K.Plant(bool(lti), Ad, Bd, p.plant_reads == "end"),
            K.Rec(rec["x"], rec["u_hat"], rec["u_applied"], rec["spikes"], rec["omega_row"]),
        )
