"""Clohessy-Wiltshire (Hill) relative motion about a circular orbit (seed eq. 13-17).

Frame
-----
The seed's target frame is the local-vertical/local-horizontal (LVLH) frame of Fehse's
rendezvous textbook, centred on the target:

* ``x`` along-track (V-bar, direction of orbital velocity),
* ``y`` opposite to the orbit normal (-H-bar),
* ``z`` toward the Earth centre (R-bar).

State ``[x, y, z, vx, vy, vz]`` in metres and metres per second; the input is a specific force
(acceleration, m/s^2, unit mass; the seed's plots label it "N"). The standard Hill equations in
this frame are ::

    x'' =  2 n z'              + u_x
    y'' = -n^2 y               + u_y
    z'' = -2 n x' + 3 n^2 z    + u_z

The seed prints (eq. 13-17) a different matrix, with the ``n^2`` terms on velocities and ``2 n^2``
where the standard form has ``3 n^2``; it is kept as the ``"seed-printed"`` variant so that its
behaviour can be shown, but ``"hill"`` is the default.
"""

from __future__ import annotations

import numpy as np

from neuroedge._checks import as_positive, as_vector
from neuroedge.errors import NeuroedgeError
from neuroedge.plants.lti import LTIPlant

MU_EARTH_KM3S2 = 398600.0
"""Earth's gravitational parameter used by the seed (Table 2), km^3/s^2."""

TARGET_RADIUS_KM = 6771.0
"""Target's circular-orbit radius used by the seed (Table 2), km."""

CW_VARIANTS = ("hill", "seed-printed")
"""Accepted values of ``variant`` in :func:`cw_matrices`."""


def _check_n(n) -> float:
    return as_positive("n (mean motion)", n)


def mean_motion(mu_earth_km3s2: float = MU_EARTH_KM3S2,
                radius_km: float = TARGET_RADIUS_KM) -> float:
    """Mean motion of a circular orbit, ``n = sqrt(mu / R^3)``.

    Parameters
    ----------
    mu_earth_km3s2 : float, optional
        Gravitational parameter in km^3/s^2 (default: the seed's 398600).
    radius_km : float, optional
        Orbital radius in km (default: the seed's 6771).

    Returns
    -------
    float
        Mean motion in rad/s (about 1.1332e-3 for the defaults).

    Examples
    --------
    >>> round(mean_motion(), 7)
    0.0011332
    """
    for name, value in (("mu_earth_km3s2", mu_earth_km3s2), ("radius_km", radius_km)):
        if not (isinstance(value, (int, float, np.floating, np.integer))
                and np.isfinite(value) and value > 0):
            raise NeuroedgeError(f"{name} must be a positive finite number, got {value!r}")
    return float(np.sqrt(float(mu_earth_km3s2) / float(radius_km) ** 3))


def cw_matrices(n: float, variant: str = "hill") -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time CW state-space matrices ``dx/dt = A x + B u`` (seed eq. 16-17).

    Parameters
    ----------
    n : float
        Mean motion (rad/s), > 0.
    variant : {"hill", "seed-printed"}, optional
        ``"hill"`` (default): the standard Hill equations in the seed's LVLH frame (see the
        module docstring). ``"seed-printed"``: the seed's eq. 17 exactly as printed, with rows
        4-6 of ``A`` equal to ``[0,0,0,0,0,2n]``, ``[0,0,0,0,-n^2,0]``, ``[0,0,0,-2n,0,2n^2]``.

    Returns
    -------
    A : ndarray, shape (6, 6)
    B : ndarray, shape (6, 3)
        ``B = [0; I3]``: the input is an acceleration.

    Raises
    ------
    NeuroedgeError
        If ``n`` is not positive or ``variant`` is unknown.
    """
    n = _check_n(n)
    A = np.zeros((6, 6))
    A[0:3, 3:6] = np.eye(3)
    if variant == "hill":
        A[3, 5] = 2.0 * n  # x'' = 2n z'
        A[4, 1] = -(n**2)  # y'' = -n^2 y
        A[5, 3] = -2.0 * n  # z'' = -2n x' + 3n^2 z
        A[5, 2] = 3.0 * n**2
    elif variant == "seed-printed":
        A[3, 5] = 2.0 * n  # eq. 13
        A[4, 4] = -(n**2)  # eq. 14 (n^2 on y')
        A[5, 3] = -2.0 * n  # eq. 15 (2n^2 on z')
        A[5, 5] = 2.0 * n**2
    else:
        raise NeuroedgeError(f"variant must be one of {CW_VARIANTS}, got {variant!r}")
    B = np.zeros((6, 3))
    B[3:6, :] = np.eye(3)
    return A, B


def cw_closed_form(x0, t, n: float) -> np.ndarray:
    """Closed-form solution of the homogeneous Hill equations (no thrust) in the LVLH frame.

    Integrating ``x'' = 2n z'`` once gives ``x' = 2n z + c`` with ``c = vx0 - 2n z0``;
    substituted into ``z'' = -2n x' + 3n^2 z`` this is ``z'' + n^2 z = -2n c``, a harmonic
    oscillator about ``-2c/n``. With ``s = sin(nt)``, ``k = cos(nt)``::

        x(t)  = x0 + (6n z0 - 3 vx0) t + (4 vx0 - 6n z0) s / n + 2 vz0 (1 - k) / n
        y(t)  = y0 k + vy0 s / n
        z(t)  = 4 z0 - 2 vx0 / n + (2 vx0 / n - 3 z0) k + vz0 s / n
        vx(t) = 6n z0 - 3 vx0 + (4 vx0 - 6n z0) k + 2 vz0 s
        vy(t) = -n y0 s + vy0 k
        vz(t) = (3n z0 - 2 vx0) s + vz0 k

    Parameters
    ----------
    x0 : array_like, shape (6,)
        Initial state ``[x, y, z, vx, vy, vz]`` (m, m/s).
    t : float or array_like, shape (T,)
        Times (s) since the initial state; may be negative.
    n : float
        Mean motion (rad/s), > 0.

    Returns
    -------
    ndarray, shape (T, 6)
        The state at each time (``T = 1`` for a scalar ``t``).
    """
    n = _check_n(n)
    x0 = as_vector("x0", x0, 6)
    t = as_vector("t", t)
    px, py, pz, vx, vy, vz = x0
    s, k = np.sin(n * t), np.cos(n * t)
    out = np.empty((t.size, 6))
    out[:, 0] = px + (6 * n * pz - 3 * vx) * t + (4 * vx - 6 * n * pz) * s / n \
        + 2 * vz * (1 - k) / n
    out[:, 1] = py * k + vy * s / n
    out[:, 2] = 4 * pz - 2 * vx / n + (2 * vx / n - 3 * pz) * k + vz * s / n
    out[:, 3] = 6 * n * pz - 3 * vx + (4 * vx - 6 * n * pz) * k + 2 * vz * s
    out[:, 4] = -n * py * s + vy * k
    out[:, 5] = (3 * n * pz - 2 * vx) * s + vz * k
    return out


class CWPlant(LTIPlant):
    """Chaser relative to the target under CW dynamics, stepped exactly under zero-order hold.

    Parameters
    ----------
    dt : float
        Control period (s), > 0.
    x0 : array_like, shape (6,), optional
        Initial state ``[x, y, z, vx, vy, vz]`` (m, m/s); zeros by default.
    n : float, optional
        Mean motion (rad/s); default :func:`mean_motion` with the seed's constants.
    variant : {"hill", "seed-printed"}, optional
        Which matrix to use, see :func:`cw_matrices`.

    Attributes
    ----------
    n : float
    variant : str
    A, B, Ad, Bd, dt, state : see :class:`~neuroedge.plants.lti.LTIPlant`.

    Examples
    --------
    >>> p = CWPlant(dt=0.01, x0=[70, 30, -5, -1.7, -0.9, 0.25])
    >>> p.step([0.0, 0.0, 0.0]).shape
    (6,)
    """

    def __init__(self, dt: float, x0=None, n: float | None = None, variant: str = "hill"):
        self.n = mean_motion() if n is None else _check_n(n)
        self.variant = variant
        A, B = cw_matrices(self.n, variant)
        super().__init__(A, B, dt=dt, x0=x0)


def cw_plant(dt: float, x0=None, n: float | None = None, variant: str = "hill") -> CWPlant:
    """Factory for :class:`CWPlant` (same parameters); the front door in python-control style.

    Parameters
    ----------
    dt : float
        Control period (s).
    x0 : array_like, shape (6,), optional
    n : float, optional
        Mean motion (rad/s); default :func:`mean_motion`.
    variant : {"hill", "seed-printed"}

    Returns
    -------
    CWPlant
    """
    return CWPlant(dt=dt, x0=x0, n=n, variant=variant)
