"""Linear time-invariant plants with exact zero-order-hold discretisation."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from neuroedge.errors import NeuroedgeError


def as_matrix(name: str, value, shape: tuple[int | None, int | None]) -> np.ndarray:
    """Convert ``value`` to a finite float matrix of ``shape`` (None = any) or raise."""
    try:
        arr = np.atleast_2d(np.asarray(value, dtype=float))
    except (TypeError, ValueError) as exc:
        raise NeuroedgeError(f"{name} must be a numeric matrix: {exc}") from None
    if arr.ndim != 2:
        raise NeuroedgeError(f"{name} must be 2-D, got {arr.ndim}-D")
    for axis, want in enumerate(shape):
        if want is not None and arr.shape[axis] != want:
            raise NeuroedgeError(f"{name} has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise NeuroedgeError(f"{name} contains NaN or inf")
    return arr


def as_vector(name: str, value, n: int | None = None) -> np.ndarray:
    """Convert ``value`` to a finite float vector of length ``n`` (None = any) or raise."""
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise NeuroedgeError(f"{name} must be a numeric vector: {exc}") from None
    if n is not None and arr.size != n:
        raise NeuroedgeError(f"{name} has length {arr.size}, expected {n}")
    if not np.all(np.isfinite(arr)):
        raise NeuroedgeError(f"{name} contains NaN or inf")
    return arr


def as_positive(name: str, value) -> float:
    """A positive finite number, or a one-line error naming ``name``."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise NeuroedgeError(f"{name} must be a number, got {value!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise NeuroedgeError(f"{name} must be a positive finite number, got {value}")
    return value


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation.

    ``expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]``, so ``x[k+1] = Ad x[k] + Bd u[k]`` is
    exact for ``u`` held constant over the period.
    """
    n, m = B.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n] = A
    blk[:n, n:] = B
    e = expm(blk * dt)
    return e[:n, :n].copy(), e[:n, n:].copy()


class LTIPlant:
    """Continuous LTI plant ``dx/dt = A x + B u`` stepped exactly under zero-order hold.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    dt : float
        Control period (s), > 0.
    x0 : array_like, shape (n,)
        Initial state.

    Examples
    --------
    >>> p = LTIPlant([[0, 1], [-2, 0]], [[0], [1]], dt=0.01, x0=[5, 2])
    >>> p.step([0.0]).shape
    (2,)
    """

    def __init__(self, A, B, dt: float, x0=None):
        A = as_matrix("A", A, (None, None))
        n = A.shape[0]
        if A.shape[1] != n:
            raise NeuroedgeError(f"A must be square, got shape {A.shape}")
        B = as_matrix("B", B, (None, None))
        if B.shape[0] != n:
            if B.ndim == 2 and B.shape[0] == 1 and B.shape[1] == n:
                B = B.T
            else:
                raise NeuroedgeError(f"B has shape {B.shape}, expected ({n}, m) to match A")
        if not (np.isfinite(dt) and dt > 0):
            raise NeuroedgeError(f"dt must be a positive number, got {dt}")
        self.A, self.B, self.dt = A, B, float(dt)
        self.n_states, self.n_inputs = n, B.shape[1]
        self.Ad, self.Bd = zoh(A, B, self.dt)
        self.x0 = np.zeros(n) if x0 is None else as_vector("x0", x0, n)
        self.state = self.x0.copy()

    @classmethod
    def from_statespace(cls, sys, dt: float, x0=None) -> LTIPlant:
        """Build from a continuous python-control ``StateSpace`` (only A and B are used)."""
        if getattr(sys, "dt", 0) not in (0, None):
            raise NeuroedgeError("from_statespace expects a continuous-time StateSpace (dt=0)")
        return cls(np.asarray(sys.A), np.asarray(sys.B), dt=dt, x0=x0)

    def step(self, u) -> np.ndarray:
        u = np.asarray(u, dtype=float).reshape(self.n_inputs)
        self.state = self.Ad @ self.state + self.Bd @ u
        return self.state

    def reset(self, x0=None) -> np.ndarray:
        if x0 is not None:
            self.x0 = as_vector("x0", x0, self.n_states)
        self.state = self.x0.copy()
        return self.state
