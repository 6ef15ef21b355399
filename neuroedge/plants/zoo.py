"""A zoo of plants nobody tuned the edge network for (beyond the seed).

Each entry is a :class:`ZooPlant`: the plant the edge drives, the cloud's model of it (its
linearisation when the plant is nonlinear), the cloud's LQR weights, the initial state, and
the time the world gives: the run's duration and the deadline of the handover (the link is
cut then, ready or not). :func:`zoo` lists them; :func:`get` builds one by name.

* ``cartpole``: a cart-pole linearised about the upright pole; 4 states, 1 input,
  open-loop unstable (a real pole at +4.6 /s).
* ``pendulum``: an inverted pendulum with its full ``sin`` nonlinearity, stepped from Python
  (plant protocol, RK4 at the control step), unstable at the top; the cloud's model is the
  linearisation at the upright equilibrium (:meth:`InvertedPendulum.linearisation`).
* ``motor``: a DC motor positioning a load: angle (an integrator of speed), speed, current;
  3 states, 1 input.
* ``two-mass``: two masses and springs, each pushed by its own actuator, damping ratio about
  0.02: a lightly damped MIMO plant, 4 states, 2 inputs.
* ``cw``: the seed's Clohessy-Wiltshire rendezvous (6 states, 3 inputs).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from neuroedge.errors import NeuroedgeError
from neuroedge.plants.base import rk4_step
from neuroedge.plants.cw import CWPlant
from neuroedge.plants.lti import LTIPlant, as_vector

DT = 0.01


@dataclass
class ZooPlant:
    """One zoo entry.

    Parameters
    ----------
    name : str
    plant : object
        The plant the edge drives (plant protocol).
    cloud_model : LTIPlant
        What the cloud knows: the plant itself when LTI, its linearisation otherwise.
    Q, R : ndarray
        The cloud's LQR weights.
    duration : float
        Length of the run (s).
    handover : float
        Deadline of the handover (s): the link is cut then.
    description : str
    notes : dict
        What is known about the entry (sources, caveats).
    """

    name: str
    plant: object
    cloud_model: LTIPlant
    Q: np.ndarray
    R: np.ndarray
    duration: float
    handover: float
    description: str = ""
    notes: dict = field(default_factory=dict)


class InvertedPendulum:
    """A pendulum about its upright position, with the full nonlinearity (plant protocol).

    ``theta'' = (g / l) sin(theta) - b theta' + u / (m l^2)``, state ``[theta, theta']``
    (rad, rad/s), stepped by RK4 over the control step with ``u`` held.

    Parameters
    ----------
    dt : float
        Control period (s).
    x0 : array_like (2,)
        Initial state.
    g, l, m, b : float
        Gravity (m/s^2), length (m), mass (kg), viscous damping (1/s).
    """

    n_states, n_inputs = 2, 1

    def __init__(self, dt: float = DT, x0=(0.3, 0.0), g: float = 9.81, l: float = 1.0,
                 m: float = 1.0, b: float = 0.1):
        self.dt = float(dt)
        self.g, self.l, self.m, self.b = float(g), float(l), float(m), float(b)
        self.x0 = as_vector("x0", x0, 2).copy()
        self.reset()

    def _f(self, x, u):
        th, w = x
        return np.array([w, self.g / self.l * np.sin(th) - self.b * w
                         + u / (self.m * self.l ** 2)])

    def step(self, u) -> np.ndarray:
        """One control step with ``u`` held (RK4).

        Parameters
        ----------
        u : array_like, shape (1,)

        Returns
        -------
        ndarray
            The new state.
        """
        u = float(np.asarray(u, dtype=float).reshape(-1)[0])
        self.state = rk4_step(lambda x: self._f(x, u), self.state, self.dt)
        return self.state

    def reset(self, x0=None) -> np.ndarray:
        """Back to ``x0`` (or the initial state).

        Parameters
        ----------
        x0 : array_like, optional

        Returns
        -------
        ndarray
        """
        if x0 is not None:
            self.x0 = as_vector("x0", x0, 2).copy()
        self.state = self.x0.copy()
        return self.state

    def linearisation(self) -> LTIPlant:
        """The cloud's model: the linearisation at the upright equilibrium.

        Returns
        -------
        LTIPlant
        """
        A = [[0.0, 1.0], [self.g / self.l, -self.b]]
        B = [[0.0], [1.0 / (self.m * self.l ** 2)]]
        return LTIPlant(A, B, self.dt, self.x0)


def _cartpole() -> ZooPlant:
    M, mp, l, g = 1.0, 0.1, 0.5, 9.81  # cart, pole mass (kg), pole half-length (m)
    A = np.array([[0, 1, 0, 0], [0, 0, -mp * g / M, 0], [0, 0, 0, 1],
                  [0, 0, (M + mp) * g / (M * l), 0]], dtype=float)
    B = np.array([[0.0], [1.0 / M], [0.0], [-1.0 / (M * l)]])
    x0 = [0.2, 0.0, 0.1, 0.0]
    p = LTIPlant(A, B, DT, x0)
    return ZooPlant("cartpole", p, LTIPlant(A, B, DT, x0), np.diag([1.0, 1.0, 10.0, 1.0]),
                    np.eye(1), 10.0, 4.0,
                    "cart-pole about the upright pole, 4 states, 1 input, open-loop unstable")


def _pendulum() -> ZooPlant:
    p = InvertedPendulum()
    return ZooPlant("pendulum", p, p.linearisation(), np.eye(2), np.eye(1), 10.0, 4.0,
                    "inverted pendulum, full sin nonlinearity, Python plant; cloud: "
                    "its linearisation")


def _motor() -> ZooPlant:
    # angle' = speed; speed' = -speed + current; current' = -5 current + 5 u
    A = np.array([[0, 1, 0], [0, -1, 1], [0, 0, -5]], dtype=float)
    B = np.array([[0.0], [0.0], [5.0]])
    x0 = [1.0, 0.0, 0.0]
    return ZooPlant("motor", LTIPlant(A, B, DT, x0), LTIPlant(A, B, DT, x0), np.eye(3),
                    np.eye(1), 10.0, 4.0,
                    "DC motor positioning a load (angle integrates speed), 3 states, 1 input")


def _two_mass() -> ZooPlant:
    # m x'' + c x' + k x = u on two unit masses: wall -k- m1 -k- m2, c light
    k, c = 1.0, 0.04
    Kmat = np.array([[2 * k, -k], [-k, k]])
    Cmat = np.array([[2 * c, -c], [-c, c]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Kmat, -Cmat]])
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    x0 = [1.0, -0.5, 0.0, 0.0]
    return ZooPlant("two-mass", LTIPlant(A, B, DT, x0), LTIPlant(A, B, DT, x0), np.eye(4),
                    np.eye(2), 10.0, 4.0,
                    "two masses and springs, damping ratio ~0.02, 4 states, 2 inputs (MIMO)")


def _cw() -> ZooPlant:
    x0 = [70.0, 30.0, -5.0, -1.7, -0.9, 0.25]
    p = CWPlant(DT, x0)
    return ZooPlant("cw", p, CWPlant(DT, x0), 1e-6 * np.eye(6), np.eye(3), 360.0, 72.0,
                    "Clohessy-Wiltshire rendezvous (the seed's), 6 states, 3 inputs")


_BUILDERS = {"cartpole": _cartpole, "pendulum": _pendulum, "motor": _motor,
             "two-mass": _two_mass, "cw": _cw}


def names() -> list[str]:
    """The zoo's plant names.

    Returns
    -------
    list of str
    """
    return list(_BUILDERS)


def get(name: str) -> ZooPlant:
    """A fresh zoo entry by name.

    Parameters
    ----------
    name : str
        One of :func:`names`.

    Returns
    -------
    ZooPlant
    """
    if name not in _BUILDERS:
        raise NeuroedgeError(f"unknown zoo plant {name!r}; the zoo has {', '.join(_BUILDERS)}")
    return _BUILDERS[name]()


def zoo() -> list[ZooPlant]:
    """Every zoo entry, freshly built.

    Returns
    -------
    list of ZooPlant
    """
    return [b() for b in _BUILDERS.values()]
