"""Transports: how datagrams cross, with the fault model applied on the way.

The fault model (:class:`~neuroedge.link.LinkFaults`, applied by
:class:`~neuroedge.link.faults.FaultProcess`) acts through a :class:`FaultChannel` per direction
on the edge's side of every transport, with its own random stream, so the in-process transport
and the network transport in lock-step lose, delay, duplicate and reorder the same datagrams.
``latency_steps`` delays cloud -> edge datagrams; edge -> cloud datagrams arrive within the
step they are sent (the round trip of a check is ``latency_steps``), unless reordered.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque

import numpy as np

from neuroedge.link.base import inherit_docs
from neuroedge.link.faults import FaultProcess, LinkFaults
from neuroedge.link.messages import LinkStats, MessageLog


class FaultChannel:
    """One direction of a link: counts and logs every datagram; its :class:`FaultProcess`
    loses, delays, duplicates and reorders some.

    Parameters
    ----------
    faults : LinkFaults
    rng : numpy.random.Generator
        This direction's fault stream.
    delay : int
        Delay in steps.
    dt : float
    stats : LinkStats
    log : MessageLog
    up : bool
        Direction (edge -> cloud) for the counters.
    """

    def __init__(self, faults: LinkFaults, rng, delay: int, dt: float, stats: LinkStats,
                 log: MessageLog, up: bool):
        self.faults, self.delay, self.dt = faults, int(delay), float(dt)
        self.process = FaultProcess(faults, rng, delay, dt)
        self.stats, self.log, self.up = stats, log, up
        self.q: deque = deque()

    @property
    def rng(self):
        """This direction's fault stream."""
        return self.process.rng

    def offer(self, data: bytes, step: int, kind: int, seq: int, deliver: bool = True) -> bool:
        """A datagram sent at ``step``: counted, logged, and queued for delivery unless lost.

        A duplicated datagram is queued twice and a reordered one later; neither copy nor
        delay is traffic (the counters count what was sent), each is counted apart
        (``duplicated_*``, ``reordered_*``).

        Parameters
        ----------
        data : bytes
            The datagram.
        step : int
            Send step.
        kind, seq : int
            Its kind and sequence number (for the log).
        deliver : bool
            False: counted and logged only, never delivered.

        Returns
        -------
        bool
            True if the fault model lost it.
        """
        lost, extra, twice = self.process.datagram(step)
        nb = len(data)
        self.log.append(int(kind), seq, step, step * self.dt, nb, lost)
        s = self.stats
        if self.up:
            s.messages_up += 1
            s.bytes_up += nb
            s.lost_up += lost
        else:
            s.messages_down += 1
            s.bytes_down += nb
            s.lost_down += lost
        if not lost and deliver:
            self.put(step + self.delay + extra, data)
            if extra or twice:
                self._count(extra, twice)
            if twice:
                self.put(step + self.delay + extra, data)
        return lost

    def _count(self, extra: int, twice: bool) -> None:
        s = self.stats
        if self.up:
            s.reordered_up += extra > 0
            s.duplicated_up += twice
        else:
            s.reordered_down += extra > 0
            s.duplicated_down += twice

    def put(self, arrival: int, data: bytes) -> None:
        """Queue ``data`` to arrive at step ``arrival``, after what arrives then already.

        Parameters
        ----------
        arrival : int
        data : bytes
        """
        q = self.q
        if not q or q[-1][0] <= arrival:
            q.append((arrival, data))
            return
        i = len(q)
        while i and q[i - 1][0] > arrival:
            i -= 1
        q.insert(i, (arrival, data))

    def due(self, step: int) -> list[bytes]:
        """Datagrams arriving at or before ``step``, in order (taken off the queue).

        Parameters
        ----------
        step : int

        Returns
        -------
        list of bytes
        """
        q = self.q
        if not q or q[0][0] > step:
            return []
        out = []
        while q and q[0][0] <= step:
            out.append(q.popleft()[1])
        return out

    def has_due(self, step: int) -> bool:
        """Whether a datagram arrives at or before ``step``.

        Parameters
        ----------
        step : int

        Returns
        -------
        bool
        """
        return bool(self.q) and self.q[0][0] <= step

    def next_arrival(self) -> int | None:
        """Step of the next arrival.

        Returns
        -------
        int or None
            None if nothing is in flight.
        """
        return self.q[0][0] if self.q else None


class Transport(ABC):
    """The edge's view of a transport: send up, and run the far side through a step."""

    stats: LinkStats
    log: MessageLog

    @abstractmethod
    def send_up(self, data: bytes, step: int, kind: int, seq: int) -> None:
        """Send a datagram to the cloud at ``step``.

        Parameters
        ----------
        data : bytes
        step : int
        kind, seq : int
            Its kind and sequence number (for the log).
        """

    @abstractmethod
    def pump(self, step: int) -> tuple[list[bytes], int]:
        """Deliver what is due at ``step`` both ways.

        Parameters
        ----------
        step : int

        Returns
        -------
        got : list of bytes
            The datagrams for the edge.
        n_up : int
            The number of datagrams delivered to the cloud.
        """

    def next_event(self, step: int) -> int:
        """The next step at which the far side or the wire has something (default: ``step``).

        Parameters
        ----------
        step : int

        Returns
        -------
        int
        """
        return step

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the transport."""


def fault_channels(faults: LinkFaults, seed: int, dt: float, stats: LinkStats,
                   log: MessageLog) -> tuple[FaultChannel, FaultChannel]:
    """The up and down channels of a link with ``faults``: their streams are seeded by
    ``link.seed``, else by ``seed`` (the network's seed).

    Parameters
    ----------
    faults : LinkFaults
    seed : int
    dt : float
    stats : LinkStats
    log : MessageLog

    Returns
    -------
    up, down : FaultChannel
    """
    seed = faults.seed_for(seed)
    up = FaultChannel(faults, np.random.default_rng([seed, 7, 0]), 0, dt, stats, log, True)
    down = FaultChannel(faults, np.random.default_rng([seed, 7, 1]), faults.latency_steps, dt,
                        stats, log, False)
    return up, down


@inherit_docs
class InProcessTransport(Transport):
    """Cloud endpoint in the same process: datagrams cross through the fault channels.

    Parameters
    ----------
    make_cloud : callable
        ``make_cloud(send) -> CloudEndpoint``; ``send`` is the down channel.
    faults : LinkFaults
    seed : int
    dt : float
    """

    def __init__(self, make_cloud, faults: LinkFaults, seed: int, dt: float):
        self.stats, self.log = LinkStats(), MessageLog()
        self.up, self.down = fault_channels(faults, seed, dt, self.stats, self.log)
        self.cloud = make_cloud(self.down.offer)

    def send_up(self, data, step, kind, seq):
        self.up.offer(data, step, kind, seq)

    def pump(self, step):
        n_up = 0
        if self.up.has_due(step):
            for d in self.up.due(step):
                self.cloud.receive(d, step)
                n_up += 1
        self.cloud.tick(step)
        return self.down.due(step), n_up

    def next_event(self, step):
        nxt = self.cloud.next_event(step)
        for ch in (self.up, self.down):
            a = ch.next_arrival()
            if a is not None:
                nxt = min(nxt, a)
        return max(nxt, step)
