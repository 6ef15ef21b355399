r"""Artificial potential field avoidance: the simple alternative to the CBF safety filter.

A repulsive potential (Khatib 1986) is added to the nominal controller for every obstacle whose
surface is closer than the influence distance :math:`\rho_0`. With :math:`d = p - c(t)` and the
distance to the surface :math:`\rho = \|d\| - R`,

.. math::

    U_{rep} = \tfrac12 k \left(\frac{1}{\rho} - \frac{1}{\rho_0}\right)^2 \quad (\rho < \rho_0),
    \qquad
    u = u_{nom} - \nabla_p U_{rep}
      = u_{nom} + k \left(\frac{1}{\rho} - \frac{1}{\rho_0}\right)\frac{1}{\rho^2}
        \frac{d}{\|d\|} .

It is cheap (no optimisation) but gives **no safety guarantee**: the push ignores the closing
speed and the dynamics (a fast chaser can still enter the sphere), the field can trap the
chaser in a local minimum where it balances the nominal pull, and it changes ``u`` whenever the
chaser is inside the influence shell, even when moving away. Use
:class:`~neuroedge.control.cbf.CBFSafetyFilter` for a guarantee.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from neuroedge._checks import as_positive, as_vector
from neuroedge.control.lqr import Policy
from neuroedge.control.obstacles import ActivityLog, SphereObstacle, obstacle_list
from neuroedge.errors import NeuroedgeError

_positive = as_positive


class PotentialFieldController(ActivityLog):
    """Nominal policy plus artificial-potential-field repulsion; itself a ``policy(x, t)``.

    Parameters
    ----------
    nominal : Policy
        Nominal controller ``u_nom = nominal(x, t)``.
    obstacles : sequence of SphereObstacle
        Keep-out spheres (a single obstacle is accepted too).
    gain : float
        Repulsion gain ``k`` (> 0; units of acceleration times length^3, m^4/s^2 here).
    influence_radius : float
        Influence distance ``rho_0`` from the sphere's *surface* (m), > 0: no push beyond it.
    u_max : float, optional
        Clip each component of the result to ``[-u_max, u_max]``. None: no clipping.
    min_distance : float, optional
        Floor on ``rho`` (m) so that the push stays finite at or inside the surface.

    Attributes
    ----------
    active_log : list of bool
        Whether any repulsion was applied at each call.
    t_log : list of float
        The time ``t`` of each call.
    last_u_nom : ndarray or None

    Examples
    --------
    >>> import numpy as np
    >>> ctl = PotentialFieldController(lambda x, t: np.zeros(3),
    ...                                [SphereObstacle([0, 0, 0], 1.0)], gain=1.0,
    ...                                influence_radius=2.0)
    >>> ctl(np.array([2.0, 0, 0, 0, 0, 0]), 0.0)  # rho = 1: push (1 - 1/2) / 1 along +x
    array([0.5, 0. , 0. ])
    """

    def __init__(self, nominal: Policy, obstacles: Sequence[SphereObstacle], gain: float,
                 influence_radius: float, u_max: float | None = None,
                 min_distance: float = 1e-3):
        if not callable(nominal):
            raise NeuroedgeError("nominal must be a callable policy u = nominal(x, t)")
        self.nominal = nominal
        self.obstacles = obstacles = obstacle_list(obstacles)
        self.gain = _positive("gain", gain)
        self.influence_radius = _positive("influence_radius", influence_radius)
        self.u_max = None if u_max is None else _positive("u_max", u_max)
        self.min_distance = _positive("min_distance", min_distance)
        self.reset()

    def reset(self) -> None:
        """Clear the logs."""
        self.active_log: list[bool] = []
        self.t_log: list[float] = []
        self.last_u_nom: np.ndarray | None = None

    def repulsion(self, x, t: float) -> np.ndarray:
        """The summed repulsive acceleration ``-grad U_rep`` at (x, t), shape (3,).

        Parameters
        ----------
        x : array_like
            The chaser's state (position = states 0-2).
        t : float
            Time (s).

        Returns
        -------
        ndarray, shape (3,)
        """
        x = as_vector("x", x)
        if x.size < 3:
            raise NeuroedgeError(f"x must hold at least the 3 position states, got {x.size}")
        p = x[0:3]
        push = np.zeros(3)
        rho0 = self.influence_radius
        for ob in self.obstacles:
            d = p - ob.position(t)
            dist = float(np.linalg.norm(d))
            rho = max(dist - ob.radius, self.min_distance)
            if rho >= rho0:
                continue
            # at the centre the direction is undefined: push along +x by convention
            e = d / dist if dist > 0 else np.array([1.0, 0.0, 0.0])
            push += self.gain * (1.0 / rho - 1.0 / rho0) / rho**2 * e
        return push

    def __call__(self, x, t: float = 0.0) -> np.ndarray:
        """``u = u_nom + repulsion`` (clipped to ``u_max`` if given)."""
        x = as_vector("x", x)
        t = float(t)
        u_nom = np.asarray(self.nominal(x, t), dtype=float).reshape(-1)
        if u_nom.size != 3:
            raise NeuroedgeError(f"nominal(x, t) must return 3 components, got {u_nom.size}")
        self.last_u_nom = u_nom
        push = self.repulsion(x, t)
        u = u_nom + push
        if self.u_max is not None:
            u = np.clip(u, -self.u_max, self.u_max)
        self.t_log.append(t)
        self.active_log.append(bool(np.any(push)))
        return u
