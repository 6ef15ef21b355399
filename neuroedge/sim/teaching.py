"""Teaching designs: how the cloud gives the local rule enough to learn (beyond the seed).

* ``live``: the edge is taught on the live manoeuvre only (the seed's design).
* ``rehearsal``: before the manoeuvre the cloud streams (state, u) samples of episodes of its
  own closed loop from varied initial states; the edge interpolates them to its control step
  and learns from them faster than real time with the same local rule (eq. 10), with its own
  feedback gain (``k = 0`` by default: feedback amplifies spike-quantisation noise into the
  learning signal) and learning paused for a while after each jump between episodes. Every
  sample is a message on the link.
* ``probe``: small probing inputs are added to the plant's input while the edge is taught, so
  that the states visited excite the learning; the cloud then computes u from the plant's
  measured state (``simulation.cloud = "measured"``), since only then does its u react.
"""

from __future__ import annotations

import math
import time

import numpy as np

from neuroedge.config.specs import DESIGNS, TeachingParams
from neuroedge.errors import NeuroedgeError
from neuroedge.link.wire import Kind
from neuroedge.sim.records import allocate

__all__ = ["DESIGNS", "TeachingParams", "probe_signal", "rehearsal_initial_states",
           "rehearse", "teach_episodes"]


def rehearsal_initial_states(tp: TeachingParams, x0: np.ndarray,
                             rng: np.random.Generator) -> np.ndarray:
    """Initial states of the rehearsal episodes, uniform in ``[-range, range]``.

    Parameters
    ----------
    tp : TeachingParams
    x0 : ndarray
        The run's initial state (the range defaults to 1.2 ``|x0|``).
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (episodes, nx)
    """
    rng_ = np.asarray(tp.state_range if tp.state_range is not None else np.abs(x0) * 1.2)
    if rng_.size != x0.size:
        raise NeuroedgeError(
            f"teaching.state_range has {rng_.size} entries, the plant has {x0.size} states")
    return rng.uniform(-rng_, rng_, size=(tp.episodes, x0.size))


def rehearsal_table(cloud, tp: TeachingParams, x0: np.ndarray, seed: int):
    """The cloud's rehearsal table: episodes of its own closed loop on its model.

    Returns the sample times within an episode (S,) and the table (E, S, nx + m) of
    (state, u) samples the cloud serves over the link.

    Parameters
    ----------
    cloud : CloudService
    tp : TeachingParams
    x0 : ndarray
        The run's initial state.
    seed : int

    Returns
    -------
    ts : ndarray, shape (S,)
    table : ndarray, shape (E, S, nx + m)
    """
    rng = np.random.default_rng([seed, 11])
    x0s = rehearsal_initial_states(tp, x0, rng)
    ts, xs, us = cloud.episodes(x0s, tp.episode_duration, 1.0 / tp.sample_hz)
    return ts, np.concatenate([xs, us], axis=2)


def rehearsal_start_step(window_s: float | None, n_samples: int, dt: float) -> int:
    """First step (negative) of the rehearsal download: ``window_s`` before t = 0, by default
    three times the time the samples take at one per step, plus one second.

    Parameters
    ----------
    window_s : float or None
        ``link.rehearsal_window_s``.
    n_samples : int
        Samples to download.
    dt : float
        Control period (s).

    Returns
    -------
    int
    """
    if window_s is None:
        return -(3 * n_samples + int(round(1.0 / dt)))
    return -int(math.ceil(window_s / dt - 1e-9))


def teach_episodes(net, tp: TeachingParams, dt: float, n: int, nz: int, m: int,
                   episodes) -> None:
    """Teach ``net`` with its local rule from episodes already on its control grid.

    Each episode is flown open loop from its own samples (no plant): the basis sees ``z``,
    the error is against ``u``; the feedback gain is ``tp.rehearsal_k``, the learning rate
    ``tp.rehearsal_eta``, and learning is paused for ``tp.pause_after_jump`` s at the start
    of each episode (the jump from the previous one).

    Parameters
    ----------
    net : EdgeNetwork
    tp : TeachingParams
    dt : float
        Control period (s).
    n : int
        Steps per episode.
    nz, m : int
        Lengths of the basis input and of ``u``.
    episodes : iterable of (ndarray (n, nz), ndarray (n, m))
        ``(z, u)`` of each episode at every control step.
    """
    grid = np.arange(n) * dt
    rec = allocate(n, nz, m, net.params.N, net.params.nb, dt, np.zeros(nz))
    # the rehearsal keeps what the network learned, not its per-step records
    kv = {**rec.kernel_view(), "omega_row": np.zeros((0, net.params.nb)),
          "spikes": np.zeros((0, net.params.N), np.int16)}
    k_step = np.full(n, float(tp.rehearsal_k))
    taught = np.ones(n, np.uint8)
    taught[grid < tp.pause_after_jump] = 0
    dummy_A, dummy_B = np.zeros((nz, nz)), np.zeros((nz, m))
    for z, u in episodes:
        rec.x[:n] = z
        rec.x[n] = rec.x[n - 1]
        rec.u_teacher[:] = u
        net.run(0, n, lti=False, Ad=dummy_A, Bd=dummy_B, u_teacher=rec.u_teacher,
                taught=taught, k_step=k_step, rec=kv, eta=tp.rehearsal_eta)


def rehearse(net, link, tp: TeachingParams, ts: np.ndarray, nx: int, dt: float,
             start_step: int) -> dict:
    """Teach ``net`` from the rehearsal samples the edge downloads over ``link`` between
    ``start_step`` and t = 0 (the same clock as the manoeuvre, faults applied).

    Returns counters of the phase: spikes, samples delivered, learning sub-steps, wall time.

    Parameters
    ----------
    net : EdgeNetwork
    link : Link
    tp : TeachingParams
    ts : ndarray, shape (S,)
        Sample times within an episode (s).
    nx : int
        State dimension of a sample.
    dt : float
        Control period (s).
    start_step : int
        The (negative) step the download starts at.

    Returns
    -------
    dict
    """
    t_start = time.perf_counter()
    table, got = link.rehearsal(start_step, 0)
    xs, us = table[..., :nx], table[..., nx:]
    n = int(round(tp.episode_duration / dt))
    grid = np.arange(n) * dt
    m = us.shape[2]
    spikes0, learn0 = net.spike_count, net.learning_substeps

    def on_grid():
        for e in range(xs.shape[0]):
            ok = got[e]
            if ok.sum() < 2:
                continue  # nothing to interpolate between
            t_ok = ts[ok]
            # the edge interpolates the samples it received to its own control step
            yield (np.column_stack([np.interp(grid, t_ok, xs[e][ok, q]) for q in range(nx)]),
                   np.column_stack([np.interp(grid, t_ok, us[e][ok, j]) for j in range(m)]))

    teach_episodes(net, tp, dt, n, nx, m, on_grid())
    log = link.log.table()
    return {
        "rehearsal_episodes": int(xs.shape[0]),
        "rehearsal_messages": int(np.sum(log["kind"] == Kind.REHEARSAL)),
        "rehearsal_samples": int(got.size),
        "rehearsal_samples_delivered": int(got.sum()),
        "rehearsal_complete": bool(got.all()),
        "rehearsal_start_s": start_step * dt,
        "rehearsal_end_s": getattr(link, "rehearsal_end_step", 0) * dt,
        "rehearsal_spikes": net.spike_count - spikes0,
        "rehearsal_weight_updates": net.learning_substeps - learn0,
        "rehearsal_steps": int(xs.shape[0]) * n,
        "rehearsal_wall_s": time.perf_counter() - t_start,
    }


def probe_signal(tp: TeachingParams, n_steps: int, dt: float, u_ref: np.ndarray,
                 seed: int) -> np.ndarray:
    """A multisine probing input (n_steps, m) of amplitude ``probe_amplitude * max|u|``.

    Parameters
    ----------
    tp : TeachingParams
    n_steps : int
    dt : float
        Control period (s).
    u_ref : ndarray, shape (n_steps, m)
        The cloud's reference ``u``.
    seed : int
        Seed of the phases.

    Returns
    -------
    ndarray, shape (n_steps, m)
    """
    rng = np.random.default_rng([seed, 13])
    m = u_ref.shape[1]
    t = np.arange(n_steps) * dt
    amp = tp.probe_amplitude * np.max(np.abs(u_ref), axis=0)
    out = np.zeros((n_steps, m))
    for j in range(m):
        for f in tp.probe_freqs:
            out[:, j] += np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    out /= max(len(tp.probe_freqs), 1)
    return out * amp
