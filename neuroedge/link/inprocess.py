"""The in-process link: cloud and edge in one process, every message still counted."""

from __future__ import annotations

import numpy as np

from neuroedge.link.base import Link
from neuroedge.link.cloud import CloudService
from neuroedge.link.faults import LinkFaults
from neuroedge.link.messages import UP_KINDS, Kind, LinkStats, MessageLog, message_bytes


class InProcessLink(Link):
    """A :class:`Link` whose far end is a :class:`CloudService` in the same process.

    Parameters
    ----------
    cloud : CloudService
    faults : LinkFaults, optional
    seed : int
        Seed of the loss process.
    """

    def __init__(self, cloud: CloudService, faults: LinkFaults | None = None, seed: int = 0):
        self.cloud = cloud
        self.faults = faults or LinkFaults()
        self.latency_steps = self.faults.latency_steps
        self.n_inputs = cloud.Bd.shape[1]
        self.rng = np.random.default_rng([seed, 7])
        self.stats = LinkStats()
        self.log = MessageLog()
        self._seq_up = 0
        self._seq_down = 0
        self._pending: dict[int, np.ndarray] = {}
        self._streaming = False  # the cloud's view: has a SUBSCRIBE arrived (and no UNSUBSCRIBE)

    # -- bookkeeping -------------------------------------------------------------------------
    def _send(self, kind: Kind, steps, t, payload_len: int, arrival_t=None) -> np.ndarray:
        """Count and log messages of one kind; return which were lost.

        A message is lost at random, in an outage when it is sent, or in an outage when it
        arrives (``arrival_t``, with latency).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        steps = np.atleast_1d(steps)
        lost = self.faults.lost(t, self.rng)
        if arrival_t is not None:
            lost |= self.faults.in_outage(arrival_t)
        nb = message_bytes(payload_len)
        up = kind in UP_KINDS
        seq0 = self._seq_up if up else self._seq_down
        seq = np.arange(seq0, seq0 + t.size)
        self.log.append(int(kind), seq, steps, t, nb, lost)
        if up:
            self._seq_up += t.size
            self.stats.messages_up += t.size
            self.stats.bytes_up += nb * t.size
            self.stats.lost_up += int(lost.sum())
        else:
            self._seq_down += t.size
            self.stats.messages_down += t.size
            self.stats.bytes_down += nb * t.size
            self.stats.lost_down += int(lost.sum())
        return lost

    # -- Link --------------------------------------------------------------------------------
    def request(self, step, t, state=None, arrival_t=None):
        nx = 0 if state is None else np.size(state)
        if self._send(Kind.REQUEST, step, t, nx)[0]:
            return None
        self._streaming = False  # a check request means the edge is not being taught
        u = self.cloud.control(step, state)
        if self._send(Kind.CONTROL, step, t, self.n_inputs, arrival_t)[0]:
            return None
        return u

    def subscribe(self, step, t):
        if not self._send(Kind.SUBSCRIBE, step, t, 0)[0]:
            self._streaming = True

    def unsubscribe(self, step, t):
        if not self._send(Kind.UNSUBSCRIBE, step, t, 0)[0]:
            self._streaming = False

    def rehearsal(self, t, x, u):
        t = np.asarray(t, dtype=float)
        steps = np.zeros(t.size, dtype=np.int64)  # before the manoeuvre
        lost = self._send(Kind.REHEARSAL, steps, t, x.shape[1] + u.shape[1])
        return ~lost

    def send_blob(self, kind, step, t, n_floats):
        return not self._send(Kind(kind), step, t, int(n_floats))[0]

    def discard(self, n0, n1, dt):
        """Steps [n0, n1) while the edge is not taught: if the UNSUBSCRIBE was lost the cloud
        still streams, and every such message is counted (the edge ignores them)."""
        if self._streaming and n1 > n0:
            s = np.arange(n0, n1) - self.latency_steps
            s = s[s >= 0]
            if s.size:
                self._send(Kind.CONTROL, s, s * dt, self.n_inputs)

    def stream(self, n0, n1, t0, dt):
        L = self.latency_steps
        recv = np.arange(n0, n1)
        sent = recv - L
        ok = sent >= 0
        u = np.zeros((n1 - n0, self.n_inputs))
        delivered = np.zeros(n1 - n0, dtype=bool)
        if ok.any() and self._streaming:
            s = sent[ok]
            lost = self._send(Kind.CONTROL, s, s * dt, self.n_inputs, recv[ok] * dt)
            u[ok] = self.cloud.u_ref[s]
            delivered[ok] = ~lost
        return u, delivered

    def exchange(self, step, t, state):
        x = np.asarray(state, dtype=float)
        if not self._send(Kind.STATE, step, t, x.size)[0]:
            u = self.cloud.control(step, x)
            arrival = (step + self.latency_steps) * self.cloud.dt
            if not self._send(Kind.CONTROL, step, t, self.n_inputs, arrival)[0]:
                self._pending[step + self.latency_steps] = u
        return self._pending.pop(step, None)
