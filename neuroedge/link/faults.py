"""Faults on the link: the one fault model every transport applies.

:class:`LinkFaults` declares the faults (the fault keys of the scenario's ``[link]`` table):

* random loss (``loss``), and burst loss: a Gilbert-Elliott channel whose bad state (a fade)
  has the mean length ``burst_length`` (control steps) and the stationary share
  ``burst_fraction`` of the time; a message sent in it is lost with ``burst_loss``, one sent
  outside with ``loss``;
* latency (``latency_steps``, cloud -> edge) and outage windows (``outages``);
* duplication (``duplicate``: a delivered message arrives twice, the copy right after it);
* reordering (``reorder``: a delivered message is held back ``reorder_steps`` steps, so the
  ones sent after it overtake it).

:class:`FaultProcess` applies them to one direction of a link, with its own random stream:
:meth:`FaultProcess.datagram` decides the fate of one datagram, :meth:`FaultProcess.block`
the fates of many at once (the in-process express path); the two draw the same numbers in
the same order and decide the same (``tests/test_faults.py``, ``tests/test_express.py``).
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import BeforeValidator

from neuroedge._checks import Integer, Number, param, spec
from neuroedge.errors import NeuroedgeError


def _windows(v):
    """``outages``: a list of ``[t0, t1]`` pairs of finite times with ``0 <= t0 <= t1``."""
    if isinstance(v, str | bytes | dict) or not hasattr(v, "__iter__"):
        raise ValueError("must be a list of [t0, t1] pairs")
    out = []
    for w in v:
        ts = tuple(w) if isinstance(w, list | tuple) else ()
        if (len(ts) != 2 or any(isinstance(t, bool) or not isinstance(t, int | float)
                                for t in ts)
                or not all(math.isfinite(t) for t in ts) or ts[1] < ts[0] or ts[0] < 0):
            raise ValueError(f"entries must be [t0, t1] with 0 <= t0 <= t1 (s), not {w!r}")
        out.append((float(ts[0]), float(ts[1])))
    return tuple(out)


@spec("link")
class LinkFaults:
    """Fault model of a link (the fault keys of the scenario's ``[link]`` table)."""

    loss: Number = param(0.0, "Probability that any one message is lost, in [0, 1) (outside a "
                         "burst when ``link.burst_fraction`` > 0).", ge=0, lt=1)
    latency_steps: Integer = param(
        0, "One-way delay of the cloud's ``u`` in control steps (the edge is taught with a "
        "stale u).", ge=0)
    outages: Annotated[tuple[tuple[float, float], ...], BeforeValidator(_windows)] = param(
        (), "Windows ``[t0, t1]`` (s) in which every message is lost, both ways.")
    burst_fraction: Number = param(
        0.0, "Burst loss (a Gilbert-Elliott channel per direction): the share of the time "
        "the channel spends in its bad state, in [0, 1) (0: no bursts).", ge=0, lt=1)
    burst_length: Number = param(
        10.0, "Mean length of a burst (the bad state) in control steps; at least "
        "1 / (1 - ``link.burst_fraction``).", ge=1)
    burst_loss: Number = param(
        1.0, "Probability that a message sent in a burst is lost.", ge=0, le=1)
    duplicate: Number = param(
        0.0, "Probability that a delivered message arrives twice (the copy right after it; "
        "the receiver rejects it as a replay).", ge=0, lt=1)
    reorder: Number = param(
        0.0, "Probability that a delivered message is held back ``link.reorder_steps`` steps "
        "(the messages sent after it overtake it).", ge=0, lt=1)
    reorder_steps: Integer = param(3, "How long a reordered message is held back (steps).",
                                   ge=1)
    seed: Integer | None = param(
        None, "Seed of the fault processes' random streams (None: ``network.seed``).", ge=0)

    def __post_init__(self):
        f, L = self.burst_fraction, self.burst_length
        if f > 0 and L * (1.0 - f) < 1.0 - 1e-12:
            raise NeuroedgeError(
                f"link.burst_length ({L:g} steps) must be at least 1 / (1 - "
                f"link.burst_fraction) = {1.0 / (1.0 - f):.4g} steps: shorter bursts that "
                "frequent are not a burst channel")

    @property
    def bursty(self) -> bool:
        """Whether the Gilbert-Elliott channel is on."""
        return self.burst_fraction > 0

    def stationary_loss(self) -> float:
        """The long-run share of messages lost outside outages (sent one per step or not).

        Returns
        -------
        float
        """
        f = self.burst_fraction
        return (1.0 - f) * self.loss + f * self.burst_loss if f > 0 else self.loss

    def transitions(self) -> tuple[float, float]:
        """The Gilbert-Elliott chain's per-step probabilities ``p`` (good -> bad) and ``r``
        (bad -> good): ``r = 1 / burst_length``, ``p = r f / (1 - f)``.

        Returns
        -------
        tuple of float
        """
        r = 1.0 / self.burst_length
        f = self.burst_fraction
        return r * f / (1.0 - f), r

    def seed_for(self, network_seed: int) -> int:
        """The seed of the fault processes: ``link.seed``, else ``network_seed``.

        Parameters
        ----------
        network_seed : int

        Returns
        -------
        int
        """
        return int(network_seed) if self.seed is None else int(self.seed)

    def in_outage(self, t: np.ndarray) -> np.ndarray:
        """Which times ``t`` fall in an outage window.

        Parameters
        ----------
        t : array_like
            Times (s).

        Returns
        -------
        ndarray of bool
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros(t.shape, dtype=bool)
        for t0, t1 in self.outages:
            out |= (t0 <= t) & (t < t1)
        return out


class FaultProcess:
    """The faults of one direction of a link: its random stream and its burst state.

    Each datagram draws, in this order and only for the faults that are on: the burst
    state (one number), the loss (one; on with ``loss`` > 0 or bursts), the duplication
    (one), the reordering (one). The burst state evolves per control step: the state at a
    datagram sent ``k`` steps after the channel's previous one is drawn from the chain's
    ``k``-step transition, ``P(bad | bad) = f + (1 - f) l^k``, ``P(bad | good) =
    f (1 - l^k)`` with ``l = 1 - p - r`` (:meth:`LinkFaults.transitions`); the first
    datagram's state is drawn from the stationary law (bad with ``f``). A datagram is also
    lost if it is sent, or would arrive, in an outage.

    Parameters
    ----------
    faults : LinkFaults
    rng : numpy.random.Generator
        This direction's stream.
    delay : int
        The direction's delay in steps (outages are checked at the arrival too).
    dt : float
    """

    def __init__(self, faults: LinkFaults, rng: np.random.Generator, delay: int, dt: float):
        self.faults, self.rng, self.delay, self.dt = faults, rng, int(delay), float(dt)
        self.loss = float(faults.loss)
        self.outages = faults.outages
        self.bursty = faults.bursty
        self.duplicate, self.reorder = float(faults.duplicate), float(faults.reorder)
        self.hold = int(faults.reorder_steps)
        self.width = (int(self.bursty) + int(self.loss > 0 or self.bursty)
                      + int(self.duplicate > 0) + int(self.reorder > 0))
        #: every datagram delivered once, in order (no copies, no hold-backs)
        self.in_order = self.duplicate == 0 and self.reorder == 0
        #: only random loss and outages: the per-datagram path needs no arrays
        self.plain = self.in_order and not self.bursty
        p, r = faults.transitions()
        self._f, self._lam = float(faults.burst_fraction), 1.0 - p - r
        self.bad = False  # the burst state at the last datagram
        self.last: int | None = None  # the step of the last datagram (None: none yet)

    def _in_outage(self, t: float) -> bool:
        return any(t0 <= t < t1 for t0, t1 in self.outages)

    def datagram(self, step: int) -> tuple[bool, int, bool]:
        """The fate of one datagram sent at ``step`` (its draws taken from the stream).

        Parameters
        ----------
        step : int

        Returns
        -------
        lost : bool
        extra : int
            Steps it is held back beyond the direction's delay (reordering).
        twice : bool
            Whether it arrives twice.
        """
        if not self.plain:
            lost, extra, twice = self.block(np.array([step], dtype=np.int64))
            return bool(lost[0]), int(extra[0]), bool(twice[0])
        lost = self.loss > 0 and self.rng.random() < self.loss
        if self.outages and not lost:
            lost = self._in_outage(step * self.dt) or (
                self.delay > 0 and self._in_outage((step + self.delay) * self.dt))
        return lost, 0, False

    def block(self, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The fates of datagrams sent at ``steps`` (ascending), in turn, as
        :meth:`datagram` decides them one by one (the stream and the burst state advanced).

        Parameters
        ----------
        steps : ndarray of int

        Returns
        -------
        lost : ndarray of bool
        extra : ndarray of int
        twice : ndarray of bool
        """
        steps = np.asarray(steps, dtype=np.int64)
        n = steps.size
        lost = np.zeros(n, dtype=bool)
        extra = np.zeros(n, dtype=np.int64)
        twice = np.zeros(n, dtype=bool)
        if n == 0:
            return lost, extra, twice
        u = self.rng.random((n, self.width)) if self.width else None
        col = 0
        if self.bursty:
            bad = self._chain(steps, u[:, 0])
            lost = u[:, 1] < np.where(bad, self.faults.burst_loss, self.loss)
            col = 2
        elif self.loss > 0:
            lost = u[:, 0] < self.loss
            col = 1
        if self.duplicate > 0:
            twice = u[:, col] < self.duplicate
            col += 1
        if self.reorder > 0:
            extra = np.where(u[:, col] < self.reorder, self.hold, 0)
        if self.outages:
            out = self.faults.in_outage(steps * self.dt)
            late = self.delay + extra
            if np.any(late > 0):
                out |= (late > 0) & self.faults.in_outage((steps + late) * self.dt)
            lost |= out
        return lost, extra, twice

    def _chain(self, steps: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The burst state at each datagram (see the class docstring), from the uniforms
        ``u``; the state is left at the last one."""
        f = self._f
        prev = np.empty(steps.size, dtype=np.int64)
        prev[1:] = steps[:-1]
        prev[0] = steps[0] if self.last is None else self.last
        lk = np.power(self._lam, (steps - prev).astype(float))
        q_bad = f + (1.0 - f) * lk  # P(bad | bad)
        q_good = f * (1.0 - lk)  # P(bad | good)
        if self.last is None:
            q_bad[0] = q_good[0] = f
        # l >= 0, so q_good <= q_bad: below both, bad; above both, good; else as before
        forced = np.where(u < q_good, 1, np.where(u >= q_bad, 0, -1))
        at = np.maximum.accumulate(np.where(forced >= 0, np.arange(steps.size), -1))
        bad = np.where(at >= 0, forced[np.maximum(at, 0)], int(self.bad)).astype(bool)
        self.bad, self.last = bool(bad[-1]), int(steps[-1])
        return bad

    def mark(self):
        """The process's state (its stream and burst state), for :meth:`reset`.

        Returns
        -------
        tuple
        """
        return self.rng.bit_generator.state, self.bad, self.last

    def reset(self, mark) -> None:
        """Put the process back to a :meth:`mark`.

        Parameters
        ----------
        mark : tuple
        """
        self.rng.bit_generator.state, self.bad, self.last = mark
