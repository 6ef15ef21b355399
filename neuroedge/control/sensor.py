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
from dataclasses import asdict, dataclass, fields

import numpy as np

from neuroedge.errors import NeuroedgeError


@dataclass(frozen=True)
class SensorParams:
    """The scenario's ``[sensor]`` table: the edge's obstacle sensor.

    Parameters
    ----------
    range_m : float
        An obstacle is seen when its centre lies within this distance of the chaser (m), > 0.
    rate_hz : float
        Samples per second, > 0; the sample period is rounded to a whole number of control
        steps (at least one).
    noise_pos_m : float
        Standard deviation of each axis of the measured relative position (m), >= 0.
    noise_vel_mps : float
        Standard deviation of each axis of the measured relative velocity (m/s), >= 0.
    """

    range_m: float = 50.0
    rate_hz: float = 10.0
    noise_pos_m: float = 0.05
    noise_vel_mps: float = 0.01

    def __post_init__(self):
        for name in ("range_m", "rate_hz"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and not isinstance(v, bool)
                    and math.isfinite(v) and v > 0):
                raise NeuroedgeError(f"sensor.{name} must be a number > 0, got {v!r}")
        for name in ("noise_pos_m", "noise_vel_mps"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and not isinstance(v, bool)
                    and math.isfinite(v) and v >= 0):
                raise NeuroedgeError(f"sensor.{name} must be a number >= 0, got {v!r}")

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

    @classmethod
    def field_names(cls) -> set[str]:
        """Names of the ``[sensor]`` keys."""
        return {f.name for f in fields(cls)}

    def to_dict(self) -> dict:
        """The parameters as a plain dictionary."""
        return asdict(self)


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

    def features(self, x: np.ndarray, t: float, scale_pos: float, scale_vel: float,
                 out: np.ndarray) -> np.ndarray:
        """Obstacle-relative features for the network's state basis (learned avoidance).

        For the nearest tracked obstacle: ``[d / scale_pos, w / scale_vel]`` (6 numbers), all
        zero when nothing is tracked.

        Parameters
        ----------
        x : ndarray
            The chaser's state now.
        t : float
            Time now (s).
        scale_pos, scale_vel : float
            Scales of the relative position (m) and velocity (m/s).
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
            dist = float(d @ d)
            if dist < best:
                best = dist
                out[:3] = d / scale_pos
                out[3:] = w / scale_vel
        return out
