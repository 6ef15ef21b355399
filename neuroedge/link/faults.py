"""Faults on the link: random loss, latency, outage windows."""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import BeforeValidator

from neuroedge._checks import Integer, Number, param, spec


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

    loss: Number = param(0.0, "Probability that any one message is lost, in [0, 1).",
                         ge=0, lt=1)
    latency_steps: Integer = param(
        0, "One-way delay of the cloud's ``u`` in control steps (the edge is taught with a "
        "stale u).", ge=0)
    outages: Annotated[tuple[tuple[float, float], ...], BeforeValidator(_windows)] = param(
        (), "Windows ``[t0, t1]`` (s) in which every message is lost, both ways.")

    def lost(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Which of the messages sent at times ``t`` are lost.

        Parameters
        ----------
        t : array_like
            Send times (s).
        rng : numpy.random.Generator
            The loss process.

        Returns
        -------
        ndarray of bool
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        lost = np.zeros(t.shape, dtype=bool)
        if self.loss > 0:
            lost |= rng.random(t.shape) < self.loss
        return lost | self.in_outage(t)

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
            out |= (t >= t0) & (t < t1)
        return out
