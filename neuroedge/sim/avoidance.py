"""Learned avoidance: obstacle features in the network's basis, obstacles in rehearsal.

With ``sensor.features = true`` the network's state basis sees, beside the chaser's state
``x / x_s``, the obstacle-relative features of
:func:`~neuroedge.control.sensor.obstacle_features` (a proximity-weighted direction away from
the nearest sensed obstacle and the relative velocity; zero when nothing is sensed). Nothing
else changes in the network or its local rule: the basis input is a longer vector.

Rehearsal then includes obstacles, so that the network can learn the cloud's avoiding policy
rather than one geometry: each episode (initial state as in :mod:`neuroedge.sim.
teaching`) gets one random sphere placed on that episode's own nominal LQR path, at a time
``tau`` uniform in [5, 40] s, radius uniform in [2, 6] m, its centre offset from the path point
by up to half the radius per axis, static in half of the episodes and otherwise moving at a
velocity uniform in [-0.2, 0.2]^3 m/s (placed so that it passes the path point at ``tau``).
The cloud flies each episode with its own CBF-QP filter (the scenario's ``alpha1``,
``alpha2``, ``margin``) around that sphere, and streams at ``sample_hz`` the state, the
obstacle-relative position and velocity, and ``u``: one message carries 6 + 6 + 3 numbers.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from neuroedge.control.cbf import CBFSafetyFilter
from neuroedge.control.obstacles import SphereObstacle
from neuroedge.control.sensor import obstacle_features
from neuroedge.errors import NeuroedgeError
from neuroedge.sim.teaching import rehearsal_initial_states, teach_episodes

N_FEATURES = 6


def augmented_params(params, n_states: int):
    """Network parameters for the augmented basis input (``x`` then the 6 features).

    The features are already of order one: their entries of ``state_scale`` are 1.

    Parameters
    ----------
    params : NetworkParams
    n_states : int
        The plant's state dimension.

    Returns
    -------
    NetworkParams
    """
    xs = params.state_scale if params.state_scale is not None else (1.0,) * n_states
    if len(xs) == n_states:
        xs = tuple(xs) + (1.0,) * N_FEATURES
    return dataclasses.replace(params, state_scale=xs)


def random_obstacle(rng: np.random.Generator, path: np.ndarray, dt: float) -> SphereObstacle:
    """One rehearsal obstacle on ``path`` (the episode's nominal positions, (n+1, >= 3)).

    Parameters
    ----------
    rng : numpy.random.Generator
    path : ndarray (n+1, nx)
        Nominal states of the episode.
    dt : float
        Control period (s).

    Returns
    -------
    SphereObstacle
    """
    tau = rng.uniform(5.0, 40.0)
    k = min(int(round(tau / dt)), path.shape[0] - 1)
    radius = rng.uniform(2.0, 6.0)
    off = rng.uniform(-0.5, 0.5, 3) * radius
    v = rng.uniform(-0.2, 0.2, 3) if rng.random() < 0.5 else np.zeros(3)
    return SphereObstacle(path[k, :3] + off - v * tau, radius, velocity=v)


def rehearse_with_obstacles(net, link, cloud, tp, x0: np.ndarray, seed: int, model,
                            length_m: float, vel_mps: float, gate: bool = False) -> dict:
    """Teach ``net`` (augmented basis) from rehearsal episodes with random obstacles.

    Parameters
    ----------
    net : EdgeNetwork
        Built with ``n_states = nx + 6``.
    link : Link
        Every sample is a rehearsal message.
    cloud : CloudService
        Its policy must be a :class:`~neuroedge.control.cbf.CBFSafetyFilter` (its nominal and
        rates are reused around each episode's obstacle).
    tp : TeachingParams
    x0 : ndarray
        The live initial state (sets the default box of initial states).
    seed : int
    model : LTIPlant
        The cloud's model (``A``, ``B``) for the episode filters.
    length_m, vel_mps : float
        Feature scales (:func:`~neuroedge.control.sensor.obstacle_features`).
    gate : bool, optional
        Features only while closing (``sensor.feature_gate``).

    Returns
    -------
    dict
        Counters of the phase (as :func:`~neuroedge.sim.teaching.rehearse`).
    """
    pol = cloud.policy
    if not isinstance(pol, CBFSafetyFilter):
        raise NeuroedgeError("sensor.features with rehearsal needs the cloud's CBF controller "
                             "(controller.kind = 'cbf')")
    t_start = time.perf_counter()
    dt = cloud.dt
    rng = np.random.default_rng([seed, 11])
    orng = np.random.default_rng([seed, 19])
    x0s = rehearsal_initial_states(tp, x0, rng)
    n = int(round(tp.episode_duration / dt))
    every = max(int(round(1.0 / (tp.sample_hz * dt))), 1)
    idx = np.arange(0, n + 1, every)
    ts = idx * dt
    grid = np.arange(n) * dt
    nx, m = x0.size, cloud.Bd.shape[1]
    spikes0, learn0 = net.spike_count, net.learning_substeps
    Ad, Bd = cloud.Ad, cloud.Bd
    # one sphere per episode: the exact one-sphere solution, compiled (control.cbf, Solvers)
    solver = "closed-form"
    delivered = 0

    def cloud_with(obstacles):  # the scenario's cloud filter around other obstacles
        return CBFSafetyFilter(pol.nominal, obstacles, model.A, model.B, dt, pol.alpha1,
                               pol.alpha2, u_max=pol.u_max, solver=solver, margin=pol.margin)

    def on_grid():
        nonlocal delivered
        for e in range(x0s.shape[0]):
            # the episode's nominal path, then its obstacle, then the avoiding cloud's episode
            xn, _ = cloud_with([]).rollout(x0s[e], Ad, Bd, n)
            ob = random_obstacle(orng, xn, dt)
            x, u = cloud_with([ob]).rollout(x0s[e], Ad, Bd, n)
            obs_state = np.array([ob.state(t) for t in ts])
            d = x[idx, :3] - obs_state[:, :3]
            w = x[idx, 3:6] - obs_state[:, 3:]
            us = np.vstack([u, u[-1:]])[idx]
            ok = link.rehearsal_samples(ts, np.hstack([x[idx], d, w]), us)
            delivered += int(ok.sum())
            if ok.sum() < 2:
                continue
            t_ok = ts[ok]

            def interp(a, k, t_ok=t_ok, ok=ok):
                return np.column_stack([np.interp(grid, t_ok, a[ok, q]) for q in range(k)])

            feats = obstacle_features(interp(d, 3), interp(w, 3), ob.radius, length_m,
                                      vel_mps, gate=gate)
            yield np.hstack([interp(x[idx], nx), feats]), interp(us, m)

    teach_episodes(net, tp, dt, n, nx + N_FEATURES, m, on_grid())
    return {
        "rehearsal_episodes": int(x0s.shape[0]),
        "rehearsal_messages": int(x0s.shape[0] * ts.size),
        "rehearsal_samples_delivered": delivered,
        "rehearsal_spikes": net.spike_count - spikes0,
        "rehearsal_weight_updates": net.learning_substeps - learn0,
        "rehearsal_steps": int(x0s.shape[0]) * n,
        "rehearsal_wall_s": time.perf_counter() - t_start,
        "rehearsal_obstacles": int(x0s.shape[0]),
    }
