"""The link interface the closed loop talks to. Implementations: in-process (here), network."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from neuroedge.link.messages import LinkStats, MessageLog


class Link(ABC):
    """Edge-side view of the cloud link.

    Every call sends real messages (sequence-numbered, time-stamped) and counts them in
    :attr:`stats`; what crossed is in :attr:`log`. ``latency_steps`` is the one-way delay of the
    cloud's ``u`` in control steps: what the edge receives at step ``j`` was computed for step
    ``j - latency_steps``.
    """

    stats: LinkStats
    log: MessageLog
    latency_steps: int = 0
    n_inputs: int

    @abstractmethod
    def request(self, step: int, t: float, state=None, arrival_t=None) -> np.ndarray | None:
        """A threshold check: ask for ``u`` at ``step``; the reply (arriving at ``arrival_t``),
        or None if it was lost."""

    @abstractmethod
    def subscribe(self, step: int, t: float) -> None:
        """Ask the cloud to stream ``u`` every step (teaching on)."""

    @abstractmethod
    def unsubscribe(self, step: int, t: float) -> None:
        """Stop the stream (teaching off)."""

    def open(self, step: int) -> None:  # noqa: B027 - optional hook
        """Open the session at ``step`` (before the manoeuvre, a negative step)."""

    def rehearsal(self, start_step: int, end_step: int):
        """Download the cloud's rehearsal table between ``start_step`` and ``end_step``.

        Returns the table received (E, S, nx + m) and which samples arrived (E, S).
        """
        raise NotImplementedError("this link carries no rehearsal")

    def rehearsal_samples(self, t, x, u) -> np.ndarray:
        """Count rehearsal samples (state, u) sent at once; which arrived (bool per sample).
        The default sends nothing and delivers nothing."""
        return np.zeros(len(t), dtype=bool)

    def summary(self) -> dict:
        """Protocol counters for the run's summary (rejections, retries, link lost)."""
        return {}

    def configuration(self, until_step: int):
        """The cloud's CONFIG payload once it has arrived (waiting at most until
        ``until_step``); None if none arrived. The default carries none.

        Parameters
        ----------
        until_step : int

        Returns
        -------
        ndarray or None
        """
        return None

    def readiness_check(self, step: int, t: float, upload, about=None) -> bool | None:
        """Upload ``upload`` (READOUT) for the cloud's readiness check; whether it passed
        (READY), None if no answer arrived. The default has no cloud to ask: None.

        Parameters
        ----------
        step : int
        t : float
        upload : ndarray
        about : int, optional
            The step whose state the upload describes (default ``step``).

        Returns
        -------
        bool or None
        """
        return None

    def discard(self, n0: int, n1: int, dt: float) -> None:  # noqa: B027 - optional hook
        """Steps [n0, n1) untaught: count what the cloud still sends after a lost UNSUBSCRIBE."""

    @abstractmethod
    def stream(self, n0: int, n1: int, t0: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The streamed ``u`` received at steps ``n0..n1-1`` (cloud's model mode).

        Returns ``u`` (n1 - n0, m) and ``delivered`` (uint8, n1 - n0): 1 where a u arrived,
        2 where the edge holds the last one over a short gap, 0 where it has none.
        """

    @abstractmethod
    def exchange(self, step: int, t: float, state) -> np.ndarray | None:
        """Send the measured state up, receive ``u`` (measured mode); None if nothing arrived."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the transport."""
