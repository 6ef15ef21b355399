r"""Control-barrier-function safety filter: LQR nominal plus a keep-out QP (seed 4.3-4.4).

The seed does not say how its cloud avoids obstacles; this module supplies a real avoidance
controller. Each control step it solves the 3-variable quadratic program

.. math::

    u^* = \arg\min_u \|u - u_{nom}(x, t)\|^2
    \quad \text{s.t.} \quad \psi_{2,j}(x, t, u) \ge 0 \;\; \forall j,
    \qquad |u_i| \le u_{max} \text{ (optional)}

where :math:`\psi_{2,j}` is a second-order (high-order / exponential) control barrier function
for the sphere :math:`j`.

Barrier
-------
With the chaser position :math:`p = x_{0:3}` (the first three states), the obstacle centre
:math:`c(t)` and keep-out radius :math:`R` (plus an optional ``margin``),

.. math::

    d = p - c(t), \qquad h = d^\top d - R^2 .

The model is ``dx/dt = A x + B u`` with ``B[0:3] = 0`` (position is not actuated: relative
degree 2). Writing :math:`A_p = A_{0:3,:}`, :math:`w = \dot d = A_p x - \dot c` and
:math:`\ddot d = A_p A x + A_p B u - \ddot c`, so the CW drift (Coriolis and tidal terms) and
the obstacle's own velocity and acceleration all enter:

.. math::

    \dot h = 2 d^\top w, \qquad
    \ddot h = 2 w^\top w + 2 d^\top (A_p A x - \ddot c) + 2 d^\top A_p B\, u .

The HOCBF of Xiao & Belta (2019), equivalently the exponential CBF of Nguyen & Sreenath (2016)
with poles :math:`-\alpha_1, -\alpha_2`, is

.. math::

    \psi_1 = \dot h + \alpha_1 h, \qquad
    \psi_2 = \dot\psi_1 + \alpha_2 \psi_1
           = \ddot h + (\alpha_1 + \alpha_2)\dot h + \alpha_1 \alpha_2 h \;\ge\; 0,

which is affine in :math:`u`: :math:`g^\top u \ge -f` with :math:`g = 2 (A_p B)^\top d`.

Why this keeps :math:`h \ge 0` (continuous time): if :math:`\psi_2 \ge 0` along the trajectory
then :math:`\psi_1(t) \ge \psi_1(0) e^{-\alpha_2 t}` and, given :math:`\psi_1 \ge 0`,
:math:`h(t) \ge h(0) e^{-\alpha_1 t}`. The set :math:`\{h \ge 0\} \cap \{\psi_1 \ge 0\}` is
therefore forward invariant. A state with :math:`h \ge 0` but :math:`\psi_1 < 0` (too close and
closing too fast for the chosen :math:`\alpha_1`) is outside that set and carries no guarantee;
:meth:`CBFSafetyFilter.barrier_values` returns :math:`(h, \psi_1)` so callers can check.

Sampled data: the plant holds ``u`` for one period ``dt`` (zero-order hold) while the constraint
is imposed at the sampling instant. Over one period :math:`h` can then fall below zero by
:math:`O(dt^3)`: about 1e-7 m in the worst case found (on the boundary, 1 m/s tangential,
a 1 m/s^2 nominal pushing inward, dt = 0.01). ``margin`` inflates the radius used in the
barrier so that the true sphere is never entered; the requirement
:math:`(\alpha_1 + \alpha_2) dt < 1` is enforced at construction so the sampled condition keeps
:math:`h(t_k + dt) \ge h(t_k) + \dot h\, dt\,(1 - (\alpha_1+\alpha_2) dt / 2) + O(dt^3)`.

Each obstacle row is divided by :math:`\|g\|` so the constraint reads in m/s^2 (well scaled
for the solver).

Solvers
-------
``closed-form`` (one sphere): the QP has one affine constraint, so it is solved exactly without
an iterative solver. Without a box it is the Euclidean projection onto the half-space
:math:`\hat g^\top u \ge l`, :math:`u = u_{nom} + \max(0, l - \hat g^\top u_{nom})\,\hat g`.
With the box, the KKT conditions give :math:`u(\lambda) = \mathrm{clip}(u_{nom} + \lambda
\hat g, -u_{max}, u_{max})` for the constraint's multiplier :math:`\lambda \ge 0`;
:math:`\hat g^\top u(\lambda)` is piecewise linear and nondecreasing in :math:`\lambda`, with
breakpoints where a component reaches the box, so the smallest :math:`\lambda` meeting the
constraint is found exactly by walking those (at most ``2 m``) breakpoints; if even
:math:`\lambda \to \infty` (every component at the box along :math:`\hat g`) falls short, the
QP is infeasible and the fallback below applies. Checked against OSQP on random states
(``tests/test_cbf.py``). With an LQR nominal (:class:`~neuroedge.control.lqr.LQRController`) and
a sphere moving linearly, :meth:`CBFSafetyFilter.rollout` runs a whole closed loop compiled
(numba), with the same arithmetic as a call per step. On the two rendezvous obstacle scenarios
(36,000 steps each) its closed loop stays within 1e-7 m of OSQP's (``eps_abs = eps_rel =
1e-9``) at every step, a few hundred times faster; ``auto`` therefore takes it for one sphere
and OSQP for more.

The QP is set up **once** at construction: OSQP with ``setup`` and then
``update(q=..., l=..., u=..., Ax=...)`` each step (the constraint matrix keeps a fixed dense
sparsity pattern, explicit zeros included); Clarabel likewise with ``DefaultSolver(...)`` and
``update(q=..., A=..., b=...)`` each step (presolve off so that data updates are allowed;
Clarabel 0.11 has this data-update API, so it is not rebuilt either).

Fallback
--------
A QP that is infeasible (e.g. the braking needed exceeds ``u_max``), fails, raises inside the
solver, or returns a point violating its constraints never raises. :attr:`qp_failures` is
incremented and the filter returns, for the *critical* obstacle (the one whose constraint
``u_nom`` violates most):

* with ``u_max``: maximum thrust along its outward normal :math:`\hat g` inside the box,
  :math:`u = u_{max}\, \hat g / \|\hat g\|_\infty` (for CW, :math:`\hat g = d/\|d\|`: full
  braking away from the obstacle);
* without ``u_max``: ``u_nom`` projected onto that obstacle's half-space
  :math:`\hat g^\top u \ge -f/\|g\|`.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Sequence

import numpy as np
from numba import njit

from neuroedge._checks import as_matrix, as_positive, as_vector
from neuroedge.control.lqr import LQRController, Policy
from neuroedge.control.obstacles import ActivityLog, SphereObstacle, obstacle_list
from neuroedge.errors import BuildError, NeuroedgeError

SOLVERS = ("auto", "osqp", "clarabel", "closed-form")
"""Accepted values of ``solver`` in :class:`CBFSafetyFilter` (``auto``: ``closed-form`` for at
most one sphere, ``osqp`` for more)."""

_FEAS_TOL = 1e-6  # accepted constraint residual of a returned solution, m/s^2 (rows normalised)


_positive = as_positive


@njit(cache=True)
def _qp_one(u_nom, g, lo, u_max, out):
    """Exact ``argmin ||u - u_nom||^2 s.t. g.u >= lo`` (and ``|u_i| <= u_max`` if
    ``u_max > 0``) into ``out``; ``g`` has unit norm. Returns False if infeasible (module
    docstring, Solvers)."""
    m = u_nom.shape[0]
    gu = 0.0
    for i in range(m):
        gu += g[i] * u_nom[i]
    if u_max <= 0.0:  # no box: projection onto the half-space
        lam = max(0.0, lo - gu)
        for i in range(m):
            out[i] = u_nom[i] + lam * g[i]
        return True
    phi = 0.0
    top = 0.0
    for i in range(m):
        out[i] = min(max(u_nom[i], -u_max), u_max)
        phi += g[i] * out[i]
        top += abs(g[i]) * u_max
    if phi >= lo:
        return True
    if top < lo:
        return False
    # breakpoints of lambda where a component reaches (or leaves) the box
    bp = np.empty(2 * m + 1)
    nb = 0
    for i in range(m):
        if g[i] != 0.0:
            for edge in (-u_max, u_max):
                b = (edge - u_nom[i]) / g[i]
                if b > 0.0:
                    bp[nb] = b
                    nb += 1
    bp = np.sort(bp[:nb])
    lam_prev, phi_prev = 0.0, phi
    lam = 0.0
    for q in range(nb + 1):
        if q == nb:  # cannot happen (top >= lo), but never loop past the last breakpoint
            lam = lam_prev
            break
        b = bp[q]
        ph = 0.0
        for i in range(m):
            ph += g[i] * min(max(u_nom[i] + b * g[i], -u_max), u_max)
        if ph >= lo:
            if ph > phi_prev:
                lam = lam_prev + (lo - phi_prev) / (ph - phi_prev) * (b - lam_prev)
            else:
                lam = b
            break
        lam_prev, phi_prev = b, ph
    for i in range(m):
        out[i] = min(max(u_nom[i] + lam * g[i], -u_max), u_max)
    return True


@njit(cache=True)
def barrier_terms(x, c0, cv, t, R, Ap, ApA, ApB, g):
    """The terms of one sphere's HOCBF row at state ``x``, compiled (module docstring,
    Barrier): the centre is ``c0 + cv t`` (moving at ``cv``, no acceleration), the radius
    ``R`` (margin included). Writes ``g = 2 (A_p B)^T d`` into ``g``.

    Parameters
    ----------
    x : ndarray (n,)
        The chaser's state.
    c0, cv : ndarray (3,)
        Centre at ``t = 0`` and its velocity.
    t : float
        Time (s) since ``c0``.
    R : float
        Radius (m).
    Ap, ApA, ApB : ndarray
        ``A[0:3]``, ``A[0:3] A`` and ``A[0:3] B``.
    g : ndarray (m,)
        Output.

    Returns
    -------
    h, h_dot, w_dot_w, d_dot_pdd : float
        ``h = d.d - R^2``, ``h_dot = 2 d.w``, ``w.w`` and ``d.(A_p A x)``; the row is
        ``g.u >= -f`` with ``f = 2 w.w + 2 d.(A_p A x) + (a1 + a2) h_dot + a1 a2 h``.
    """
    nx, m = x.shape[0], g.shape[0]
    dd = 0.0
    dw = 0.0
    ww = 0.0
    dp = 0.0
    d = np.empty(3)
    for r in range(3):
        pd = 0.0
        pa = 0.0
        for j in range(nx):
            pd += Ap[r, j] * x[j]
            pa += ApA[r, j] * x[j]
        d[r] = x[r] - (c0[r] + cv[r] * t)
        w = pd - cv[r]
        dd += d[r] * d[r]
        dw += d[r] * w
        ww += w * w
        dp += d[r] * pa
    for i in range(m):
        gi = 0.0
        for r in range(3):
            gi += ApB[r, i] * d[r]
        g[i] = 2.0 * gi
    return dd - R * R, 2.0 * dw, ww, dp


@njit(cache=True)
def _filter_one(x, t, u_nom, Ap, ApA, ApB, c0, cv, R, a1, a2, u_max, feas_tol, g, u):
    """One call of the one-sphere filter (rows as ``CBFSafetyFilter._rows``, then
    :func:`_qp_one` and the fallback), into ``u``; returns 1 if it fell back, else 0."""
    m = u_nom.shape[0]
    fails = 0
    h, hdot, ww, dp = barrier_terms(x, c0, cv, t, R, Ap, ApA, ApB, g)
    f = 2.0 * ww + 2.0 * dp + (a1 + a2) * hdot + a1 * a2 * h
    nrm = 0.0
    for i in range(m):
        nrm += g[i] * g[i]
    nrm = np.sqrt(nrm)
    ok = False
    if nrm > 1e-12:
        for i in range(m):
            g[i] /= nrm
        lo = -f / nrm
        ok = _qp_one(u_nom, g, lo, u_max, u)
        if ok:
            gu = 0.0
            for i in range(m):
                gu += g[i] * u[i]
                if not np.isfinite(u[i]) or (u_max > 0 and abs(u[i]) > u_max + feas_tol):
                    ok = False
            if gu < lo - feas_tol:
                ok = False
        if not ok:  # the fallback of CBFSafetyFilter._fallback, one row
            fails += 1
            if u_max > 0:
                big = 0.0
                for i in range(m):
                    big = max(big, abs(g[i]))
                for i in range(m):
                    u[i] = u_max * g[i] / big
            else:
                gu = 0.0
                for i in range(m):
                    gu += g[i] * u_nom[i]
                for i in range(m):
                    u[i] = u_nom[i] + max(0.0, lo - gu) * g[i]
    else:  # unactuated row (d = 0): only the box, and a failure if psi2 < 0
        if f < 0:
            fails += 1
        for i in range(m):
            u[i] = min(max(u_nom[i], -u_max), u_max) if u_max > 0 else u_nom[i]
    return fails


@njit(cache=True)
def _rollout_one(x0, Ad, Bd, K, Ap, ApA, ApB, c0, cv, R, a1, a2, u_max, dt, n, active_tol,
                 feas_tol, xs, us, active):
    """Closed loop ``x+ = Ad x + Bd u`` with ``u`` the one-sphere CBF filter of
    ``u_nom = -K x`` (sphere centre ``c0 + cv t``, radius ``R`` incl. margin; ``R < 0``: no
    sphere, ``u = u_nom``). Fills ``xs``, ``us``, ``active``; returns the number of fallback
    steps."""
    nx, m = x0.shape[0], K.shape[0]
    u_nom = np.empty(m)
    g = np.empty(m)
    u = np.empty(m)
    fails = 0
    for j in range(nx):
        xs[0, j] = x0[j]
    for k in range(n):
        x = xs[k]
        t = k * dt
        for i in range(m):
            acc = 0.0
            for j in range(nx):
                acc -= K[i, j] * x[j]
            u_nom[i] = acc
        if R < 0.0:
            for i in range(m):
                u[i] = u_nom[i]
        else:
            fails += _filter_one(x, t, u_nom, Ap, ApA, ApB, c0, cv, R, a1, a2, u_max,
                                 feas_tol, g, u)
        change = 0.0
        for i in range(m):
            us[k, i] = u[i]
            change = max(change, abs(u[i] - u_nom[i]))
        active[k] = change > active_tol
        for j in range(nx):
            acc = 0.0
            for q in range(nx):
                acc += Ad[j, q] * x[q]
            for i in range(m):
                acc += Bd[j, i] * u[i]
            xs[k + 1, j] = acc
    return fails


class CBFSafetyFilter(ActivityLog):
    """Minimally invasive HOCBF safety filter around a nominal policy; itself a ``policy(x, t)``.

    Parameters
    ----------
    nominal : Policy
        Nominal controller ``u_nom = nominal(x, t)``, e.g.
        :class:`~neuroedge.control.lqr.LQRController`.
    obstacles : sequence of SphereObstacle
        Keep-out spheres (a single obstacle is accepted too). May be empty (then the filter
        returns ``u_nom``).
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
        The cloud's continuous model ``dx/dt = A x + B u``; the first three states are the
        position, and ``B[0:3]`` must be zero (relative degree 2).
    dt : float
        Control period (s); ``(alpha1 + alpha2) * dt`` must be < 1.
    alpha1, alpha2 : float
        HOCBF rates (1/s), > 0: ``psi1 = h_dot + alpha1 h``, ``psi2 = psi1_dot + alpha2 psi1``.
        Smaller values start braking earlier and more gently.
    u_max : float, optional
        Box bound ``|u_i| <= u_max`` (m/s^2). None: unbounded.
    solver : {"auto", "osqp", "clarabel", "closed-form"}, optional
        QP solver, set up once and updated each step; ``closed-form``: the exact solution for
        at most one sphere (module docstring, Solvers); ``auto``: ``closed-form`` for at most
        one sphere (it matches OSQP to OSQP's tolerance, compiled), ``osqp`` for more. The
        attribute :attr:`solver` holds the one chosen.
    margin : float, optional
        Added to every radius inside the barrier (m), >= 0: absorbs the sampled-data error and
        any tracking error of whatever finally drives the plant. Default 0.
    active_tol : float, optional
        The filter counts as active at a call when ``max|u - u_nom| > active_tol`` (m/s^2).
        The default 1e-5 sits above both solvers' error on an inactive constraint (OSQP about
        1e-11, Clarabel up to about 1e-6 near the activation boundary) and far below |u|.

    Attributes
    ----------
    solver : str
        The solver used: ``osqp``, ``clarabel`` or ``closed-form`` (``auto`` resolved).
    qp_failures : int
        Calls that returned the fallback.
    n_solves : int
        Calls that built and solved a QP (every call when there is at least one obstacle).
    solve_times : list of float
        Wall time (s) of each QP update + solve.
    active_log : list of bool
        Whether the filter changed ``u_nom`` (beyond ``active_tol``) at each call.
    t_log : list of float
        The time ``t`` of each call.
    last_u_nom : ndarray or None
        ``u_nom`` of the latest call.
    last_status : str or None
        The solver's status string of the latest call (or why no solve was attempted).

    Examples
    --------
    >>> import numpy as np
    >>> from neuroedge.plants.cw import cw_matrices, mean_motion
    >>> from neuroedge.control.lqr import LQRController
    >>> A, B = cw_matrices(mean_motion())
    >>> lqr = LQRController(A, B, 1e-6 * np.eye(6), np.eye(3))
    >>> f = CBFSafetyFilter(lqr, [SphereObstacle([40, 20, 0], 5)], A, B, 0.01, 0.2, 0.2)
    >>> f(np.array([70, 30, -5, -1.7, -0.9, 0.25]), 0.0).shape
    (3,)
    """

    def __init__(self, nominal: Policy, obstacles: Sequence[SphereObstacle], A, B, dt: float,
                 alpha1: float, alpha2: float, u_max: float | None = None,
                 solver: str = "auto", margin: float = 0.0, active_tol: float = 1e-5):
        if not callable(nominal):
            raise NeuroedgeError("nominal must be a callable policy u = nominal(x, t)")
        self.nominal = nominal
        self.obstacles = obstacles = obstacle_list(obstacles)
        A = as_matrix("A", A, (None, None))
        n = A.shape[0]
        if A.shape[1] != n or n < 3:
            raise NeuroedgeError(f"A must be square with at least 3 states, got shape {A.shape}")
        B = as_matrix("B", B, (n, None))
        if np.any(B[0:3] != 0):
            raise NeuroedgeError("B rows 0-2 (position) must be zero: the CBF assumes relative "
                                 "degree 2")
        self.A, self.B = A, B
        self.n_states, self.n_inputs = n, B.shape[1]
        Ap = A[0:3, :]
        self._Ap = Ap  # p_dot = Ap x
        self._ApA = Ap @ A  # p_ddot = ApA x + ApB u
        self._ApB = Ap @ B
        if not np.any(self._ApB):
            raise NeuroedgeError("B does not actuate the position's second derivative (A[0:3] B "
                                 "is zero)")
        self.dt = _positive("dt", dt)
        self.alpha1 = _positive("alpha1", alpha1)
        self.alpha2 = _positive("alpha2", alpha2)
        if (self.alpha1 + self.alpha2) * self.dt >= 1.0:
            raise NeuroedgeError(f"alpha1 + alpha2 must be < 1/dt = {1 / self.dt:g} for the "
                                 f"sampled constraint, got {self.alpha1 + self.alpha2:g}")
        self.u_max = None if u_max is None else _positive("u_max", u_max)
        try:
            margin = float(margin)
        except (TypeError, ValueError):
            raise NeuroedgeError(f"margin must be a number, got {margin!r}") from None
        if not (np.isfinite(margin) and margin >= 0):
            raise NeuroedgeError(f"margin must be a finite number >= 0, got {margin}")
        self.margin = margin
        self.active_tol = _positive("active_tol", active_tol)
        if solver not in SOLVERS:
            raise NeuroedgeError(f"solver must be one of {SOLVERS}, got {solver!r}")
        if solver == "auto":
            solver = "closed-form" if len(self.obstacles) <= 1 else "osqp"
        if solver == "closed-form" and len(self.obstacles) > 1:
            raise NeuroedgeError(f"solver 'closed-form' solves one sphere, got "
                                 f"{len(self.obstacles)} obstacles: use 'osqp' or 'clarabel'")
        self.solver = solver
        # one sphere moving linearly: each call is one compiled function (_filter_one)
        self._compiled_call = (solver == "closed-form" and len(self.obstacles) == 1
                               and self.obstacles[0].motion == "linear")
        self.reset()
        self._replay = None  # a rollout taken over by adopt_rollout, not yet run here
        if self.obstacles and solver != "closed-form":
            self._setup()

    # ------------------------------------------------------------------ bookkeeping
    def reset(self) -> None:
        """Clear the logs and counters (the QP set-up is kept)."""
        self.qp_failures = 0
        self.n_solves = 0
        self.solve_times: list[float] = []
        self.active_log: list[bool] = []
        self.t_log: list[float] = []
        self.last_u_nom: np.ndarray | None = None
        self.last_status: str | None = None

    _LOGS = ("qp_failures", "n_solves", "solve_times", "active_log", "t_log", "last_u_nom",
             "last_status")

    def log_state(self) -> dict:
        """A copy of the logs and counters (:attr:`qp_failures` to :attr:`last_status`).

        Returns
        -------
        dict
            Attribute name -> value (lists and arrays copied).
        """
        return {k: copy.copy(getattr(self, k)) for k in self._LOGS}

    def reference_key(self) -> tuple | None:
        """Everything this filter's closed loop on a model depends on, for
        :class:`~neuroedge.link.cloud.CloudService` to tell whether a reference computed by
        another filter is this one's; None when it cannot tell.

        None when the nominal is not exactly an
        :class:`~neuroedge.control.lqr.LQRController` (its behaviour is not in its
        parameters), or when the filter has been called already (its QP solver's warm start
        then carries that history).

        Returns
        -------
        tuple or None
            The class, the nominal's gain, every obstacle, the model, the barrier's
            parameters and the solver.
        """
        if type(self.nominal) is not LQRController or self.n_solves or self.t_log:
            return None
        obs = tuple((ob.center, ob.radius, ob.velocity, ob.motion, ob.n)
                    for ob in self.obstacles)
        return (f"{type(self).__module__}.{type(self).__qualname__}", self.nominal.K, obs,
                self.A, self.B, self.dt, self.alpha1, self.alpha2, self.u_max, self.solver,
                self.margin, self.active_tol)

    def adopt_rollout(self, logs: dict, x0, Ad, Bd, n_steps: int) -> None:
        """Stand as if :meth:`rollout` ``(x0, Ad, Bd, n_steps)`` had just run, from the
        :meth:`log_state` of another filter with the same :meth:`reference_key` right after
        that rollout.

        The logs and counters become those. The QP solver's warm start cannot be carried:
        the first call or rollout after this one first runs the rollout again (and restores
        the logs), so every later solve starts where it would have; a run that never calls
        the filter again (the cloud in ``model`` mode) never pays for it.

        Parameters
        ----------
        logs : dict
            :meth:`log_state` of the filter that ran the rollout.
        x0, Ad, Bd : array_like
            The rollout's arguments.
        n_steps : int
            The rollout's length.

        Returns
        -------
        None
        """
        if self.reference_key() is None:
            raise NeuroedgeError("adopt_rollout needs a filter that has not been called yet")
        for k, v in logs.items():
            setattr(self, k, copy.copy(v))
        self._replay = (x0, Ad, Bd, int(n_steps), dict(logs))

    def _replayed(self) -> None:
        """Run the rollout that :meth:`adopt_rollout` took over (once), keeping its logs."""
        replay, self._replay = self._replay, None
        x0, Ad, Bd, n, logs = replay
        self.rollout(x0, Ad, Bd, n)
        for k, v in logs.items():
            setattr(self, k, copy.copy(v))

    @property
    def mean_solve_time_s(self) -> float:
        """Mean wall time of a QP update + solve (s); nan before the first solve."""
        return float(np.mean(self.solve_times)) if self.solve_times else float("nan")

    # ------------------------------------------------------------------ barrier
    def _rows(self, x: np.ndarray, t: float,
              centres=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Constraint data at (x, t): ``G`` (k, m) and ``f`` (k,) with ``G u >= -f`` meaning
        psi2 >= 0 (unnormalised), plus ``(h, psi1)`` per obstacle in ``hp`` (k, 2).
        ``centres`` (k, 3): the obstacles' positions at ``t`` when the caller has them (every
        obstacle moving linearly: :meth:`SphereObstacle.positions`, the same numbers)."""
        k = len(self.obstacles)
        p, pdot, pdd0 = x[0:3], self._Ap @ x, self._ApA @ x
        G = np.empty((k, self.n_inputs))
        f = np.empty(k)
        hp = np.empty((k, 2))
        a1, a2 = self.alpha1, self.alpha2
        for j, ob in enumerate(self.obstacles):
            if centres is None:
                s = ob.state(t)
                c, cdot = s[:3], s[3:]
            else:
                c, cdot = centres[j], ob.velocity
            d = p - c
            w = pdot - cdot
            h = d @ d - (ob.radius + self.margin) ** 2
            hdot = 2.0 * d @ w
            G[j] = 2.0 * (self._ApB.T @ d)
            f[j] = (2.0 * w @ w + 2.0 * d @ (pdd0 - ob.acceleration_at(t))
                    + (a1 + a2) * hdot + a1 * a2 * h)
            hp[j] = h, hdot + a1 * h
        return G, f, hp

    def barrier_values(self, x, t: float) -> np.ndarray:
        """``(h, psi1)`` for each obstacle at state ``x``, time ``t``; shape (k, 2).

        A state with both ``>= 0`` for every obstacle is inside the forward-invariant safe set.

        Parameters
        ----------
        x : array_like
            The chaser's state.
        t : float
            Time (s).

        Returns
        -------
        ndarray, shape (k, 2)
        """
        x = as_vector("x", x, self.n_states)
        return self._rows(x, float(t))[2]

    # ------------------------------------------------------------------ QP
    def _setup(self) -> None:
        import scipy.sparse as sp  # here, not at import: only a QP filter needs it (~0.3 s)

        m, k = self.n_inputs, len(self.obstacles)
        nbox = 0 if self.u_max is None else m
        self._n_rows = k + nbox
        # dense obstacle block (explicit zeros kept so the sparsity never changes), then box
        dense = np.ones((k, m))
        if self.solver == "osqp":
            import osqp

            self._osqp_solved = osqp.SolverStatus.OSQP_SOLVED
            cols_data, cols_idx, indptr = [], [], [0]
            for c in range(m):
                rows = list(range(k)) + ([k + c] if nbox else [])
                cols_idx.extend(rows)
                cols_data.extend([1.0] * len(rows))
                indptr.append(len(cols_idx))
            self._Amat = sp.csc_matrix((np.array(cols_data), np.array(cols_idx),
                                        np.array(indptr)), shape=(self._n_rows, m))
            # positions of the obstacle entries inside Amat.data, in (row j, column c) order
            self._obs_idx = np.empty((k, m), dtype=int)
            for c in range(m):
                start = self._Amat.indptr[c]
                self._obs_idx[:, c] = np.arange(start, start + k)
            self._Ax = self._Amat.data.copy()
            l = np.full(self._n_rows, -np.inf)
            u = np.full(self._n_rows, np.inf)
            if nbox:
                l[k:], u[k:] = -self.u_max, self.u_max
            self._l, self._u = l, u
            self._qp = osqp.OSQP()
            self._qp.setup(sp.csc_matrix(np.eye(m)), np.zeros(m), self._Amat, l, u,
                           verbose=False, eps_abs=1e-9, eps_rel=1e-9, polishing=False,
                           max_iter=10000, warm_starting=True)
            # the compiled solver behind OSQP's Python interface (osqp 1.x), called directly
            # each step: the interface's update and solve cost more than the solve itself
            ext = getattr(self._qp, "_solver", None)
            self._osqp_ext = ext if all(hasattr(ext, a) for a in (
                "update_data_vec", "update_data_mat", "solve", "info", "solution")) else None
            self._osqp_owner, self._osqp_inf = self._qp, self._qp.constant("OSQP_INFTY")
        else:
            try:
                import clarabel
            except ImportError:
                raise BuildError("controller.solver = 'clarabel' needs the clarabel extra: "
                                 "pip install 'neuroedge[clarabel]'") from None

            self._clarabel = clarabel
            # Clarabel: A u + s = b, s >= 0  <=>  A u <= b.  Rows: -g_j u <= f_j, u <= umax,
            # -u <= umax.
            nrow = k + 2 * nbox
            block = [sp.csc_matrix(-dense)]
            if nbox:
                block += [sp.identity(m, format="csc"), -sp.identity(m, format="csc")]
            Amat = sp.vstack(block, format="csc")
            Amat.sort_indices()
            self._Amat = Amat
            self._obs_idx = np.empty((k, m), dtype=int)
            for c in range(m):
                start = Amat.indptr[c]
                self._obs_idx[:, c] = np.arange(start, start + k)
            self._Ax = Amat.data.copy()
            self._b = np.zeros(nrow)
            self._b[:k] = 1.0
            if nbox:
                self._b[k:] = self.u_max
            st = clarabel.DefaultSettings()
            st.verbose = False
            st.presolve_enable = False
            st.chordal_decomposition_enable = False
            st.tol_feas = st.tol_gap_abs = st.tol_gap_rel = 1e-9
            self._qp = clarabel.DefaultSolver(sp.csc_matrix(np.eye(m)), np.zeros(m), Amat,
                                              self._b.copy(), [clarabel.NonnegativeConeT(nrow)],
                                              st)

    def _solve_qp(self, u_nom: np.ndarray, Gn: np.ndarray, lo: np.ndarray) -> np.ndarray | None:
        """Solve ``min ||u - u_nom||^2 s.t. Gn u >= lo`` (+ box); None on any failure."""
        k = len(self.obstacles)
        if self.solver == "closed-form":
            self.last_status = "solved"
            if not np.isfinite(lo[0]):  # the row is void (d = 0, psi2 >= 0): only the box
                return u_nom.copy() if self.u_max is None else np.clip(u_nom, -self.u_max,
                                                                       self.u_max)
            u = np.empty(self.n_inputs)
            if _qp_one(u_nom, Gn[0], float(lo[0]),
                       -1.0 if self.u_max is None else self.u_max, u):
                return u
            self.last_status = "infeasible"
            return None
        self._Ax[self._obs_idx] = Gn if self.solver == "osqp" else -Gn
        if self.solver == "osqp":
            self._l[:k] = lo
            ext = self._osqp_ext
            if ext is None or self._qp is not self._osqp_owner:  # (a replaced _qp: tests)
                self._qp.update(q=-u_nom, l=self._l, Ax=self._Ax)
                res = self._qp.solve(raise_error=False)
                status, status_val, x = res.info.status, res.info.status_val, res.x
            else:  # the same calls into the solver as OSQP.update and OSQP.solve make
                ext.update_data_vec(q=-u_nom, l=np.maximum(self._l, -self._osqp_inf), u=None)
                ext.update_data_mat(P_x=None, P_i=None, A_x=self._Ax, A_i=None)
                ext.solve()
                info = ext.info
                status, status_val, x = info.status, info.status_val, ext.solution.x
            self.last_status = str(status)
            if status_val != self._osqp_solved:
                return None
            return np.asarray(x, dtype=float)
        b = self._b.copy()
        b[:k] = np.where(np.isfinite(lo), -lo, 1.0)
        self._qp.update(q=-u_nom, A=self._Ax, b=b)
        res = self._qp.solve()
        self.last_status = str(res.status)
        if res.status != self._clarabel.SolverStatus.Solved:
            return None
        return np.asarray(res.x, dtype=float)

    def _fallback(self, u_nom: np.ndarray, Gn: np.ndarray, lo: np.ndarray) -> np.ndarray:
        """Documented fallback (module docstring): act on the most violated constraint."""
        slack = np.where(np.isfinite(lo), Gn @ u_nom - lo, np.inf)
        j = int(np.argmin(slack))
        gj = Gn[j]
        if self.u_max is not None:
            big = np.max(np.abs(gj))
            if big == 0:
                return np.clip(u_nom, -self.u_max, self.u_max)
            return self.u_max * gj / big
        if not np.isfinite(lo[j]) or not np.any(gj):
            return u_nom.copy()
        return u_nom + max(0.0, lo[j] - gj @ u_nom) * gj  # gj has unit norm

    def __call__(self, x, t: float = 0.0) -> np.ndarray:
        """Filtered control ``u`` at state ``x`` and time ``t``; never raises on a failed QP."""
        if self._replay is not None:
            self._replayed()
        x = as_vector("x", x, self.n_states)
        t = float(t)
        return self._filter(x, t, as_vector("nominal(x, t)", self.nominal(x, t), self.n_inputs))

    def _filter(self, x: np.ndarray, t: float, u_nom: np.ndarray, centres=None) -> np.ndarray:
        """:meth:`__call__` from the checked ``x`` (finite, length n) and ``u_nom``
        (finite, length m); ``centres`` as in :meth:`_rows`."""
        self.last_u_nom = u_nom
        self.t_log.append(t)
        if not self.obstacles:
            self.active_log.append(False)
            return u_nom.copy()
        if self._compiled_call:
            ob = self.obstacles[0]
            u, g = np.empty(self.n_inputs), np.empty(self.n_inputs)
            t0 = time.perf_counter()
            fell = _filter_one(x, t, np.ascontiguousarray(u_nom), self._Ap, self._ApA,
                               self._ApB, ob.center, ob.velocity, ob.radius + self.margin,
                               self.alpha1, self.alpha2,
                               -1.0 if self.u_max is None else self.u_max, _FEAS_TOL, g, u)
            self.solve_times.append(time.perf_counter() - t0)
            self.n_solves += 1
            self.qp_failures += fell
            self.last_status = "infeasible: fallback" if fell else "solved"
            self.active_log.append(bool(np.max(np.abs(u - u_nom)) > self.active_tol))
            return u
        G, f, _ = self._rows(x, t, centres)
        norms = np.linalg.norm(G, axis=1)
        ok = norms > 1e-12
        Gn = np.zeros_like(G)
        Gn[ok] = G[ok] / norms[ok, None]
        lo = np.full(len(f), -np.inf)
        lo[ok] = -f[ok] / norms[ok]
        # an unactuated row (d = 0) with psi2 < 0 cannot be satisfied: no QP will fix it
        hopeless = bool(np.any(~ok & (f < 0)))
        t0 = time.perf_counter()
        u = None
        if hopeless:
            self.last_status = "unactuated constraint violated"
        else:
            try:
                u = self._solve_qp(u_nom, Gn, lo)
            except Exception as exc:  # a solver error must not stop the control loop
                self.last_status = f"solver error: {exc}"
        self.solve_times.append(time.perf_counter() - t0)
        self.n_solves += 1
        if u is not None:
            bad = (not np.all(np.isfinite(u))
                   or np.any(Gn[ok] @ u < lo[ok] - _FEAS_TOL)
                   or (self.u_max is not None and np.any(np.abs(u) > self.u_max + _FEAS_TOL)))
            if bad:
                u = None
        if u is None:
            self.qp_failures += 1
            u = self._fallback(u_nom, Gn, lo)
        self.active_log.append(bool(np.max(np.abs(u - u_nom)) > self.active_tol))
        return u

    def rollout(self, x0, Ad, Bd, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """The closed loop ``x_{k+1} = Ad x_k + Bd u_k`` with ``u_k = self(x_k, k dt)``.

        Compiled (one call) when the nominal is an
        :class:`~neuroedge.control.lqr.LQRController`, there is at most one sphere and it moves
        linearly, and ``solver = "closed-form"``; otherwise a Python loop over calls. Either
        way the logs and counters grow as by ``n_steps`` calls (the compiled loop records the
        mean time per step in ``solve_times``).

        Parameters
        ----------
        x0 : array_like (n,)
            The chaser's state at t = 0 (``x[0]``).
        Ad, Bd : array_like
            The cloud's discrete model (ZOH at ``dt``) that the loop steps.
        n_steps : int
            Control steps to fly.

        Returns
        -------
        x : ndarray (n_steps + 1, n)
            The states, ``x0`` first.
        u : ndarray (n_steps, m)
            The filtered inputs held over each step.
        """
        if self._replay is not None:
            self._replayed()
        x0 = as_vector("x0", x0, self.n_states)
        Ad = np.ascontiguousarray(Ad, dtype=float)
        Bd = np.ascontiguousarray(Bd, dtype=float)
        n, m = int(n_steps), self.n_inputs
        xs = np.empty((n + 1, self.n_states))
        us = np.empty((n, m))
        obs = self.obstacles
        compiled = (isinstance(self.nominal, LQRController)
                    and (not obs or (self.solver == "closed-form" and len(obs) == 1
                                     and obs[0].motion == "linear")))
        if not compiled and not (type(self.nominal) is LQRController and obs
                                 and all(ob.motion == "linear" for ob in obs)):
            xs[0] = x0
            for k in range(n):
                us[k] = self(xs[k], k * self.dt)
                xs[k + 1] = Ad @ xs[k] + Bd @ us[k]
            return xs, us
        if not compiled:
            # the loop of calls without what a call re-derives each time (the checks of its
            # arguments as such, the nominal's dispatch, each centre from its own product):
            # the same operations on the same numbers, so the same u, logs and solver state
            neg_k = -self.nominal.K  # LQRController: u_nom = -K @ x, negated first
            ts = np.arange(n) * self.dt
            centres = np.stack([ob.positions(ts) for ob in obs], axis=1)
            xs[0] = x0
            for k in range(n):
                x = xs[k]
                if not np.isfinite(x).all():
                    raise NeuroedgeError("x contains NaN or inf")
                u_nom = neg_k @ x
                if not np.isfinite(u_nom).all():
                    raise NeuroedgeError("nominal(x, t) contains NaN or inf")
                us[k] = self._filter(x, k * self.dt, u_nom, centres[k])
                xs[k + 1] = Ad @ xs[k] + Bd @ us[k]
            return xs, us
        if obs:
            c0, cv, radius = obs[0].center, obs[0].velocity, obs[0].radius + self.margin
        else:
            c0, cv, radius = np.zeros(3), np.zeros(3), -1.0
        active = np.zeros(n, dtype=np.bool_)
        t0 = time.perf_counter()
        fails = _rollout_one(
            x0, Ad, Bd, np.ascontiguousarray(self.nominal.K), self._Ap, self._ApA, self._ApB,
            c0, cv, radius, self.alpha1, self.alpha2,
            -1.0 if self.u_max is None else self.u_max, self.dt, n, self.active_tol,
            _FEAS_TOL, xs, us, active)
        per = (time.perf_counter() - t0) / max(n, 1)
        self.qp_failures += int(fails)
        if obs:  # as a call: a solve per step with an obstacle, none without
            self.n_solves += n
            self.solve_times.extend([per] * n)
        self.active_log.extend(active.tolist())
        self.t_log.extend((np.arange(n) * self.dt).tolist())
        if n:
            self.last_u_nom = -self.nominal.K @ xs[n - 1]
            self.last_status = "solved"
        return xs, us

    def active(self, x, t: float) -> bool:
        """Whether the filter would change ``u_nom`` at (x, t), without logging or counting.

        Parameters
        ----------
        x : array_like
            The chaser's state at which the filter is asked (not logged).
        t : float
            Time (s) of the question; the counters and logs stay as they were.

        Returns
        -------
        bool
        """
        logs = (self.qp_failures, self.n_solves, self.solve_times, self.active_log, self.t_log,
                self.last_u_nom, self.last_status)
        self.solve_times, self.active_log, self.t_log = [], [], []
        try:
            self(x, t)
            return self.active_log[-1]
        finally:
            (self.qp_failures, self.n_solves, self.solve_times, self.active_log, self.t_log,
             self.last_u_nom, self.last_status) = logs
