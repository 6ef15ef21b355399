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
