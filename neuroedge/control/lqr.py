"""LQR cloud controller through python-control (seed eq. 12, 18-20)."""

from __future__ import annotations

from collections.abc import Callable

import control as ct
import numpy as np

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
