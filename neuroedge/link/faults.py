"""Faults on the link: random loss, latency, outage windows."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from neuroedge.errors import NeuroedgeError


@dataclass(frozen=True)
class LinkFaults:
    """Fault model of a link.

    Parameters
    ----------
    loss : float
        Probability that any one message is lost, in [0, 1).
    latency_steps : int
        One-way delay of the cloud's ``u`` in control steps (the edge is taught with a stale u).
    outages : tuple of (t0, t1)
        Windows (s) in which every message is lost, both ways.
    """

    loss: float = 0.0
    latency_steps: int = 0
    outages: tuple[tuple[float, float], ...] = ()

    def __post_init__(self):
        if not (isinstance(self.loss, int | float) and 0 <= self.loss < 1):
            raise NeuroedgeError(f"link.loss must be in [0, 1), got {self.loss!r}")
        if not isinstance(self.latency_steps, int) or self.latency_steps < 0:
            raise NeuroedgeError(
                f"link.latency_steps must be an integer >= 0, got {self.latency_steps!r}"
            )
        out = []
        for w in self.outages:
            if len(w) != 2 or not all(math.isfinite(float(v)) for v in w) or w[1] < w[0]:
                raise NeuroedgeError(f"link.outages entries must be [t0, t1], got {w!r}")
            out.append((float(w[0]), float(w[1])))
        object.__setattr__(self, "outages", tuple(out))

    def lost(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Which of the messages sent at times ``t`` are lost."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        lost = np.zeros(t.shape, dtype=bool)
        if self.loss > 0:
            lost |= rng.random(t.shape) < self.loss
        return lost | self.in_outage(t)

    def in_outage(self, t: np.ndarray) -> np.ndarray:
        """Which times ``t`` fall in an outage window."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros(t.shape, dtype=bool)
        for t0, t1 in self.outages:
            out |= (t >= t0) & (t < t1)
        return out
