"""The link interface the closed loop talks to. Implementations: in-process (here), network."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from neuroedge.link.messages import LinkStats, MessageLog


def inherit_docs(cls):
    """Class decorator: a method without a docstring of its own takes the one of the method
    it overrides (the first base class in the MRO that documents it).

    Parameters
    ----------
    cls : type

    Returns
    -------
    type
        ``cls``, changed in place.
    """
    for name, fn in vars(cls).items():
        if callable(fn) and not name.startswith("_") and fn.__doc__ is None:
            for base in cls.__mro__[1:]:
                doc = getattr(getattr(base, name, None), "__doc__", None)
                if doc:
                    fn.__doc__ = doc
                    break
    return cls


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
        """A threshold check: ask for ``u`` at ``step``.

        Parameters
        ----------
        step : int
            The step the check is for (the request leaves then).
        t : float
            Its time (s).
        state : ndarray, optional
            The measured state, sent along in measured mode.
        arrival_t : float, optional
            When the reply is due (s; default ``t``): the check waits until then.

        Returns
        -------
        ndarray or None
            The reply's ``u``, or None if the request or the reply was lost.
        """

    @abstractmethod
    def subscribe(self, step: int, t: float) -> None:
        """Ask the cloud to stream ``u`` every step (teaching on); acknowledged, retried.

        Parameters
        ----------
        step : int
        t : float
            Time of ``step`` (s).
        """

    @abstractmethod
    def unsubscribe(self, step: int, t: float) -> None:
        """Stop the stream (teaching off); acknowledged, retried.

        Parameters
        ----------
        step : int
        t : float
            Time of ``step`` (s).
        """

    def open(self, step: int) -> None:  # noqa: B027 - optional hook
        """Open the session at ``step`` (before the manoeuvre: a negative step).

        Parameters
        ----------
        step : int
        """

    def rehearsal(self, start_step: int, end_step: int):
        """Download the cloud's rehearsal table between ``start_step`` and ``end_step`` (< 0).

        Parameters
        ----------
        start_step, end_step : int
            The download's window on the run's clock.

        Returns
        -------
        table : ndarray (E, S, nx + m)
            The samples received (state, u).
        got : ndarray (E, S) of bool
            Which arrived.
        """
        raise NotImplementedError("this link carries no rehearsal")

    def rehearsal_samples(self, t, x, u) -> np.ndarray:
        """Count rehearsal samples (state, u) sent at once. The default sends nothing and delivers
        nothing.

        Parameters
        ----------
        t : ndarray (k,)
            Sample times (s).
        x : ndarray (k, nx)
        u : ndarray (k, m)

        Returns
        -------
        ndarray (k,) of bool
            Which arrived.
        """
        return np.zeros(len(t), dtype=bool)

    def summary(self) -> dict:
        """The link's counters for ``summary.json`` (rejections, retries, link lost, latency).

        Returns
        -------
        dict
        """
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
        """Steps [n0, n1) untaught: nothing to ask; what the cloud still sends is counted as the
        clock runs through them.

        Parameters
        ----------
        n0, n1 : int
            Control steps.
        dt : float
            Control period (s).
        """

    @abstractmethod
    def stream(self, n0: int, n1: int, t0: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The streamed ``u`` of steps ``n0 .. n1 - 1`` (the cloud's model mode).

        Parameters
        ----------
        n0, n1 : int
            Control steps.
        t0 : float
            Time of ``n0`` (s).
        dt : float
            Control period (s).

        Returns
        -------
        u : ndarray (n1 - n0, m)
        delivered : ndarray (n1 - n0,) uint8
            1 where a u arrived, 2 where the edge holds the last one (at most ``link.hold_s`` old)
            over a gap, 0 where it has none.
        """

    @abstractmethod
    def exchange(self, step: int, t: float, state) -> np.ndarray | None:
        """Send the measured state up and receive the ``u`` computed from it (measured mode).

        Parameters
        ----------
        step : int
        t : float
            Time of ``step`` (s).
        state : ndarray (nx,)

        Returns
        -------
        ndarray or None
            ``u``, or None if nothing arrived.
        """

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the transport (the clock first runs through any discarded steps)."""
