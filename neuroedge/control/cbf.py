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

import time
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from neuroedge._checks import as_matrix, as_positive, as_vector
from neuroedge.control.lqr import Policy
from neuroedge.control.obstacles import SphereObstacle, obstacle_list
from neuroedge.errors import NeuroedgeError

SOLVERS = ("osqp", "clarabel")
"""Accepted values of ``solver`` in :class:`CBFSafetyFilter`."""

_FEAS_TOL = 1e-6  # accepted constraint residual of a returned solution, m/s^2 (rows normalised)


_positive = as_positive


class CBFSafetyFilter:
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
    solver : {"osqp", "clarabel"}, optional
        QP solver, set up once and updated each step.
    margin : float, optional
        Added to every radius inside the barrier (m), >= 0: absorbs the sampled-data error and
        any tracking error of whatever finally drives the plant. Default 0.
    active_tol : float, optional
        The filter counts as active at a call when ``max|u - u_nom| > active_tol`` (m/s^2).
        The default 1e-5 sits above both solvers' error on an inactive constraint (OSQP about
        1e-11, Clarabel up to about 1e-6 near the activation boundary) and far below |u|.

    Attributes
    ----------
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
                 solver: str = "osqp", margin: float = 0.0, active_tol: float = 1e-5):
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
        self.solver = solver
        self.reset()
        if self.obstacles:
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

    @property
    def mean_solve_time_s(self) -> float:
        """Mean wall time of a QP update + solve (s); nan before the first solve."""
        return float(np.mean(self.solve_times)) if self.solve_times else float("nan")

    def interaction_window(self) -> tuple[float, float] | None:
        """``(first, last)`` time at which the filter was active, or None if it never was.

        Returns
        -------
        tuple of float or None
        """
        idx = np.flatnonzero(self.active_log)
        if idx.size == 0:
            return None
        return self.t_log[idx[0]], self.t_log[idx[-1]]

    # ------------------------------------------------------------------ barrier
    def _rows(self, x: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Constraint data at (x, t): ``G`` (k, m) and ``f`` (k,) with ``G u >= -f`` meaning
        psi2 >= 0 (unnormalised), plus ``(h, psi1)`` per obstacle in ``hp`` (k, 2)."""
        k = len(self.obstacles)
        p, pdot, pdd0 = x[0:3], self._Ap @ x, self._ApA @ x
        G = np.empty((k, self.n_inputs))
        f = np.empty(k)
        hp = np.empty((k, 2))
        a1, a2 = self.alpha1, self.alpha2
        for j, ob in enumerate(self.obstacles):
            s = ob.state(t)
            d = p - s[:3]
            w = pdot - s[3:]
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
        else:
            import clarabel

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
        self._Ax[self._obs_idx] = Gn if self.solver == "osqp" else -Gn
        if self.solver == "osqp":
            self._l[:k] = lo
            self._qp.update(q=-u_nom, l=self._l, Ax=self._Ax)
            res = self._qp.solve(raise_error=False)
            self.last_status = str(res.info.status)
            if res.info.status_val != self._osqp_solved:
                return None
            return np.asarray(res.x, dtype=float)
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
        x = as_vector("x", x, self.n_states)
        t = float(t)
        u_nom = as_vector("nominal(x, t)", self.nominal(x, t), self.n_inputs)
        self.last_u_nom = u_nom
        self.t_log.append(t)
        if not self.obstacles:
            self.active_log.append(False)
            return u_nom.copy()
        G, f, _ = self._rows(x, t)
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

    def active(self, x, t: float) -> bool:
        """Whether the filter would change ``u_nom`` at (x, t), without logging or counting.

        Parameters
        ----------
        x : array_like
            The chaser's state.
        t : float
            Time (s).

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
