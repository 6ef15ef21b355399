r"""The edge shield: a safety filter on the edge network's own output ``u_hat``.

The cloud's CBF-QP (:mod:`neuroedge.control.cbf`) keeps the *cloud's* path out of the keep-out
spheres; when the link is lost the edge is on its own. The shield sits between the network's
readout (eq. 1) and the thrusters: at every control step it replaces the network's output
``u_hat`` by the closest ``u`` that keeps the chaser outside every sphere the edge's sensor
(:mod:`neuroedge.control.sensor`) currently tracks, inflated by ``margin``:

.. math::

    u = \arg\min_v \|v - \hat u\|^2 \quad\text{s.t.}\quad g_j^\top v \ge -f_j \;\; \forall j .

The rows are the same high-order control barrier function as the cloud's (module docstring of
:mod:`neuroedge.control.cbf`: ``h = d^T d - (R + margin)^2``,
``psi_2 = h_ddot + (alpha1 + alpha2) h_dot + alpha1 alpha2 h >= 0``), written from what the
edge knows: the tracked relative position ``d`` and velocity ``w`` (measured, extrapolated at
constant velocity between samples: the obstacle's acceleration is taken as zero), and the
chaser's own dynamics ``dx/dt = A x + B u`` (the plant's model on board; the network itself is
never given K, A or B). With ``g_j = 2 (A_p B)^T d`` and
``f_j = 2 w^T w + 2 d^T A_p A x + (alpha1 + alpha2) 2 d^T w + alpha1 alpha2 h``.

First sight: the guarantee of the HOCBF holds inside its safe set ``h >= 0, psi_1 >= 0``.
An obstacle first seen when the chaser is already close and closing fast (``psi_1 < 0`` with
``alpha1``) would start outside it: the shield then gives that track its own first rate
``alpha1' = 1.25 (-h_dot / h)`` (so that ``psi_1 > 0`` at first sight), kept while the
obstacle stays tracked, capped so that ``(alpha1' + alpha2) dt <= 0.95``. Only a chaser
already inside an inflated sphere when it first sees it (``h < 0``) is then beyond the filter.

Methods
-------
``projection`` (default): the closed-form solution for one sphere,
``u = u_hat + max(0, -f - g^T u_hat) / (g^T g) g`` (the Euclidean projection onto a half-space),
about 70 floating-point operations per tracked obstacle; with several tracks the most violated
constraint is projected on, repeatedly (at most 20 passes; the result is checked, not assumed).
``osqp``: the QP solved by OSQP, set up once for ``max_tracks`` rows (rows of absent tracks are
unbounded), as in the cloud.

A box ``|u_i| <= u_max`` is honoured by clipping (projection) or as QP rows (osqp). If no ``u``
satisfies the rows (the braking needed exceeds ``u_max``, or the chaser sits on an obstacle's
centre), the shield applies full thrust along the most violated row's normal, counts the step in
``infeasible``, and the run's own keep-out metrics say whether the sphere was entered.

Energy: the shield is conventional compute on the edge's processor. Its operations are counted
per call (fp32 multiply-accumulates, multiplications, additions; a division and a square root
are counted as one multiplication each), and priced with the run's
:class:`~neuroedge.energy.EnergyModel` (Horowitz 2014, 45 nm). For ``osqp`` the count adds an
estimate per ADMM iteration of ``2 (m + k)^2`` MACs and ``10 (m + k)`` additions (a cached
factorisation solve plus the vector updates), times the iterations OSQP reports: an estimate of
a generic solver's arithmetic, not a measurement.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np
from numba import njit

from neuroedge._checks import Flag, Integer, Number, param, spec
from neuroedge.control.cbf import barrier_terms
from neuroedge.errors import NeuroedgeError

METHODS = ("projection", "osqp")
"""Accepted values of ``method`` in :class:`ShieldParams`."""


@spec("shield")
class ShieldParams:
    """The scenario's ``[shield]`` table: the safety filter on the edge's output."""

    enabled: Flag = param(
        True, "Whether the shield filters the edge's output (a ``[shield]`` table turns it "
        "on).")
    method: Literal[METHODS] = param(
        "projection", "Closed-form projection for one sphere, or the CBF-QP with OSQP.")
    alpha1: Number = param(0.12, "HOCBF rate (1/s), with ``(alpha1 + alpha2) dt < 1``.", gt=0)
    alpha2: Number = param(0.27, "HOCBF rate (1/s), with ``(alpha1 + alpha2) dt < 1``.", gt=0)
    margin: Number = param(
        0.3, "Added to every keep-out radius (m): absorbs sensor noise, the constant-velocity "
        "extrapolation between samples and the sampled-data error.", ge=0)
    u_max: Number | None = param(
        None, "Box bound on each thrust component (m/s^2); None: unbounded.", gt=0)
    max_tracks: Integer = param(4, "Obstacle rows of the QP (osqp).", ge=1)
    active_tol: Number = param(
        1e-7, "A step counts as an intervention when ``max|u - u_hat| > active_tol`` "
        "(m/s^2).", gt=0)


@njit(cache=True)
def _project_one(x, c, cv, dt_since, R, Ap, ApA, ApB, a1, a1_cap, a2, u_nom, out):
    """One sphere, no box: the rows and the closed-form projection, compiled (the same
    arithmetic as :meth:`EdgeShield.rows` and ``_project``). Writes ``out``; returns the
    barrier rate used (``a1 < 0`` on entry: first sight, choose it), the slack, ``g^T g``
    and ``max |u - u_nom|``."""
    m = u_nom.shape[0]
    g = np.empty(m)
    h, hdot, ww, dp = barrier_terms(x, c, cv, dt_since, R, Ap, ApA, ApB, g)
    if a1 < 0.0:
        a1 = -a1
        if h > 0.0 and hdot + a1 * h < 0.0:
            a1 = min(1.25 * (-hdot / h), a1_cap)
    f = 2.0 * ww + 2.0 * dp + (a1 + a2) * hdot + a1 * a2 * h
    gu = 0.0
    gg = 0.0
    for k in range(m):
        gu += g[k] * u_nom[k]
        gg += g[k] * g[k]
    slack = gu + f
    change = 0.0
    for k in range(m):
        out[k] = u_nom[k]
    if slack < 0.0 and gg > 0.0:
        for k in range(m):
            dk = (-slack / gg) * g[k]
            out[k] = u_nom[k] + dk
            change = max(change, abs(dk))
    return a1, slack, gg, change


class EdgeShield:
    """Safety filter on the edge's output, from the sensor's tracks.

    Parameters
    ----------
    params : ShieldParams
    A : array_like (n, n)
    B : array_like (n, m)
        The chaser's continuous dynamics ``dx/dt = A x + B u``; position = states 0-2,
        ``B[0:3] = 0`` (relative degree 2).
    dt : float
        Control period (s).

    Attributes
    ----------
    calls : int
        Steps filtered.
    interventions : int
        Steps at which the shield changed ``u_hat`` by more than ``active_tol``.
    infeasible : int
        Steps at which no ``u`` satisfied every row (fallback applied).
    macs, mults, adds : int
        Operations counted (see the module docstring).
    solve_time_s : float
        Wall time spent filtering (s).
    """

    def __init__(self, params: ShieldParams, A, B, dt: float):
        if not isinstance(params, ShieldParams):
            raise NeuroedgeError(f"params must be ShieldParams, got {type(params).__name__}")
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float)
        n = A.shape[0]
        if A.ndim != 2 or A.shape != (n, n) or n < 6 or B.ndim != 2 or B.shape[0] != n:
            raise NeuroedgeError(f"the shield needs a plant with position and velocity (>= 6 "
                                 f"states) and B of n rows; got A {A.shape}, B {B.shape}")
        if np.any(B[0:3] != 0):
            raise NeuroedgeError("the shield needs B rows 0-2 (position) to be zero")
        self.params = params
        self.dt = float(dt)
        if (params.alpha1 + params.alpha2) * self.dt >= 1.0:
            raise NeuroedgeError(f"shield.alpha1 + shield.alpha2 must be < 1/dt = "
                                 f"{1 / self.dt:g}")
        self.n, self.m = n, B.shape[1]
        Ap = A[0:3, :]
        self._Ap, self._ApA, self._ApB = Ap, Ap @ A, Ap @ B
        if not np.any(self._ApB):
            raise NeuroedgeError("B does not actuate the position's second derivative")
        self.calls = self.interventions = self.infeasible = 0
        self.macs = self.mults = self.adds = 0
        self.solve_time_s = 0.0
        self.qp_iterations = 0
        if params.method == "osqp":
            self._setup_osqp()

    # ---------------------------------------------------------------- rows
    def rows(self, x: np.ndarray, t: float, tracks) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Barrier rows ``G u >= -f`` of the tracked obstacles, and ``(h, psi1)`` per track.

        Parameters
        ----------
        x : ndarray (n,)
            The chaser's state.
        t : float
            Time (s).
        tracks : sequence of Track
            The sensor's current tracks.

        Returns
        -------
        G : ndarray (k, m)
        f : ndarray (k,)
        hp : ndarray (k, 2)
        """
        p = self.params
        k = len(tracks)
        pdot = self._Ap @ x
        pdd0 = self._ApA @ x
        self.macs += 6 * self.n
        G = np.empty((k, self.m))
        f = np.empty(k)
        hp = np.empty((k, 2))
        a2 = p.alpha2
        for j, tr in enumerate(tracks):
            d, w = tr.relative(x[0:3], pdot, t)
            h = d @ d - (tr.radius + p.margin) ** 2
            hdot = 2.0 * (d @ w)
            if tr.alpha1 is None:  # first sight: start inside the safe set if possible
                a1 = p.alpha1
                if h > 0 and hdot + a1 * h < 0:
                    a1 = min(1.25 * (-hdot / h), 0.95 / self.dt - a2)
                tr.alpha1 = a1
            a1 = tr.alpha1
            G[j] = 2.0 * (self._ApB.T @ d)
            f[j] = 2.0 * (w @ w) + 2.0 * (d @ pdd0) + (a1 + a2) * hdot + a1 * a2 * h
            hp[j] = h, hdot + a1 * h
        # per track: extrapolation 3 MAC + 6 adds (d, w); h 3 MAC + 1 add; h_dot 3 MAC + 1
        # mult; g 3m MAC + m mults; f: 2 dots (6 MAC) + 2 MAC + 2 mults + 2 adds
        self.macs += k * (3 + 3 + 3 + 3 * self.m + 6 + 2)
        self.mults += k * (1 + self.m + 2)
        self.adds += k * (6 + 1 + 2)
        return G, f, hp

    # ---------------------------------------------------------------- filter
    def __call__(self, x: np.ndarray, t: float, u_hat: np.ndarray, tracks) -> np.ndarray:
        """The thrust to apply: ``u_hat`` filtered against the tracked obstacles.

        Parameters
        ----------
        x : ndarray (n,)
            The chaser's state (its own navigation).
        t : float
            Time (s).
        u_hat : ndarray (m,)
            The network's output.
        tracks : sequence of Track
            The sensor's current tracks.

        Returns
        -------
        ndarray (m,)
        """
        t0 = time.perf_counter()
        self.calls += 1
        p = self.params
        if not (isinstance(u_hat, np.ndarray) and u_hat.dtype == np.float64
                and u_hat.flags.c_contiguous):
            u_hat = np.ascontiguousarray(u_hat, dtype=float)
        if not (isinstance(x, np.ndarray) and x.dtype == np.float64 and x.flags.c_contiguous):
            x = np.ascontiguousarray(x, dtype=float)
        if p.u_max is not None:
            u_nom = np.clip(u_hat, -p.u_max, p.u_max)
        else:
            u_nom = u_hat
        if not tracks:
            self.solve_time_s += time.perf_counter() - t0
            return u_nom.copy()
        if p.method == "projection" and len(tracks) == 1 and p.u_max is None:
            u, change = self._project_fast(x, t, u_nom, tracks[0])
            if u is not None:
                if change > p.active_tol:
                    self.interventions += 1
                self.solve_time_s += time.perf_counter() - t0
                return u
        G, f, _ = self.rows(x, t, tracks)
        if p.method == "projection":
            u = self._project(u_nom, G, f)
        else:
            u = self._osqp(u_nom, G, f)
        if np.max(np.abs(u - u_hat)) > p.active_tol:
            self.interventions += 1
        self.solve_time_s += time.perf_counter() - t0
        return u

    def _project_fast(self, x, t, u_nom, tr):
        """The compiled one-sphere projection; None if it must fall back (``g = 0``)."""
        p = self.params
        out = np.empty(self.m)
        a1_in = -p.alpha1 if tr.alpha1 is None else tr.alpha1
        a1, slack, gg, change = _project_one(
            x, tr.center, tr.velocity, t - tr.t_meas, tr.radius + p.margin, self._Ap,
            self._ApA, self._ApB, a1_in, 0.95 / self.dt - p.alpha2, p.alpha2, u_nom, out)
        if slack < 0 and gg <= 0:
            return None, 0.0
        tr.alpha1 = a1
        # the same operations as rows() + _project for one track
        m = self.m
        self.macs += 6 * self.n + (3 + 3 + 3 + 3 * m + 6 + 2) + m
        self.mults += 1 + m + 2
        self.adds += 6 + 1 + 2 + 1
        if slack < 0:
            self.macs += 2 * m
            self.mults += 1
        return out, change

    def _fallback(self, G: np.ndarray, f: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Full thrust along the most violated row's normal (documented in the module)."""
        self.infeasible += 1
        nrm = np.linalg.norm(G, axis=1)
        slack = np.where(nrm > 0, (G @ u + f) / np.where(nrm > 0, nrm, 1.0), -np.inf)
        j = int(np.argmin(slack))
        g = G[j]
        big = np.max(np.abs(g))
        if big == 0:
            return u
        if self.params.u_max is not None:
            return self.params.u_max * g / big
        return u + max(0.0, -(f[j] + g @ u)) / (g @ g) * g

    def _project(self, u_nom: np.ndarray, G: np.ndarray, f: np.ndarray) -> np.ndarray:
        u = u_nom.copy()
        m, k = self.m, len(f)
        umax = self.params.u_max
        for _ in range(20):
            slack = G @ u + f  # >= 0: satisfied
            self.macs += k * m
            self.adds += k
            j = int(np.argmin(slack))
            if slack[j] >= -1e-15 * (1.0 + abs(f[j])):
                break
            gg = G[j] @ G[j]
            self.macs += 2 * m
            self.mults += 1  # the division
            if gg <= 0:
                return self._fallback(G, f, u)
            u = u + (-slack[j] / gg) * G[j]
            if umax is not None:
                u = np.clip(u, -umax, umax)
            if k == 1 and umax is None:
                return u  # exact: one half-space
        slack = G @ u + f
        if np.any(slack < -1e-9 * (1.0 + np.abs(f))):
            return self._fallback(G, f, u)
        return u

    # ---------------------------------------------------------------- OSQP
    def _setup_osqp(self) -> None:
        import osqp
        import scipy.sparse as sp

        m, k = self.m, self.params.max_tracks
        nbox = m if self.params.u_max is not None else 0
        rows = k + nbox
        dense = np.ones((rows, m))
        if nbox:
            dense[k:] = np.eye(m)
        # every obstacle entry kept in the pattern (explicit values updated each step)
        self._A = sp.csc_matrix(dense)
        self._A.sort_indices()
        self._obs_idx = np.empty((k, m), dtype=int)
        for c in range(m):
            start = self._A.indptr[c]
            col_rows = self._A.indices[start:self._A.indptr[c + 1]]
            for j in range(k):
                self._obs_idx[j, c] = start + int(np.flatnonzero(col_rows == j)[0])
        self._Ax = self._A.data.copy()
        self._l = np.full(rows, -np.inf)
        self._u = np.full(rows, np.inf)
        if nbox:
            self._l[k:], self._u[k:] = -self.params.u_max, self.params.u_max
        self._qp = osqp.OSQP()
        self._qp.setup(sp.csc_matrix(np.eye(m)), np.zeros(m), self._A, self._l, self._u,
                       verbose=False, eps_abs=1e-9, eps_rel=1e-9, polishing=False,
                       max_iter=4000, warm_starting=True)
        self._solved = osqp.SolverStatus.OSQP_SOLVED

    def _osqp(self, u_nom: np.ndarray, G: np.ndarray, f: np.ndarray) -> np.ndarray:
        kmax, m = self.params.max_tracks, self.m
        k = len(f)
        if k > kmax:
            raise NeuroedgeError(f"the sensor tracks {k} obstacles, shield.max_tracks is {kmax}")
        # rows scaled by |g| so that they read in m/s^2 (as the cloud's)
        nrm = np.linalg.norm(G, axis=1)
        self.macs += k * m
        self.mults += 2 * k  # sqrt and division
        ok = nrm > 1e-12
        if not np.all(ok | (f >= 0)):
            return self._fallback(G, f, u_nom)
        Gn = np.zeros((kmax, m))
        lo = np.full(kmax, -np.inf)
        Gn[:k][ok] = G[ok] / nrm[ok, None]
        lo[:k][ok] = -f[ok] / nrm[ok]
        self._Ax[self._obs_idx] = Gn
        self._l[:kmax] = lo
        self._qp.update(q=-u_nom, l=self._l, Ax=self._Ax)
        res = self._qp.solve(raise_error=False)
        it = int(res.info.iter)
        self.qp_iterations += it
        rows = m + kmax + (m if self.params.u_max is not None else 0)
        self.macs += it * 2 * rows * rows
        self.adds += it * 10 * rows
        if res.info.status_val != self._solved:
            return self._fallback(G, f, u_nom)
        u = np.asarray(res.x, dtype=float)
        if np.any(G @ u + f < -1e-6 * (1.0 + np.abs(f))):
            return self._fallback(G, f, u_nom)
        return u

    # ---------------------------------------------------------------- report
    def energy_pJ(self, model) -> float:
        """Energy of the shield's counted operations under ``model`` (pJ).

        Parameters
        ----------
        model : EnergyModel
            Supplies ``fp32_mac``, ``fp32_mult`` and ``fp32_add``.

        Returns
        -------
        float
        """
        return (self.macs * model.fp32_mac + self.mults * model.fp32_mult
                + self.adds * model.fp32_add)

    def summary(self, model) -> dict:
        """The shield's counters for a run summary.

        Parameters
        ----------
        model : EnergyModel

        Returns
        -------
        dict
        """
        return {
            "shield_method": self.params.method,
            "shield_calls": self.calls,
            "shield_interventions": self.interventions,
            "shield_infeasible": self.infeasible,
            "shield_macs": self.macs,
            "shield_mults": self.mults,
            "shield_adds": self.adds,
            "shield_energy_pJ": self.energy_pJ(model),
            "shield_wall_s": self.solve_time_s,
        }


class EdgeSensing:
    """What the edge does with its obstacle sensor at each control step (the loop's hook).

    Parameters
    ----------
    sensor : ObstacleSensor
        The edge's obstacle sensor and tracks.
    shield : EdgeShield or None
        The safety filter on the edge's output; None: the output goes to the plant unfiltered.
    feature_scales : tuple (float, float) or None
        ``(L m, s_v m/s)`` of the obstacle-relative features appended to the network's basis
        input (learned avoidance, :func:`~neuroedge.control.sensor.obstacle_features`);
        None: no features.
    """

    def __init__(self, sensor, shield: EdgeShield | None = None, feature_scales=None):
        self.sensor = sensor
        self.shield = shield
        self.feature_scales = None if feature_scales is None else (
            float(feature_scales[0]), float(feature_scales[1]))
        self.n_features = 0 if feature_scales is None else 6

    def sense(self, n: int, x: np.ndarray) -> None:
        """Sample the sensor if step ``n`` is a sample step.

        Parameters
        ----------
        n : int
            Control step.
        x : ndarray
            The chaser's state.
        """
        self.sensor.update(n, x)

    def features(self, t: float, x: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the obstacle-relative features into ``out`` (see
        :meth:`~neuroedge.control.sensor.ObstacleSensor.features`).

        Parameters
        ----------
        t : float
            Time (s), for the tracks' constant-velocity extrapolation.
        x : ndarray
            The chaser's state (its own navigation).
        out : ndarray (6,)

        Returns
        -------
        ndarray (6,)
        """
        sp, sv = self.feature_scales
        return self.sensor.features(x, t, sp, sv, out)

    def filter(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The u to hold on the plant: ``u`` through the shield (unchanged without one).

        Parameters
        ----------
        t : float
            Time (s).
        x : ndarray
            The chaser's state.
        u : ndarray (m,)
            The network's output.

        Returns
        -------
        ndarray (m,)
        """
        if self.shield is None:
            return u
        return self.shield(x, t, u, self.sensor.active_tracks())
