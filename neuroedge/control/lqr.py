"""LQR cloud controller (seed eq. 12, 18-20), python-control's computation on SciPy."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from neuroedge._checks import as_matrix
from neuroedge.errors import NeuroedgeError

Policy = Callable[[np.ndarray, float], np.ndarray]
"""Any cloud controller: ``u = policy(x, t)``."""


def lqr(A, B, Q, R) -> np.ndarray:
    """Continuous-time LQR gain ``K`` minimising ``int x'Qx + u'Ru`` (seed eq. 19-20).

    ``K = R^-1 B^T X`` with ``X`` the stabilising solution of the algebraic Riccati equation
    ``A^T X + X A - X B R^-1 B^T X + Q = 0`` (:func:`scipy.linalg.solve_continuous_are`):
    the computation python-control's ``lqr(..., method='scipy')`` makes, without its import
    (about 1.4 s with scipy.signal) in every process that runs. Tested against python-control
    and against the Riccati residual; ``u = -K x``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n)
        Symmetric, positive semidefinite.
    R : array_like, shape (m, m)
        Symmetric, positive definite.

    Returns
    -------
    ndarray, shape (m, n)
        ``K``, with ``u = -K x``.
    """
    A = as_matrix("A", A, (None, None))
    n = A.shape[0]
    B = as_matrix("B", B, (n, None))
    m = B.shape[1]
    Q = as_matrix("Q", Q, (n, n))
    R = as_matrix("R", R, (m, m))
    # the runs of a sweep, a fault study or a comparison design the same gain again and
    # again (2 ms of a 20 ms workbench run): a gain already designed from these exact
    # matrices in this process is returned again (a copy), bit for bit what the design gives
    key = tuple((M.shape, M.tobytes()) for M in (A, B, Q, R))
    K = _GAINS.get(key)
    if K is None:
        K = _design(A, B, Q, R)
        if len(_GAINS) >= _GAINS_KEPT:
            _GAINS.pop(next(iter(_GAINS)))  # the oldest
        _GAINS[key] = K
    return K.copy()


_GAINS: dict = {}  # (shape, bytes) of A, B, Q, R -> K (lqr's gains designed in this process)
_GAINS_KEPT = 64


def _design(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """:func:`lqr` on checked float matrices, without the memo."""
    from scipy.linalg import solve_continuous_are

    for name, M in (("Q", Q), ("R", R)):
        if not np.allclose(M, M.T):
            raise NeuroedgeError(f"LQR design failed: {name} must be symmetric")
    # the Riccati solver's own complaint about an indefinite weight names neither matrix
    # ("Hamiltonian pencil has eigenvalues too close to the imaginary axis"): check first,
    # to a tolerance relative to the weight's scale (rounding leaves -1e-16 * |Q| on a PSD Q)
    for name, M, need in (("Q", Q, "positive semidefinite"), ("R", R, "positive definite")):
        w = np.linalg.eigvalsh((M + M.T) / 2.0)
        tol = 1e-12 * float(np.abs(w).max())
        if w.min() < -tol or (name == "R" and w.min() <= tol):
            raise NeuroedgeError(f"LQR design failed: {name} must be {need}, its smallest "
                                 f"eigenvalue is {w.min():.4g}")
    try:
        X = solve_continuous_are(A, B, Q, R)
        K = np.linalg.solve(R, B.T @ X)
    except (np.linalg.LinAlgError, ValueError) as exc:
        why = unstabilizable_modes(A, B)
        if why:
            modes = ", ".join(f"{lam:.4g}" for lam in why)
            raise NeuroedgeError(
                f"LQR design failed: the plant (A, B) is not stabilizable: B cannot move its "
                f"mode(s) at {modes} (eigenvalues of A with real part >= 0)") from None
        r_min = float(np.linalg.eigvalsh((R + R.T) / 2.0).min())
        q_max = float(np.abs(np.linalg.eigvalsh((Q + Q.T) / 2.0)).max())
        if q_max > 0 and r_min / q_max < 1e-12:  # scipy's message names no matrix
            raise NeuroedgeError(
                f"LQR design failed: R is too small against Q to solve the Riccati equation "
                f"(smallest eigenvalue of R {r_min:.3g}, largest of Q {q_max:.3g}; scipy: "
                f"{exc}); weigh u more (a larger controller.R)") from None
        raise NeuroedgeError(f"LQR design failed: {exc}") from None
    return np.asarray(K, dtype=float)


def unstabilizable_modes(A, B, tol: float = 1e-9) -> list:
    """Eigenvalues of ``A`` with real part >= 0 that ``B`` cannot move (Hautus / PBH test:
    ``rank [A - lambda I, B] < n``); empty if ``(A, B)`` is stabilizable.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    tol : float
        Relative tolerance of the rank decision (on the singular values, scaled by the
        largest).

    Returns
    -------
    list of complex or float
        The unstabilizable eigenvalues, each once (real ones as float).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n = A.shape[0]
    out = []
    for lam in np.linalg.eigvals(A):
        if lam.real < 0.0 or any(abs(lam - seen) <= 1e-9 * max(1.0, abs(lam)) for seen in out):
            continue  # stable, or a repeated eigenvalue already tested
        sv = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        if sv[-1] <= tol * max(sv[0], 1.0):  # n singular values: [A - lam I, B] is n x (n+m)
            out.append(float(lam.real) if lam.imag == 0 else complex(lam))
    return out


class LQRController:
    """State feedback ``u = -K x`` with ``K`` from :func:`lqr`, usable as a ``policy(x, t)``.

    Parameters
    ----------
    A, B, Q, R : array_like
        The cloud's model and weights.
    """

    def __init__(self, A, B, Q, R):
        self.K = lqr(A, B, Q, R)

    def __call__(self, x: np.ndarray, t: float = 0.0) -> np.ndarray:
        try:
            return -self.K @ x
        except (TypeError, ValueError):  # numpy's matmul or ufunc error named nothing
            raise NeuroedgeError(f"LQRController(x, t): x must be {self.K.shape[1]} number(s), "
                                 f"got {x!r}") from None

    def reference_key(self) -> tuple | None:
        """What this controller's closed loop on a model depends on (its gain), for
        :class:`~neuroedge.link.cloud.CloudService` to reuse a reference another run computed
        with an equal key; None for a subclass (its behaviour need not be in ``K``).

        Returns
        -------
        tuple or None
        """
        if type(self) is not LQRController:
            return None
        return (f"{type(self).__module__}.{type(self).__qualname__}", self.K)

    def rollout(self, x0: np.ndarray, Ad: np.ndarray, Bd: np.ndarray,
                n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """The closed loop ``u = -K x``, ``x+ = Ad x + Bd u`` from ``x0``: :meth:`rollout_many`
        of one state, bit for bit the cloud's loop of calls (tested), without a Python call and
        an array conversion per step.

        Parameters
        ----------
        x0 : ndarray (nx,)
        Ad : ndarray (nx, nx)
        Bd : ndarray (nx, m)
        n_steps : int

        Returns
        -------
        x : ndarray (n_steps + 1, nx)
        u : ndarray (n_steps, m)
            Non-finite where the loop diverged (the caller checks).
        """
        xs, us = self.rollout_many(np.asarray(x0, dtype=float).reshape(1, -1), Ad, Bd, n_steps)
        return np.ascontiguousarray(xs[0]), np.ascontiguousarray(us[0])

    def rollout_many(self, x0s: np.ndarray, Ad: np.ndarray, Bd: np.ndarray,
                     n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Closed loops ``u = -K x``, ``x+ = Ad x + Bd u`` from every row of ``x0s`` at once:
        one stacked matrix product per step instead of a call per loop and step. numpy's
        stacked ``@`` forms each loop's product as ``-K @ x`` alone does, so every loop is the
        one :meth:`__call__` step by step gives, bit for bit (tested).

        Parameters
        ----------
        x0s : ndarray (E, nx)
            Initial states.
        Ad : ndarray (nx, nx)
        Bd : ndarray (nx, m)
            The exact discretisation the loops run on.
        n_steps : int

        Returns
        -------
        xs : ndarray (E, n_steps + 1, nx)
            A view of a step-major buffer (not C-contiguous).
        us : ndarray (E, n_steps, m)
            Non-finite where a loop diverged (the caller checks).
        """
        x0s = np.array(np.atleast_2d(x0s), dtype=float)
        E, nx = x0s.shape
        K_neg = -self.K
        # step-major buffers, written in place by the same products (``out=`` changes where a
        # product goes, not how it is formed)
        xs = np.empty((n_steps + 1, E, nx, 1))
        us = np.empty((n_steps, E, K_neg.shape[0], 1))
        xs[0, :, :, 0] = x0s
        ax, bu = np.empty((E, nx, 1)), np.empty((E, nx, 1))
        with np.errstate(all="ignore"):  # a diverging loop shows as non-finite values
            for i in range(n_steps):
                np.matmul(K_neg, xs[i], out=us[i])
                np.matmul(Ad, xs[i], out=ax)
                np.matmul(Bd, us[i], out=bu)
                np.add(ax, bu, out=xs[i + 1])
        return xs[..., 0].transpose(1, 0, 2), us[..., 0].transpose(1, 0, 2)  # views
