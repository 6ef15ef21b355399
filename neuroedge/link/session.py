"""The edge's link as the closed loop sees it: the protocol over a transport, on one clock."""

from __future__ import annotations

import math

import numpy as np

from neuroedge.link.base import Link, inherit_docs
from neuroedge.link.protocol import EdgeEndpoint
from neuroedge.link.transport import Transport


@inherit_docs
class EdgeLink(Link):
    """A :class:`Link` that speaks the protocol (:class:`EdgeEndpoint`) over ``transport``.

    The clock is the control step; the loop's calls move it forward, and every step in between
    is run (timers, deliveries) so that heartbeats, retries and timeouts happen when they would.

    Parameters
    ----------
    transport : Transport
    endpoint : EdgeEndpoint
    latency_steps : int
        Delay of cloud -> edge datagrams (fault model), for the loop's checks.
    """

    def __init__(self, transport: Transport, endpoint: EdgeEndpoint, latency_steps: int = 0):
        self.transport, self.edge = transport, endpoint
        bind = getattr(transport, "bind", None)
        if bind is not None:  # a network transport seals the endpoint's datagrams its way
            bind(endpoint)
        self.stats, self.log = transport.stats, transport.log
        self.latency_steps = int(latency_steps)
        self.n_inputs = endpoint.dims.m
        self.dt = endpoint.dt
        self.now: int | None = None
        self._pumped: int | None = None  # the last step pumped
        self._until: int | None = None
        self.tap = None  # tap(step, datagrams) -> extra datagrams (tests: an attacker)
        self.hold_steps = int(math.floor(endpoint.params.hold_s / self.dt + 1e-9))
        self._last_u, self._last_u_step, self.held = None, 0, 0

    # -- the clock ---------------------------------------------------------------------------
    def open(self, step: int) -> None:
        if self.now is None:
            self.now = int(step)
            self.edge.open(self.now)
            self._pump(self.now)

    def _pump(self, s: int) -> None:
        """Step ``s``: the edge's timers, then deliveries both ways until nothing is left.
        The cloud answers what it receives within the same pump, so another pump is needed
        only when the edge, receiving, sent something due at ``s``."""
        edge, tr = self.edge, self.transport
        edge.tick(s)
        up = getattr(tr, "up", None)
        for _ in range(1000):
            got, n_up = tr.pump(s)
            for d in got:
                edge.receive(d, s)
            if self.tap is not None and got:
                for d in self.tap(s, got):  # injected: never a reason to pump again
                    edge.receive(d, s)
            if not got and not n_up:
                break
            if up is not None and not up.has_due(s):
                break
        self._pumped = s

    def _advance(self, step: int) -> None:
        """Run every step before ``step``; ``step`` is then the current one."""
        if self.now is None:
            self.open(step)
        while self.now < step:
            if self._pumped != self.now:  # a step already pumped has nothing left to do
                self._pump(self.now)
            if self.tap is not None or step == self.now + 1:
                self.now += 1  # the next step is the one asked for: no event to look up
                continue
            nxt = min(self.edge.next_event(self.now + 1),
                      self.transport.next_event(self.now + 1))
            self.now = min(max(nxt, self.now + 1), step)

    def _at(self, step: int) -> None:
        self._advance(step)
        self._pump(step)

    # -- Link --------------------------------------------------------------------------------
    def subscribe(self, step, t):
        self._advance(step)
        self.edge.set_stream(True, step)
        self._pump(step)

    def unsubscribe(self, step, t):
        self._advance(step)
        self.edge.set_stream(False, step)
        self._pump(step)

    def request(self, step, t, state=None, arrival_t=None):
        step = max(int(step), self.now if self.now is not None else step)
        self._advance(step)
        self.edge.replies.pop(step, None)
        if not self.edge.request(step, state):
            self._pump(step)
            return None
        self._pump(step)
        arrival = step if arrival_t is None else max(int(round(arrival_t / self.dt)), step)
        self._at(arrival)
        self.edge.outstanding.discard(step)
        return self.edge.replies.pop(step, None)

    def stream(self, n0, n1, t0, dt):
        u = np.zeros((n1 - n0, self.n_inputs))
        ok = np.zeros(n1 - n0, dtype=np.uint8)
        for s in range(n0, n1):
            self._stream_step(s, u, ok, s - n0)
        self.edge.controls.clear()
        return u, ok

    def _stream_step(self, s: int, u: np.ndarray, ok: np.ndarray, i: int) -> None:
        """Step ``s`` of :meth:`stream`, datagram by datagram: its u into ``u[i]``, ``ok[i]``
        (1 received at ``s``, 2 the last u held over a gap, 0 none)."""
        self._at(s)
        c = self.edge.controls.pop(s, None)
        if c is not None:
            u[i], ok[i] = c, 1
            self._last_u, self._last_u_step = c, s
        elif (self.hold_steps and self._last_u is not None
              and s - self._last_u_step <= self.hold_steps):
            u[i], ok[i] = self._last_u, 2
            self.held += 1

    def exchange(self, step, t, state):
        self._advance(step)
        self.edge.send_state(step, state)
        self._pump(step)
        u = self.edge.controls.pop(step, None)
        self.edge.controls.clear()
        return u

    def configuration(self, until_step: int):
        """Wait (run the clock) until the cloud's CONFIG has arrived, at most until
        ``until_step``; its payload, or None if none arrived by then.

        Parameters
        ----------
        until_step : int

        Returns
        -------
        ndarray or None
        """
        if self.now is None:
            return None
        s = self.now
        while self.edge.config is None and s <= until_step:
            self._at(s)
            s += 1
        return self.edge.config

    def readiness_check(self, step, t, upload, about=None):
        """Upload the learned readout and state (READOUT) for the cloud's readiness check and
        wait for its READY (one round trip); whether the check passed, None if either
        message was lost.

        Parameters
        ----------
        step : int
        t : float
        upload : ndarray
            The READOUT payload.
        about : int, optional
            The step whose state the upload describes (the header's step; default ``step``).

        Returns
        -------
        bool or None
        """
        step = max(int(step), self.now if self.now is not None else int(step))
        about = step if about is None else int(about)
        self._advance(step)
        self.edge.ready.pop(about, None)
        if self.edge.send_readout(step, upload, about) is None:
            self._pump(step)
            return None
        self._pump(step)
        self._at(step + self.latency_steps)
        ans = self.edge.ready.pop(about, None)
        return None if ans is None else ans == 1.0

    def discard(self, n0, n1, dt):
        self._until = n1 if self._until is None else max(self._until, n1)

    def rehearsal_samples(self, t, x, u):
        """Count rehearsal samples sent at once at the current step (the learned-avoidance
        rehearsal's accounting, :mod:`neuroedge.sim.avoidance`): each one a REHEARSAL-sized
        datagram through the fault channel, not sealed.

        Parameters
        ----------
        t, x, u : ndarray
            Times (k,), states (k, nx) and inputs (k, m) of the samples.

        Returns
        -------
        ndarray (k,) of bool
        """
        from neuroedge.link.wire import Kind, message_bytes

        step = self.now if self.now is not None else 0
        down = self.transport.down
        nb = message_bytes(2 + np.shape(x)[1] + np.shape(u)[1])
        ok = np.zeros(len(t), dtype=bool)
        for i in range(len(t)):
            ok[i] = not down.offer(bytes(nb), step, Kind.REHEARSAL, 0, deliver=False)
        return ok

    def rehearsal(self, start_step: int, end_step: int):
        self.open(start_step)
        self._advance(start_step)
        self.edge.rehearsal_start(start_step)
        s = start_step
        while s < end_step and not self.edge.rehearsal_complete:
            s = self._download(s, end_step)
        self.edge.rehearsal_stop()
        self.rehearsal_end_step = s
        return self.edge.rh_data, self.edge.rh_got.copy()

    def _download(self, s: int, end_step: int) -> int:
        """Step ``s`` of :meth:`rehearsal`'s download, datagram by datagram; the next step."""
        self._at(s)
        return s + 1

    def summary(self) -> dict:
        # a loss still open at the end lasted through the last step the link ran
        out = self.edge.summary(self.dt, None if self.now is None else self.now + 1)
        out["u_held_steps"] = self.held
        rt = getattr(self.transport, "realtime_summary", None)
        if rt is not None:
            out.update(rt())
        silent = getattr(self.transport, "cloud_silent_steps", None)
        if silent is not None:
            out["cloud_silent_steps"] = silent
        cloud = getattr(self.transport, "cloud", None)
        if cloud is not None and hasattr(cloud, "rejected"):
            out["messages_rejected_cloud"] = cloud.rejected
            out["messages_other_session_cloud"] = cloud.codec.other_session
        said = getattr(self.transport, "cloud_counters", None)  # a cloud in another process
        if said is not None:
            out["messages_rejected_cloud"] = dict(said["rejected"])
            out["messages_other_session_cloud"] = int(said["other_session"])
        frames = getattr(self.transport, "frame_summary", None)
        if frames is not None:
            out.update(frames())
        return out

    def close(self):
        if self.now is not None and self._until is not None and self._until > self.now:
            self._advance(self._until)
        self.transport.close()
