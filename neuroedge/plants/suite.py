"""The plant suite: the plant classes control engineers bring, and the conditions they bring
them in (beyond the seed).

Plants (:func:`plant`), each a :class:`~neuroedge.plants.zoo.ZooPlant` whose cloud model is the
nominal linearisation at the origin, built with a ``scale`` that multiplies its physical
parameters in the *true* plant only (the model mismatch condition):

* ``quadrotor``: a quadrotor linearised at hover, 12 states ``[x, y, z, phi, theta, psi, vx,
  vy, vz, p, q, r]``, 4 inputs (thrust deviation, three torques); mass 0.5 kg, inertias
  4.86e-3, 4.86e-3, 8.8e-3 kg m^2 (scaled: mass and inertias); LQR ``Q = I12``,
  ``R = diag(1, 100, 100, 100)``.
* ``cartpole``: the zoo's cart-pole (scaled: cart and pole masses).

Every other entry's LQR weights are ``Q = I``, ``R = I`` (the cart-pole's the zoo's).
* ``flexible``: two lightly damped modes, ``zeta = 0.01`` at 1 and 3 rad/s, one force input
  acting on both (scaled: the modal stiffnesses).
* ``maglev``: a magnetic levitation plant with its full ``1 / y^2`` force law, gap in mm,
  current deviation in A, equilibrium gap 20 mm at 1 A (open-loop pole +31 /s; scaled: the
  ball's mass); LQR ``Q = diag(1, 1e-3)``, ``R = 1e4``.
* ``ball-beam``: ball and beam with the full nonlinearity ``r'' = (5/7)(r theta'^2 - g sin
  theta)``, a torque on the beam (inertia 0.02 kg m^2; the ball's reaction on the beam is
  neglected; scaled: the beam's inertia), from r = 0.25 m.
* ``vanderpol``: Van der Pol with ``mu = 1`` from (1.5, 0), an input on the acceleration
  (scaled: ``mu``).

Conditions are applied by :class:`ConditionedPlant`, a plant-protocol wrapper: sensor noise on
the measured state, an input delay, an actuator gain that changes mid-run, a constant input
disturbance.
"""

from __future__ import annotations

import copy
from collections import deque

import numpy as np

from neuroedge.errors import NeuroedgeError
from neuroedge.plants.base import rk4_step
from neuroedge.plants.lti import LTIPlant, as_vector
from neuroedge.plants.zoo import DT, ZooPlant

G = 9.81


class ODEPlant:
    """A nonlinear plant ``dx/dt = f(x, u)`` stepped by RK4 over the control step with ``u``
    held (plant protocol, stepped from Python).

    Parameters
    ----------
    f : callable
        ``f(x, u, p) -> dx/dt`` with ``p`` the parameter dict.
    params : dict
    n_states, n_inputs : int
    dt : float
    x0 : array_like
    """

    def __init__(self, f, params: dict, n_states: int, n_inputs: int, dt: float, x0):
        self.f, self.params = f, dict(params)
        self.n_states, self.n_inputs, self.dt = int(n_states), int(n_inputs), float(dt)
        self.x0 = as_vector("x0", x0, self.n_states).copy()
        self.reset()

    def step(self, u) -> np.ndarray:
        """One control step with ``u`` held (RK4).

        Parameters
        ----------
        u : array_like (n_inputs,)

        Returns
        -------
        ndarray
            The new state.
        """
        u = np.asarray(u, dtype=float).reshape(self.n_inputs)
        f, p = self.f, self.params
        self.state = rk4_step(lambda x: f(x, u, p), self.state, self.dt)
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
            self.x0 = as_vector("x0", x0, self.n_states).copy()
        self.state = self.x0.copy()
        return self.state


def _maglev_f(x, u, p):
    y = p["y0"] + x[0]
    i = p["i0"] + u[0]
    return np.array([x[1], p["g"] - p["c"] / p["mass_scale"] * (i / y) ** 2])


def _ball_beam_f(x, u, p):
    r, rd, th, thd = x
    return np.array([rd, 5.0 / 7.0 * (r * thd ** 2 - p["g"] * np.sin(th)), thd, u[0] / p["J"]])


def _vdp_f(x, u, p):
    return np.array([x[1], p["mu"] * (1.0 - x[0] ** 2) * x[1] - x[0] + u[0]])


def _lti_entry(name, A, B, A_model, B_model, x0, Q, R, duration, handover, desc):
    return ZooPlant(name, LTIPlant(A, B, DT, x0), LTIPlant(A_model, B_model, DT, x0), Q, R,
                    duration, handover, desc)


def _quadrotor_AB(scale):
    m, Ix, Iy, Iz = 0.5 * scale, 4.86e-3 * scale, 4.86e-3 * scale, 8.8e-3 * scale
    A = np.zeros((12, 12))
    A[0:6, 6:12] = np.eye(6)  # positions and angles integrate their rates
    A[6, 4] = G  # vx' = g theta
    A[7, 3] = -G  # vy' = -g phi
    B = np.zeros((12, 4))
    B[8, 0], B[9, 1], B[10, 2], B[11, 3] = 1 / m, 1 / Ix, 1 / Iy, 1 / Iz
    return A, B


def _quadrotor(scale):
    A, B = _quadrotor_AB(scale)
    Am, Bm = _quadrotor_AB(1.0)
    x0 = np.zeros(12)
    x0[0:3] = [0.5, -0.3, 0.2]
    # torques weighed 100 x the thrust: the continuous LQR with R = I4 is too fast for the
    # 10 ms step (the sampled loop is unstable); this one's fastest pole is 21 rad/s
    return _lti_entry("quadrotor", A, B, Am, Bm, x0, np.eye(12), np.diag([1.0, 100, 100, 100]),
                      10.0, 4.0,
                      "quadrotor at hover, 12 states, 4 inputs")


def _cartpole_AB(scale):
    M, mp, l = 1.0 * scale, 0.1 * scale, 0.5
    A = np.array([[0, 1, 0, 0], [0, 0, -mp * G / M, 0], [0, 0, 0, 1],
                  [0, 0, (M + mp) * G / (M * l), 0]], dtype=float)
    B = np.array([[0.0], [1.0 / M], [0.0], [-1.0 / (M * l)]])
    return A, B


def _cartpole(scale):
    A, B = _cartpole_AB(scale)
    Am, Bm = _cartpole_AB(1.0)
    return _lti_entry("cartpole", A, B, Am, Bm, [0.2, 0.0, 0.1, 0.0],
                      np.diag([1.0, 1.0, 10.0, 1.0]), np.eye(1), 10.0, 4.0,
                      "cart-pole about the upright pole, 4 states, 1 input")


def _flexible_AB(scale):
    w, z, b = np.array([1.0, 3.0]), 0.01, np.array([1.0, 1.0])
    K = np.diag(scale * w ** 2)
    C = np.diag(2 * z * w * np.sqrt(scale))  # the same damping ratio on the shifted modes
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-K, -C]])
    B = np.concatenate([np.zeros(2), b]).reshape(4, 1)
    return A, B


def _flexible(scale):
    A, B = _flexible_AB(scale)
    Am, Bm = _flexible_AB(1.0)
    return _lti_entry("flexible", A, B, Am, Bm, [1.0, 0.5, 0.0, 0.0], np.eye(4), np.eye(1),
                      20.0, 8.0, "two modes at 1 and 3 rad/s, zeta = 0.01, one force input")


def _maglev(scale):
    g_mm, y0, i0 = G * 1000.0, 20.0, 1.0
    p = {"g": g_mm, "y0": y0, "i0": i0, "c": g_mm * y0 ** 2 / i0 ** 2, "mass_scale": scale}
    plant = ODEPlant(_maglev_f, p, 2, 1, DT, [1.0, 0.0])
    A = [[0.0, 1.0], [2 * g_mm / y0, 0.0]]
    B = [[0.0], [-2 * g_mm / i0]]
    # Q = diag(1, 1e-3), R = 1e4: closed-loop poles near -31.6 rad/s (Q = I, R = 1 puts one at
    # -2e4 rad/s, far beyond the 10 ms step)
    return ZooPlant("maglev", plant, LTIPlant(A, B, DT, [1.0, 0.0]), np.diag([1.0, 1e-3]),
                    1e4 * np.eye(1), 10.0, 4.0, "magnetic levitation, 1/y^2 force law, gap "
                    "(mm) and current (A), open-loop pole +31 /s")


def _ball_beam(scale):
    J = 0.02
    plant = ODEPlant(_ball_beam_f, {"g": G, "J": J * scale}, 4, 1, DT, [0.25, 0, 0, 0])
    A = [[0, 1, 0, 0], [0, 0, -5.0 / 7.0 * G, 0], [0, 0, 0, 1], [0, 0, 0, 0]]
    B = [[0.0], [0.0], [0.0], [1.0 / J]]
    return ZooPlant("ball-beam", plant, LTIPlant(A, B, DT, [0.25, 0, 0, 0]), np.eye(4),
                    np.eye(1), 10.0, 4.0, "ball and beam, full nonlinearity, torque on the beam")


def _vanderpol(scale):
    mu = 1.0
    plant = ODEPlant(_vdp_f, {"mu": mu * scale}, 2, 1, DT, [1.5, 0.0])
    A = [[0.0, 1.0], [-1.0, mu]]
    B = [[0.0], [1.0]]
    return ZooPlant("vanderpol", plant, LTIPlant(A, B, DT, [1.5, 0.0]), np.eye(2), np.eye(1),
                    10.0, 4.0, "Van der Pol, mu = 1, from (1.5, 0)")


_BUILDERS = {"quadrotor": _quadrotor, "cartpole": _cartpole, "flexible": _flexible,
             "maglev": _maglev, "ball-beam": _ball_beam, "vanderpol": _vanderpol}


def names() -> list[str]:
    """The suite's plant names.

    Returns
    -------
    list of str
    """
    return list(_BUILDERS)


def plant(name: str, scale: float = 1.0) -> ZooPlant:
    """A fresh suite entry.

    Parameters
    ----------
    name : str
        One of :func:`names`.
    scale : float
        Factor on the true plant's physical parameters (module docstring); the cloud's model
        is always the nominal one.

    Returns
    -------
    ZooPlant
    """
    if name not in _BUILDERS:
        raise NeuroedgeError(f"unknown suite plant {name!r}; the suite has "
                             f"{', '.join(_BUILDERS)}")
    if not (np.isfinite(scale) and scale > 0):
        raise NeuroedgeError(f"scale must be a positive number, got {scale!r}")
    return _BUILDERS[name](float(scale))


class ConditionedPlant:
    """A plant under a condition (plant protocol, stepped from Python).

    The measured ``state`` is the true state plus Gaussian noise of std ``noise_std`` (per
    state, fresh at each step; the initial state is measured exactly); the input applied is
    ``u`` delayed by ``delay_steps`` control steps (zeros before), times ``gain_after`` from
    step ``change_at`` on, plus ``disturbance``.

    Parameters
    ----------
    inner : Plant
    noise_std : array_like, optional
    delay_steps : int
    change_at : int, optional
    gain_after : float
    disturbance : array_like, optional
    seed : int
        Seed of the noise (a copy of the plant draws the same noise).
    """

    def __init__(self, inner, noise_std=None, delay_steps: int = 0, change_at=None,
                 gain_after: float = 1.0, disturbance=None, seed: int = 0):
        self.inner = copy.deepcopy(inner)
        self.n_states, self.n_inputs, self.dt = inner.n_states, inner.n_inputs, inner.dt
        self.noise_std = None if noise_std is None else np.asarray(noise_std, dtype=float)
        self.delay_steps = int(delay_steps)
        self.change_at, self.gain_after = change_at, float(gain_after)
        self.disturbance = (np.zeros(self.n_inputs) if disturbance is None
                            else np.asarray(disturbance, dtype=float).reshape(self.n_inputs))
        self.seed = int(seed)
        self.reset(np.asarray(inner.state, dtype=float))

    def _measure(self) -> np.ndarray:
        x = np.asarray(self.inner.state, dtype=float)
        if self.noise_std is not None:
            x = x + self.noise_std * self._rng.standard_normal(self.n_states)
        return x

    def step(self, u) -> np.ndarray:
        """One control step under the condition.

        Parameters
        ----------
        u : array_like (n_inputs,)

        Returns
        -------
        ndarray
            The measured state.
        """
        u = np.asarray(u, dtype=float).reshape(self.n_inputs)
        self._queue.append(u.copy())
        applied = self._queue.popleft()
        if self.change_at is not None and self._k >= self.change_at:
            applied = applied * self.gain_after
        self.inner.step(applied + self.disturbance)
        self._k += 1
        self.state = self._measure()
        return self.state

    def reset(self, x0=None) -> np.ndarray:
        """Back to ``x0`` (or the inner plant's initial state): the delay line emptied, the
        noise and the step counter restarted.

        Parameters
        ----------
        x0 : array_like, optional

        Returns
        -------
        ndarray
        """
        self.inner.reset(x0)
        self._rng = np.random.default_rng(self.seed)
        self._queue = deque(np.zeros(self.n_inputs) for _ in range(self.delay_steps))
        self._k = 0
        self.state = np.asarray(self.inner.state, dtype=float).copy()
        return self.state
