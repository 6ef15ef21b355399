"""Spherical keep-out zones for the cloud's avoidance controllers (seed sections 4.3-4.4).

An obstacle is a sphere of radius ``R`` whose centre either moves on a straight line in the
target's LVLH frame (``motion="linear"``, static when the velocity is zero) or drifts freely
under the homogeneous Hill equations (``motion="cw"``), as an uncontrolled piece of debris near
the target would.
"""

from __future__ import annotations

import numpy as np

from neuroedge._checks import as_positive, as_vector
from neuroedge.errors import NeuroedgeError
from neuroedge.plants.cw import cw_closed_form, cw_matrices, mean_motion

MOTIONS = ("linear", "cw")
"""Accepted values of ``motion`` in :class:`SphereObstacle`."""


class SphereObstacle:
    """A spherical keep-out zone ``||p - c(t)|| >= R`` around a static or moving centre.

    Parameters
    ----------
    center : array_like, shape (3,)
        Centre at ``t = 0`` (m, LVLH frame).
    radius : float
        Keep-out radius ``R`` (m), > 0.
    velocity : array_like, shape (3,), optional
        Centre velocity at ``t = 0`` (m/s); zero (static) by default.
    motion : {"linear", "cw"}, optional
        ``"linear"``: ``c(t) = center + velocity * t`` (constant velocity, zero acceleration).
        ``"cw"``: the centre drifts under the homogeneous Hill equations from
        ``(center, velocity)`` (see :func:`~neuroedge.plants.cw.cw_closed_form`).
    n : float, optional
        Mean motion (rad/s) for ``motion="cw"``; default :func:`~neuroedge.plants.cw.mean_motion`.
        Ignored for ``"linear"``.

    Examples
    --------
    >>> ob = SphereObstacle([10.0, 0.0, 0.0], 2.0, velocity=[0.0, -0.1, 0.0])
    >>> ob.position(10.0)
    array([10., -1.,  0.])
    """

    def __init__(self, center, radius: float, velocity=(0.0, 0.0, 0.0), motion: str = "linear",
                 n: float | None = None):
        self.center = as_vector("center", center, 3)
        self.radius = as_positive("radius", radius)
        self.velocity = as_vector("velocity", velocity, 3)
        if motion not in MOTIONS:
            raise NeuroedgeError(f"motion must be one of {MOTIONS}, got {motion!r}")
        self.motion = motion
        self.n = None
        if motion == "cw":
            self.n = mean_motion() if n is None else float(n)
            # validates n > 0 and gives the drift used by acceleration_at
            A, _ = cw_matrices(self.n, "hill")
            self._drift = A[3:6, :]
            self._x0 = np.concatenate([self.center, self.velocity])

    @property
    def is_static(self) -> bool:
        """True if the centre never moves."""
        return self.motion == "linear" and not np.any(self.velocity)

    def _check_t(self, t) -> float:
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise NeuroedgeError(f"t must be a number, got {t!r}") from None
        if not np.isfinite(t):
            raise NeuroedgeError(f"t must be finite, got {t}")
        return t

    def state(self, t: float) -> np.ndarray:
        """Centre state ``[c, c_dot]`` at time ``t``, shape (6,).

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        ndarray, shape (6,)
        """
        t = self._check_t(t)
        if self.motion == "linear":
            return np.concatenate([self.center + self.velocity * t, self.velocity])
        return cw_closed_form(self._x0, t, self.n)[0]

    def position(self, t: float) -> np.ndarray:
        """Centre position ``c(t)`` (m), shape (3,): the first half of :meth:`state`.

        Parameters
        ----------
        t : float
            Time (s); the centre moves as ``motion`` says.

        Returns
        -------
        ndarray, shape (3,)
        """
        return self.state(t)[:3]

    def positions(self, ts) -> np.ndarray:
        """Centre positions at many times: row ``i`` is :meth:`position` ``(ts[i])``, bit for
        bit (linear motion in one vectorised product and sum, element by element the same
        operations).

        Parameters
        ----------
        ts : array_like, shape (n,)
            Times (s), finite.

        Returns
        -------
        ndarray, shape (n, 3)
        """
        ts = np.asarray(ts, dtype=float).reshape(-1)
        if self.motion != "linear":
            return np.array([self.position(t) for t in ts]).reshape(ts.size, 3)
        if not np.all(np.isfinite(ts)):
            raise NeuroedgeError("t must be finite, got a non-finite time")
        return self.center + self.velocity * ts[:, None]

    def acceleration_at(self, t: float) -> np.ndarray:
        """Centre acceleration ``c_ddot(t)`` (m/s^2), shape (3,): zero for linear motion.

        Parameters
        ----------
        t : float
            Time (s); for ``linear`` motion the result is zero whatever it is.

        Returns
        -------
        ndarray, shape (3,)
        """
        if self.motion == "linear":
            self._check_t(t)
            return np.zeros(3)
        return self._drift @ self.state(t)

    def distance(self, p, t: float) -> float:
        """Distance from point ``p`` to the centre at time ``t`` (m); inside if < ``radius``.

        Parameters
        ----------
        p : array_like, shape (3,)
            A point (m).
        t : float
            Time (s).

        Returns
        -------
        float
        """
        return float(np.linalg.norm(as_vector("p", p, 3) - self.position(t)))

    def __repr__(self) -> str:
        return (f"SphereObstacle(center={self.center.tolist()}, radius={self.radius}, "
                f"velocity={self.velocity.tolist()}, motion={self.motion!r}"
                + (f", n={self.n}" if self.n is not None else "") + ")")


class ActivityLog:
    """The log of an avoidance controller's calls: ``t_log`` (time of each call) and
    ``active_log`` (whether it changed the nominal ``u``), filled by the controller."""

    t_log: list
    active_log: list

    def interaction_window(self) -> tuple[float, float] | None:
        """``(first, last)`` time at which the controller changed ``u_nom``, or None if never.

        Returns
        -------
        tuple of float or None
        """
        idx = np.flatnonzero(self.active_log)
        if idx.size == 0:
            return None
        return self.t_log[idx[0]], self.t_log[idx[-1]]


def obstacle_list(obstacles) -> list[SphereObstacle]:
    """A list of :class:`SphereObstacle` (one obstacle alone is accepted), or an error.

    Parameters
    ----------
    obstacles : SphereObstacle or sequence of SphereObstacle

    Returns
    -------
    list of SphereObstacle
    """
    if isinstance(obstacles, SphereObstacle):
        obstacles = [obstacles]
    obstacles = list(obstacles)
    for i, ob in enumerate(obstacles):
        if not isinstance(ob, SphereObstacle):
            raise NeuroedgeError(f"obstacles[{i}] must be a SphereObstacle, got {type(ob)}")
    return obstacles
