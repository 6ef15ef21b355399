"""LQR cloud controller through python-control (seed eq. 12, 18-20)."""

from __future__ import annotations

from collections.abc import Callable

import control as ct
import numpy as np
from numba import njit

from neuroedge._checks import as_matrix
from neuroedge.errors import NeuroedgeError

Policy = Callable[[np.ndarray, float], np.ndarray]
"""Any cloud controller: ``u = policy(x, t)``."""


def lqr(A, B, Q, R) -> np.ndarray:
    """Continuous-time LQR gain ``K`` minimising ``int x'Qx + u'Ru`` (seed eq. 19-20).

    Solved by python-control with ``method='scipy'``; ``u = -K x``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n)
    R : array_like, shape (m, m)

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
    try:
        K, _, _ = ct.lqr(A, B, Q, R, method="scipy")
    except Exception as exc:  # python-control raises several types for unsolvable problems
        raise NeuroedgeError(f"LQR design failed: {exc}") from None
    return np.asarray(K, dtype=float)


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
        return -self.K @ x

    @property
    def rollout(self):
        """:meth:`compiled_rollout`, for ``u = -K x`` only: a subclass with its own
        ``__call__`` has no ``rollout`` (the cloud then loops over its calls).

        Returns
        -------
        callable
        """
        if type(self).__call__ is not LQRController.__call__:
            raise AttributeError("rollout")
        return self.compiled_rollout

    def compiled_rollout(self, x0, Ad, Bd, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """The closed loop ``x_{k+1} = Ad x_k + Bd u_k``, ``u_k = -K x_k``, in one compiled
        call (the cloud's reference and its rehearsal episodes use it): the products of the
        Python loop of ``policy(x, t)`` calls, bit for bit on the rendezvous model, within a
        few ulp on the 2 x 2 workbench (the golden summaries are unchanged).

        Parameters
        ----------
        x0 : array_like (n,)
            Initial state.
        Ad, Bd : array_like
            The discrete model the loop runs on.
        n_steps : int
            Steps.

        Returns
        -------
        x : ndarray (n_steps + 1, n)
        u : ndarray (n_steps, m)
        """
        f = np.float64
        return _rollout(np.ascontiguousarray(self.K, f), np.ascontiguousarray(Ad, f),
                        np.ascontiguousarray(Bd, f), np.ascontiguousarray(x0, f), int(n_steps))


@njit(cache=True)
def _rollout(K, Ad, Bd, x0, n):
    """``x``, ``u`` of :meth:`LQRController.compiled_rollout` (the products as numpy's ``@``)."""
    x = np.empty((n + 1, x0.size))
    u = np.empty((n, K.shape[0]))
    x[0] = x0
    for i in range(n):
        u[i] = -(K @ x[i])
        x[i + 1] = Ad @ x[i] + Bd @ u[i]
    return x, u
