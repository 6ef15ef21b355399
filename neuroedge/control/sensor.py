r"""What the edge senses of the obstacles: obstacle-relative position and velocity.

The edge is never given an obstacle's motion model. A ranging sensor on the chaser (think of a
lidar or a stereo camera with a tracker) returns, at ``rate_hz``, for every keep-out sphere
whose centre lies within ``range_m`` of the chaser,

.. math::

    \tilde d = (p - c) + \epsilon_d, \qquad \tilde w = (\dot p - \dot c) + \epsilon_w,
    \qquad \epsilon_d \sim N(0, \sigma_d^2 I_3), \;\; \epsilon_w \sim N(0, \sigma_w^2 I_3),

the obstacle-relative position and velocity, plus the sphere's keep-out radius (the radius is
part of the mission's keep-out specification, not a measurement). Between two samples the edge
keeps a **track** of the obstacle: it converts the last measurement to an absolute estimate with
its own navigation state (``c_est = p - d~``, ``c_dot_est = p_dot - w~``) and extrapolates it at
constant velocity, its only assumption about the obstacle's motion (a static obstacle and a
constant-velocity one are then tracked exactly up to noise; a drifting one up to the neglected
acceleration over one sample period). A track is dropped at the first sample that no longer sees
its obstacle (out of range).

Default figures (documented, all scenario keys of ``[sensor]``): range 50 m, 10 Hz, position
noise 0.05 m and velocity noise 0.01 m/s (1 sigma, per axis), noise drawn from the run's seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from neuroedge._checks import Flag, Number, param, spec
from neuroedge.errors import NeuroedgeError


@spec("sensor")
class SensorParams:
    """The scenario's ``[sensor]`` table: the edge's obstacle sensor."""

    range_m: Number = param(
        50.0, "An obstacle is seen when its centre lies within this distance of the chaser "
        "(m).", gt=0)
    rate_hz: Number = param(
        10.0, "Samples per second; the sample period is rounded to a whole number of control "
        "steps (at least one).", gt=0)
    noise_pos_m: Number = param(
        0.05, "Standard deviation of each axis of the measured relative position (m).", ge=0)
    noise_vel_mps: Number = param(
        0.01, "Standard deviation of each axis of the measured relative velocity (m/s).", ge=0)
    features: Flag = param(
        False, "Learned avoidance: feed the network's state basis the obstacle-relative "
        "features of :func:`obstacle_features` beside the plant state, and (with the rehearsal "
        "design) rehearse episodes with random obstacles (:mod:`neuroedge.sim.avoidance`).")
    feature_length_m: Number = param(10.0, "``L`` of :func:`obstacle_features`.", gt=0)
    feature_vel_mps: Number = param(1.0, "``s_v`` of :func:`obstacle_features`.", gt=0)
    feature_gate: Flag = param(
        False, "Features only while the chaser closes on the obstacle (``d.w < 0``), zero "
        "otherwise (``gate`` of :func:`obstacle_features`).")

    def period_steps(self, dt: float) -> int:
        """Control steps between two samples (at least 1).

        Parameters
        ----------
        dt : float
            Control period (s).

        Returns
        -------
        int
        """
        return max(1, int(round(1.0 / (self.rate_hz * dt))))



@dataclass
class Track:
    """The edge's estimate of one obstacle, from its last measurement.

    Parameters
    ----------
    center : ndarray (3,)
        Estimated centre at ``t_meas`` (m).
    velocity : ndarray (3,)
        Estimated centre velocity (m/s), assumed constant.
    radius : float
        Keep-out radius (m).
    t_meas : float
        Time of the measurement (s).
    alpha1 : float or None
        The barrier rate the edge shield chose for this obstacle when it first saw it (kept
        while the obstacle stays tracked); None until then.
    """

    center: np.ndarray
    velocity: np.ndarray
    radius: float
    t_meas: float
    alpha1: float | None = None

    def relative(self, p: np.ndarray, pdot: np.ndarray, t: float):
        """Estimated relative position and velocity ``(d, w)`` of the chaser at ``t``.

        Parameters
        ----------
        p, pdot : ndarray (3,)
            The chaser's position and velocity now.
        t : float
            Time now (s).

        Returns
        -------
        tuple of ndarray (3,)
        """
        c = self.center + self.velocity * (t - self.t_meas)
        return p - c, pdot - self.velocity


class ObstacleSensor:
    """Samples the true obstacles as the edge's sensor would and keeps the edge's tracks.

    Parameters
    ----------
    params : SensorParams
    obstacles : sequence of SphereObstacle
        The true obstacles (their motion model stays here: the edge sees only ``tracks``).
    dt : float
        Control period (s).
    seed : int
        Seed of the measurement noise.

    Attributes
    ----------
    tracks : list of (Track or None)
        One slot per obstacle: the edge's current estimate, None when not seen.
    samples : int
        Sensor samples taken.
    detections : int
        Obstacle measurements returned (one per obstacle seen per sample).
    """

    def __init__(self, params: SensorParams, obstacles, dt: float, seed: int = 0):
        if not isinstance(params, SensorParams):
            raise NeuroedgeError(f"params must be SensorParams, got {type(params).__name__}")
        self.params = params
        self.obstacles = list(obstacles)
        self.dt = float(dt)
        self.period = params.period_steps(self.dt)
        self.rng = np.random.default_rng([int(seed), 17])
        self.tracks: list[Track | None] = [None] * len(self.obstacles)
        self.samples = 0
        self.detections = 0

    def update(self, n: int, x: np.ndarray) -> bool:
        """Take a sample if step ``n`` is a sample step; update the tracks.

        Parameters
        ----------
        n : int
            Control step.
        x : ndarray
            The chaser's state ``[p, p_dot, ...]`` at step ``n`` (its own navigation).

        Returns
        -------
        bool
            Whether a sample was taken.
        """
        if n % self.period:
            return False
        t = n * self.dt
        p, pdot = x[0:3], x[3:6]
        sd, sw = self.params.noise_pos_m, self.params.noise_vel_mps
        self.samples += 1
        for j, ob in enumerate(self.obstacles):
            s = ob.state(t)
            d = p - s[:3]
            if float(np.linalg.norm(d)) > self.params.range_m:
                self.tracks[j] = None
                continue
            w = pdot - s[3:]
            d_m = d + (self.rng.normal(0.0, sd, 3) if sd > 0 else 0.0)
            w_m = w + (self.rng.normal(0.0, sw, 3) if sw > 0 else 0.0)
            prev = self.tracks[j]
            self.tracks[j] = Track(p - d_m, pdot - w_m, float(ob.radius), t,
                                   None if prev is None else prev.alpha1)
            self.detections += 1
        return True

    def active_tracks(self) -> list[Track]:
        """The obstacles the edge currently sees.

        Returns
        -------
        list of Track
        """
        return [tr for tr in self.tracks if tr is not None]

    def features(self, x: np.ndarray, t: float, length_m: float, scale_vel: float,
                 out: np.ndarray) -> np.ndarray:
        """Obstacle-relative features for the network's state basis (learned avoidance).

        :func:`obstacle_features` of the nearest tracked obstacle (by clearance), all zero
        when nothing is tracked.

        Parameters
        ----------
        x : ndarray
            The chaser's state now.
        t : float
            Time now (s).
        length_m, scale_vel : float
            See :func:`obstacle_features`.
        out : ndarray (6,)
            Written in place and returned.

        Returns
        -------
        ndarray (6,)
        """
        out[:] = 0.0
        best = math.inf
        for tr in self.tracks:
            if tr is None:
                continue
            d, w = tr.relative(x[0:3], x[3:6], t)
            clear = float(np.linalg.norm(d)) - tr.radius
            if clear < best:
                best = clear
                out[:] = obstacle_features(d[None], w[None], tr.radius, length_m, scale_vel,
                                           gate=self.params.feature_gate)[0]
        return out


def obstacle_features(d: np.ndarray, w: np.ndarray, radius, length_m: float,
                      scale_vel: float, gate: bool = False) -> np.ndarray:
    r"""Obstacle-relative features of the learned-avoidance basis, shape (k, 6).

    .. math::

        \phi = [\hat d\, g, \; (w / s_v)\, g], \qquad \hat d = d / \|d\|, \qquad
        g = \exp(-\max(\|d\| - R, 0) / L)

    a proximity-weighted direction away from the obstacle and relative velocity: about zero
    far from it (so the network's nominal policy is untouched), of order one at the keep-out
    surface.

    Parameters
    ----------
    d, w : ndarray (k, 3)
        Relative position (m) and velocity (m/s) of the chaser with respect to the obstacle.
    radius : float or ndarray (k,)
        Keep-out radius ``R`` (m).
    length_m : float
        Decay length ``L`` (m), > 0.
    scale_vel : float
        Velocity scale ``s_v`` (m/s), > 0.
    gate : bool, optional
        Multiply ``g`` by 1 while closing (``d.w < 0``) and 0 otherwise, so that the features
        are off once the obstacle is behind or at rest beside the chaser.

    Returns
    -------
    ndarray (k, 6)
    """
    d = np.atleast_2d(d)
    w = np.atleast_2d(w)
    dist = np.linalg.norm(d, axis=1)
    g = np.exp(-np.maximum(dist - radius, 0.0) / length_m)
    if gate:
        g = g * (np.sum(d * w, axis=1) < 0)
    out = np.empty((d.shape[0], 6))
    safe = np.where(dist > 0, dist, 1.0)
    out[:, :3] = d * (g / safe)[:, None]
    out[:, 3:] = w * (g / scale_vel)[:, None]
    return out
