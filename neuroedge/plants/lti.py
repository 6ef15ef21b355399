"""Linear time-invariant plants with exact zero-order-hold discretisation."""

from __future__ import annotations

import numpy as np

from neuroedge._checks import as_matrix, as_positive, as_vector
from neuroedge.errors import NeuroedgeError


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: ``expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]``.

    ``x[k+1] = Ad x[k] + Bd u[k]`` is exact for ``u`` held constant over the period. The
    computation of python-control's ``sample_system(..., method="zoh")`` (SciPy's
    ``cont2discrete``), without importing either in every process that runs; tested against
    python-control and against closed forms.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    dt : float
        Sampling period (s).

    Returns
    -------
    Ad, Bd : ndarray
        The discrete-time matrices.
    """
    from scipy.linalg import expm

    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    # the runs of a sweep or a study discretise the same plant again and again (expm, 1 ms
    # of a 6 ms workbench run): matrices already discretised at this dt in this process are
    # returned again (copies), bit for bit what expm gives
    key = (A.shape, A.tobytes(), B.shape, B.tobytes(), float(dt))
    hit = _ZOH.get(key)
    if hit is None:
        n, m = B.shape
        M = np.zeros((n + m, n + m))
        M[:n, :n], M[:n, n:] = A, B
        E = expm(dt * M)
        hit = E[:n, :n].copy(), E[:n, n:].copy()
        if len(_ZOH) >= _ZOH_KEPT:
            _ZOH.pop(next(iter(_ZOH)))  # the oldest
        _ZOH[key] = hit
    return hit[0].copy(), hit[1].copy()


_ZOH: dict = {}  # (shape, bytes) of A and B, dt -> (Ad, Bd) (discretised in this process)
_ZOH_KEPT = 64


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
        one_d = np.ndim(B) == 1  # a vector [b1, .., bn]: one input's column
        B = as_matrix("B", B, (None, None))
        if B.shape[0] != n:
            if one_d and B.shape == (1, n):
                B = B.T
            else:  # a (1, n) matrix is not guessed to be its transpose (a scenario file's
                # is not either): which one was meant is for the caller to say
                raise NeuroedgeError(f"B has shape {B.shape}, expected ({n}, m) to match A")
        dt = as_positive("dt", dt)
        self.A, self.B, self.dt = A, B, dt
        self.n_states, self.n_inputs = n, B.shape[1]
        self.Ad, self.Bd = zoh(A, B, self.dt)
        self.x0 = np.zeros(n) if x0 is None else as_vector("x0", x0, n)
        self.state = self.x0.copy()

    @classmethod
    def from_statespace(cls, sys, dt: float, x0=None) -> LTIPlant:
        """Build from a continuous python-control ``StateSpace`` (only A and B are used).

        Parameters
        ----------
        sys : control.StateSpace
            A continuous-time system.
        dt : float
            Control period (s).
        x0 : array_like, optional
            Initial state (default zeros).

        Returns
        -------
        LTIPlant
        """
        if getattr(sys, "dt", 0) not in (0, None):
            raise NeuroedgeError("from_statespace expects a continuous-time StateSpace (dt=0)")
        return cls(np.asarray(sys.A), np.asarray(sys.B), dt=dt, x0=x0)

    def step(self, u) -> np.ndarray:
        """One exact ZOH step ``x <- Ad x + Bd u``.

        Parameters
        ----------
        u : array_like, shape (m,)
            Held over the control period.

        Returns
        -------
        ndarray, shape (n,)
            The new state.
        """
        try:
            u = np.asarray(u, dtype=float).reshape(self.n_inputs)
        except (TypeError, ValueError):  # a numpy reshape or cast error named nothing
            raise NeuroedgeError(f"LTIPlant.step(u): u must be {self.n_inputs} number(s), got "
                                 f"{u!r}") from None
        self.state = self.Ad @ self.state + self.Bd @ u
        return self.state

    def reset(self, x0=None) -> np.ndarray:
        """Back to ``x0`` (the given one, or the initial state).

        Parameters
        ----------
        x0 : array_like, shape (n,), optional

        Returns
        -------
        ndarray, shape (n,)
        """
        if x0 is not None:
            self.x0 = as_vector("x0", x0, self.n_states)
        self.state = self.x0.copy()
        return self.state
