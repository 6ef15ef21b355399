"""The plant interface: what the edge network drives."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Plant(Protocol):
    """A discrete-time plant stepped at the control period ``dt``.

    Attributes
    ----------
    state : ndarray, shape (n,)
        The current (measured) state.
    n_states, n_inputs : int
    dt : float
        Control period in seconds.

    A plant that also exposes ``Ad`` and ``Bd`` (exact zero-order-hold matrices) is stepped
    inside the compiled kernel; any other plant is stepped from Python, one control step at a
    time, through :meth:`step`.
    """

    state: np.ndarray
    n_states: int
    n_inputs: int
    dt: float

    def step(self, u: np.ndarray) -> np.ndarray:
        """Apply ``u`` held over one control period; return the new state.

        Parameters
        ----------
        u : ndarray, shape (m,)

        Returns
        -------
        ndarray, shape (n,)
        """

    def reset(self, x0: np.ndarray | None = None) -> np.ndarray:
        """Reset to ``x0`` (or the initial state) and return it.

        Parameters
        ----------
        x0 : ndarray, shape (n,), optional

        Returns
        -------
        ndarray, shape (n,)
        """


def rk4_step(f, x: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of ``dx/dt = f(x)`` over ``h`` (the input held).

    Parameters
    ----------
    f : callable
        ``f(x) -> dx/dt``.
    x : ndarray
    h : float

    Returns
    -------
    ndarray
    """
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
