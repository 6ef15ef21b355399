"""The protocol's two state machines: the edge's and the cloud's (docs/protocol.md).

Both run on one clock counted in control steps (``t = step * dt``; rehearsal happens at
negative steps, before the manoeuvre starts at step 0). Each endpoint is driven by two calls:
``tick(step)`` (timers: retries, heartbeats, the link-lost timeout, the cloud's stream) and
``receive(datagram, step)``; both may be called several times per step and are idempotent
within a step. What an endpoint sends goes to its ``send(datagram, step, kind, seq)``
callback: the transport's business from there.
"""

from __future__ import annotations

import math
import secrets
from collections import deque
from dataclasses import dataclass

import numpy as np

from neuroedge.link.params import LinkParams
from neuroedge.link.wire import MAX_RANGES, Codec, Dims, Kind

# the kinds the edge tells apart per datagram, looked up once (not through the enum each time)
_WELCOME, _CONTROL, _CONFIG, _READY, _REHEARSAL = (
    Kind.WELCOME, Kind.CONTROL, Kind.CONFIG, Kind.READY, Kind.REHEARSAL)


def _steps(seconds: float, dt: float) -> int:
    return max(int(math.ceil(seconds / dt - 1e-9)), 1)


@dataclass
class _Pending:
    """An acknowledged request in flight: resent with a new seq until acked.

    ``seqs`` holds the seq of every send of this request (the first and its resends, all the
    same request): an ack naming any of them, and only those, acknowledges it.
    """

    kind: Kind
    seq: int
    payload: np.ndarray
    next_step: int
    backoff: int
    sent: int = 0
    retried: bool = False
    seqs: frozenset = frozenset()

    def acked_by(self, ack: int) -> bool:
        """Whether an ``ack`` field names one of this request's sends.

        Parameters
        ----------
        ack : int

        Returns
        -------
        bool
        """
        return ack in self.seqs


class _Endpoint:
    def __init__(self, key, side, dims: Dims, params: LinkParams, dt: float, send, clock):
        self.params, self.dims, self.dt = params, dims, float(dt)
        self.codec = Codec(key, side, dims, params.edge_id, max_age=params.max_age_s,
                           skew=0.5 * dt + 1e-6, window=params.replay_window)
        self._send_cb = send
        self.clock = clock or self._step_time
        self.H = _steps(params.heartbeat_s, dt)
        self.T_out = _steps(params.timeout_s, dt)
        self.retry0 = _steps(params.retry_s, dt)
        self.retry_max = _steps(params.retry_max_s, dt)
        self.last_tx: int | None = None
        self.last_rx: int | None = None
        self.session = 0

    def _step_time(self, step: int) -> float:
        return step * self.dt

    @property
    def rejected(self) -> dict:
        """Messages rejected, by reason."""
        return dict(self.codec.rejected)

    def _send(self, kind: Kind, step: int, payload=(), field_step: int | None = None,
              ack: int = 0) -> int:
        data, seq = self.codec.seal(kind, self.session, step if field_step is None
                                    else field_step, self.clock(step), payload, ack)
        self._send_cb(data, step, kind, seq)
        self.last_tx = step
        return seq


class EdgeEndpoint(_Endpoint):
    """The edge's side: opens the session, asks for the stream, retries, detects a lost link.

    Parameters
    ----------
    key : bytes
        This edge's key.
    dims : Dims
    params : LinkParams
    dt : float
        Control step (s).
    send : callable
        ``send(datagram, step, kind, seq)``.
    clock : callable, optional
        ``t = clock(step)`` (default ``step * dt``).
    """

    def __init__(self, key, dims, params, dt, send, clock=None):
        super().__init__(key, "edge", dims, params, dt, send, clock)
        self.session = 0
        self.linked = False
        self.opened = False
        self.want_stream = False
        self.stream_dirty = False  # a stream state to send once linked
        self.hello: _Pending | None = None
        self.hello_seqs: set[int] = set()  # HELLOs of the current attempt (any may be answered)
        self.rtt: int | None = None  # round trip (steps) of the last request acked unretried
        self.stream_slot: _Pending | None = None
        self.rehearsal_slot: _Pending | None = None
        self.controls: dict[int, np.ndarray] = {}  # arrival step -> latest u (while taught)
        self.replies: dict[int, np.ndarray] = {}  # u step -> u, for outstanding checks
        self.outstanding: set[int] = set()
        self.retries = 0
        self.lost_events = 0
        self.lost_steps = 0
        self.lost_since: int | None = None
        self.lost_periods: list[tuple[int, int]] = []
        self.handshakes = 0
        self.latencies: list[float] = []
        self.wall_latency = None  # real time: step -> wall time since its cue (the transport)
        self.wall_latencies: list[float] = []
        # rehearsal
        self.rh_active = False
        self.rh_got: np.ndarray | None = None
        self.rh_missing = 0  # samples of the table not yet received
        self.rh_data: np.ndarray | None = None
        self.rh_last_rx: int | None = None
        self.rh_requests = 0
        self.config: np.ndarray | None = None  # the CONFIG payload (the cloud's set-up)
        self.ready: dict[int, float] = {}  # READY answers: READOUT step -> 1.0 / 0.0

    # -- the edge's requests ---------------------------------------------------------------
    def open(self, step: int) -> None:
        """Open the session (HELLO, retried until WELCOME).

        Parameters
        ----------
        step : int
        """
        self.opened = True
        self._hello(step)

    @property
    def rto(self) -> int:
        """First retry delay: ``retry_s``, or twice the measured round trip if longer."""
        return self.retry0 if self.rtt is None else max(self.retry0, 2 * self.rtt + 2)

    def _pending(self, kind: Kind, seq: int, step: int, payload=None) -> _Pending:
        rto = self.rto
        return _Pending(kind, seq, np.zeros(0) if payload is None else payload, step + rto,
                        rto, sent=step, seqs=frozenset((seq,)))

    def _acked(self, slot: _Pending, step: int) -> None:
        if not slot.retried:  # Karn: a retried request's round trip is ambiguous
            self.rtt = step - slot.sent

    def _hello(self, step: int) -> None:
        seq = self._send(Kind.HELLO, step)
        self.hello_seqs = {seq}
        self.hello = self._pending(Kind.HELLO, seq, step)

    def set_stream(self, want: bool, step: int) -> None:
        """Ask for the stream of u (teaching on) or its end; acked, retried until acked.

        Parameters
        ----------
        want : bool
            True: SUBSCRIBE; False: UNSUBSCRIBE.
        step : int
        """
        self.want_stream = bool(want)
        if not self.linked:
            self.stream_dirty = True
            if self.hello is None:
                self._hello(step)
            return
        self._send_stream(step)

    def _send_stream(self, step: int) -> None:
        kind = Kind.SUBSCRIBE if self.want_stream else Kind.UNSUBSCRIBE
        seq = self._send(kind, step)
        self.stream_slot = self._pending(kind, seq, step)
        self.stream_dirty = False

    def request(self, step: int, state=None) -> bool:
        """A threshold check: ask for u of ``step`` (not retried: the check is a sample).

        Parameters
        ----------
        step : int
        state : ndarray, optional
            The measured state (measured mode).

        Returns
        -------
        bool
            False when not linked (nothing sent).
        """
        if not self.linked:
            return False
        payload = np.asarray(state, dtype=float) if self.dims.measured else ()
        self.outstanding.add(step)
        self._send(Kind.REQUEST, step, payload)
        return True

    def send_state(self, step: int, state) -> bool:
        """Send the measured state (measured mode, while taught); the next state supersedes a lost
        one, so it is not resent.

        Parameters
        ----------
        step : int
        state : ndarray (nx,)

        Returns
        -------
        bool
            False when not linked or not taught (nothing sent).
        """
        if not (self.linked and self.want_stream):
            return False
        self._send(Kind.STATE, step, np.asarray(state, dtype=float))
        return True

    def send_readout(self, step: int, upload, about: int | None = None) -> int | None:
        """Upload the learned readout and state (READOUT) for the cloud's readiness check, answered
        by READY (not retried: the next check supersedes it).

        Parameters
        ----------
        step : int
            The send step.
        upload : ndarray
            The payload (:meth:`neuroedge.sim.readiness.ReadinessCheck.upload`).
        about : int, optional
            The step of the state uploaded (the header's step; default ``step``).

        Returns
        -------
        int or None
            Its seq, or None when not linked (nothing sent).
        """
        if not self.linked:
            return None
        return self._send(Kind.READOUT, step, np.asarray(upload, dtype=float),
                          field_step=about)

    # -- rehearsal ---------------------------------------------------------------------------
    def rehearsal_start(self, step: int) -> None:
        """Download the rehearsal table (dims.episodes x dims.samples), re-asking what is missing
        until it is complete or :meth:`rehearsal_stop`.

        Parameters
        ----------
        step : int
        """
        E, S, d = self.dims.episodes, self.dims.samples, self.dims.nx + self.dims.m
        self.rh_active = True
        self.rh_got = np.zeros((E, S), dtype=bool)
        self.rh_missing = E * S
        self.rh_data = np.zeros((E, S, d))
        if self.linked:
            self._rehearsal_request(step)

    @property
    def rehearsal_complete(self) -> bool:
        return self.rh_got is not None and self.rh_missing == 0

    def rehearsal_stop(self) -> None:
        """Stop asking for rehearsal samples (t = 0, or the table is complete)."""
        self.rh_active = False
        self.rehearsal_slot = None

    def _missing_ranges(self) -> np.ndarray:
        miss = np.flatnonzero(~self.rh_got.reshape(-1))
        if miss.size == 0:
            return np.zeros(0)
        starts = np.concatenate(([0], np.flatnonzero(np.diff(miss) > 1) + 1))
        ends = np.concatenate((starts[1:], [miss.size]))
        first = miss[starts]
        count = miss[ends - 1] - first + 1
        first, count = first[:MAX_RANGES], count[:MAX_RANGES]  # the rest in the next request
        return np.column_stack((first, count)).reshape(-1).astype(float)

    def _rehearsal_request(self, step: int) -> None:
        ranges = self._missing_ranges()
        if ranges.size == 0:
            return
        seq = self._send(Kind.REHEARSAL_REQUEST, step, ranges)
        self.rehearsal_slot = self._pending(Kind.REHEARSAL_REQUEST, seq, step, ranges)
        self.rh_requests += 1
        self.rh_last_rx = step

    # -- timers --------------------------------------------------------------------------------
    def _retry(self, slot: _Pending, step: int) -> _Pending:
        seq = self._send(slot.kind, step, slot.payload)
        self.retries += 1
        if slot.kind == Kind.HELLO:
            self.hello_seqs.add(seq)
        back = min(2 * slot.backoff, self.retry_max)
        return _Pending(slot.kind, seq, slot.payload, step + back, back, sent=step,
                        retried=True, seqs=slot.seqs | {seq})

    def tick(self, step: int) -> None:
        """Timers at ``step``: retries, the link-lost timeout, heartbeats, rehearsal re-asks.

        Parameters
        ----------
        step : int
        """
        if not self.opened:
            return
        if self.hello is not None and step >= self.hello.next_step:
            self.hello = self._retry(self.hello, step)
        if not self.linked:
            return
        if self.last_rx is not None and step - self.last_rx > self.T_out:
            self.linked = False  # on its own until the cloud answers a new HELLO
            self.lost_events += 1
            self.lost_since = self.last_rx
            self.stream_dirty = self.stream_slot is not None or self.want_stream
            self.stream_slot = self.rehearsal_slot = None
            self.outstanding.clear()
            if self.hello is None:
                self._hello(step)
            return
        if self.stream_slot is not None and step >= self.stream_slot.next_step:
            self.stream_slot = self._retry(self.stream_slot, step)
        if self.rh_active and not self.rehearsal_complete:
            if self.rehearsal_slot is not None:
                if step >= self.rehearsal_slot.next_step:
                    self.rehearsal_slot = self._retry(self.rehearsal_slot, step)
            elif step - self.rh_last_rx > 2 * self.rto:
                self._rehearsal_request(step)  # the burst ended with samples missing
        if self.last_tx is None or step - self.last_tx > self.H:
            self._send(Kind.HEARTBEAT_UP, step)

    def next_event(self, step: int) -> int:
        """The next step at which :meth:`tick` may act (nothing happens before it).

        Parameters
        ----------
        step : int

        Returns
        -------
        int
        """
        if not self.opened:
            return 1 << 40
        cands = [s.next_step for s in (self.hello, self.stream_slot, self.rehearsal_slot)
                 if s is not None]
        if self.linked:
            if self.last_rx is not None:
                cands.append(self.last_rx + self.T_out + 1)
            cands.append(step if self.last_tx is None else self.last_tx + self.H + 1)
            if self.rh_active and self.rehearsal_slot is None and not self.rehearsal_complete:
                cands.append(self.rh_last_rx + 2 * self.rto + 1)
        return max(min(cands, default=1 << 40), step)

    # -- receiving -------------------------------------------------------------------------
    def receive(self, data: bytes, step: int) -> None:
        """One datagram from the cloud at ``step``: verified, then acted on (or counted).

        Parameters
        ----------
        data : bytes
        step : int
        """
        now = self.clock(step)
        msg = self.codec.check(data, now, self.session)
        if msg is None:
            return
        k = msg.kind
        if k == _WELCOME:
            if msg.ack not in self.hello_seqs:
                self.codec.reject("replay")  # a WELCOME to no HELLO of this attempt
                return
            if self.hello is None and msg.session == self.session:
                self.codec.window.accept(msg.seq)  # the answer to a resent HELLO: no news
                self.last_rx = step
                return
            self._acked(self.hello, step)
            if msg.session != self.session:
                self.codec.window.reset()  # a new session (the cloud restarted)
            self.codec.window.accept(msg.seq)
            self.session, self.linked, self.hello = msg.session, True, None
            self.handshakes += 1
            self.last_rx = step
            if self.lost_since is not None:
                self.lost_steps += step - self.lost_since
                self.lost_periods.append((self.lost_since, step))
                self.lost_since = None
            # re-synchronise: what the edge wants, and what it is missing
            if self.stream_dirty:
                self._send_stream(step)
            if self.rh_active and not self.rehearsal_complete:
                self._rehearsal_request(step)
            return
        if msg.session != self.session:
            self.codec.reject("replay")
            return
        self.codec.window.accept(msg.seq)
        self.last_rx = step
        # per-request acks: a REHEARSAL names the REHEARSAL_REQUEST it was queued by, every
        # other kind the SUBSCRIBE or UNSUBSCRIBE in force at the cloud (docs/protocol.md)
        if k == _REHEARSAL:
            if self.rehearsal_slot is not None and self.rehearsal_slot.acked_by(msg.ack):
                self._acked(self.rehearsal_slot, step)
                self.rehearsal_slot = None
        elif self.stream_slot is not None and self.stream_slot.acked_by(msg.ack):
            self._acked(self.stream_slot, step)
            self.stream_slot = None
        if k == _CONTROL:
            self.latencies.append(now - msg.t)
            if self.wall_latency is not None:
                w = self.wall_latency(msg.step)
                if w is not None:
                    self.wall_latencies.append(w)
            u = msg.payload.copy()
            if msg.step in self.outstanding:
                self.outstanding.discard(msg.step)
                self.replies[msg.step] = u
            if self.want_stream:
                self.controls[step] = u
        elif k == _CONFIG:
            if self.config is None:
                self.config = msg.payload.copy()
            self._send(Kind.HEARTBEAT_UP, step, ack=msg.seq)  # the CONFIG's ack
        elif k == _READY and msg.payload.size == 1:
            self.ready[msg.step] = float(msg.payload[0])
        elif k == _REHEARSAL and self.rh_active:
            e, i = int(msg.payload[0]), int(msg.payload[1])
            if not self.rh_got[e, i]:  # a duplicate (a re-sent range) counts once
                self.rh_missing -= 1
            self.rh_got[e, i] = True
            self.rh_data[e, i] = msg.payload[2:]
            self.rh_last_rx = step

    def summary(self, dt: float, end_step: int | None = None) -> dict:
        """Counters of the edge's side for ``summary.json``.

        Parameters
        ----------
        dt : float
            Control period (s).
        end_step : int, optional
            The step the link ended at: a loss still open then counts up to it (its period
            the last of ``link_lost_periods``; a link lost to the end read 0 s lost).

        Returns
        -------
        dict
        """
        lat = np.asarray(self.latencies)
        lost_steps, periods = self.lost_steps, list(self.lost_periods)
        if self.lost_since is not None and end_step is not None and end_step > self.lost_since:
            lost_steps += end_step - self.lost_since
            periods.append((self.lost_since, end_step))
        return {
            "messages_rejected": self.rejected,
            "messages_other_session": self.codec.other_session,
            "link_retries": self.retries,
            "link_lost_events": self.lost_events,
            "link_lost_s": lost_steps * dt,
            "link_lost_periods": [[a * dt, b * dt] for a, b in periods],
            "link_lost_at_end": self.lost_since is not None,
            "link_handshakes": self.handshakes,
            "u_latency_p50_s": float(np.percentile(lat, 50)) if lat.size else float("nan"),
            "u_latency_p99_s": float(np.percentile(lat, 99)) if lat.size else float("nan"),
            **self._wall_summary(),
        }

    def _wall_summary(self) -> dict:
        if self.wall_latency is None:
            return {}
        w = np.asarray(self.wall_latencies)
        return {"u_wall_latency_p50_s": float(np.percentile(w, 50)) if w.size else None,
                "u_wall_latency_p99_s": float(np.percentile(w, 99)) if w.size else None,
                "u_wall_latency_max_s": float(w.max()) if w.size else None,
                "u_wall_latency_samples": int(w.size)}


class CloudEndpoint(_Endpoint):
    """The cloud's side of one edge's link: answers, streams, sends rehearsal samples.

    Parameters
    ----------
    key : bytes
        The edge's key.
    dims : Dims
    params : LinkParams
    dt : float
    service : CloudService
        What computes u (``control``, ``u_ref``, ``n_steps``, ``mode``).
    send : callable
        ``send(datagram, step, kind, seq)``.
    rehearsal : ndarray (E, S, nx + m), optional
        The rehearsal table (state, u) this cloud serves.
    session : int, optional
        Session id (default: random, non-zero).
    clock : callable, optional
    config : ndarray, optional
        The network configuration this cloud chose (the CONFIG payload): sent after the
        WELCOME of the first session and resent with backoff until the edge acks it.
    readiness : callable, optional
        ``readiness(upload, step) -> bool``: the readiness check on a READOUT's payload,
        answered by READY (1.0 passed, 0.0 not).
    """

    def __init__(self, key, dims, params, dt, service, send, rehearsal=None, session=None,
                 clock=None, config=None, readiness=None):
        super().__init__(key, "cloud", dims, params, dt, send, clock)
        self.service = service
        self.session = int(session) if session else (secrets.randbits(32) or 1)
        self.peer = False
        self.streaming = False
        self.last_control_step = -(1 << 40)
        self.queue: deque[int] = deque()
        self.rehearsal = rehearsal
        self._rh_step: int | None = None
        self.served = 0
        self.config = None if config is None else np.asarray(config, dtype=float)
        self.config_slot: _Pending | None = None
        self.config_acked = False
        self.readiness = readiness
        self.retries = 0
        self.stream_ack = 0  # seq of the SUBSCRIBE / UNSUBSCRIBE in force (0: none this session)
        self.rehearsal_ack = 0  # seq of the REHEARSAL_REQUEST the queue comes from

    @property
    def ack(self) -> int:
        """The ``ack`` field of a datagram other than ACK, WELCOME and REHEARSAL: the seq of the
        stream request (SUBSCRIBE or UNSUBSCRIBE) in force, 0 if none in this session."""
        return self.stream_ack

    def receive(self, data: bytes, step: int) -> None:
        """One datagram from the edge at ``step``: verified, then answered (or counted).

        Parameters
        ----------
        data : bytes
        step : int
        """
        msg = self.codec.check(data, self.clock(step), self.session)
        if msg is None:
            return
        k = msg.kind
        if k in (Kind.REQUEST, Kind.STATE) and not 0 <= msg.step < self.service.n_steps:
            self.codec.reject("out_of_bounds")
            return
        if k == Kind.REHEARSAL_REQUEST and self.rehearsal is None:
            self.codec.reject("malformed")
            return
        self.codec.window.accept(msg.seq)
        self.last_rx = step
        if self.config_slot is not None and self.config_slot.acked_by(msg.ack):
            self.config_slot, self.config_acked = None, True
        if k == Kind.HELLO:
            self.peer, self.streaming = True, False
            self.queue.clear()
            self.stream_ack = self.rehearsal_ack = 0
            self._send(Kind.WELCOME, step, ack=msg.seq)
            if self.config is not None and not self.config_acked:
                # a HELLO says the edge has no session yet: a CONFIG sent before it could not
                # be taken (it names a session the edge did not know), so send it with the
                # WELCOME again and restart its backoff rather than wait out the backoff
                if self.config_slot is not None:
                    self.retries += 1
                self._send_config(step, self.retry0)
            return
        if not self.peer:
            return
        if k in (Kind.SUBSCRIBE, Kind.UNSUBSCRIBE):
            if msg.seq > self.stream_ack:  # the latest wins: a late older one changes nothing
                self.streaming, self.stream_ack = k == Kind.SUBSCRIBE, msg.seq
            self._send(Kind.ACK, step, ack=msg.seq)  # this request's own seq
        elif k in (Kind.REQUEST, Kind.STATE):
            if k == Kind.REQUEST:
                self.streaming = False  # a check means the edge is on its own
            state = msg.payload if msg.payload.size else None
            u = self.service.control(msg.step, state)
            self.last_control_step = max(self.last_control_step, msg.step)
            self._send(Kind.CONTROL, step, u, field_step=msg.step, ack=self.ack)
            self.served += 1
        elif k == Kind.READOUT and self.readiness is not None:
            ok = bool(self.readiness(msg.payload, msg.step))
            self._send(Kind.READY, step, [1.0 if ok else 0.0], field_step=msg.step,
                       ack=self.ack)
        elif k == Kind.REHEARSAL_REQUEST and msg.seq > self.rehearsal_ack:
            p = msg.payload.astype(np.int64)
            self.queue = deque(int(i) for f, c in zip(p[0::2], p[1::2], strict=True)
                               for i in range(f, f + c))
            self.rehearsal_ack = msg.seq

    def _send_config(self, step: int, backoff: int) -> None:
        seq = self._send(Kind.CONFIG, step, self.config, ack=self.ack)
        seqs = (self.config_slot.seqs if self.config_slot is not None else frozenset()) | {seq}
        self.config_slot = _Pending(Kind.CONFIG, seq, self.config, step + backoff, backoff,
                                    sent=step, seqs=seqs)

    def tick(self, step: int) -> None:
        """Stream u of ``step`` (model mode, when subscribed), one rehearsal sample per step, the
        CONFIG's resends, heartbeats; stop streaming to an edge silent for ten link timeouts (its
        heartbeats may be lost for a while; a HELLO or UNSUBSCRIBE says more).

        Parameters
        ----------
        step : int
        """
        if not self.peer:
            return
        if self.config_slot is not None and step >= self.config_slot.next_step:
            self.retries += 1
            self._send_config(step, min(2 * self.config_slot.backoff, self.retry_max))
        if self.last_rx is not None and step - self.last_rx > 10 * self.T_out:
            self.streaming = False  # a long-silent edge is gone: stop spending the radio
            self.queue.clear()
        svc = self.service
        if (self.streaming and svc.mode == "model" and step > self.last_control_step
                and 0 <= step < svc.n_steps):
            self._send(Kind.CONTROL, step, svc.u_ref[step], ack=self.ack)
            self.last_control_step = step
            self.served += 1
        if self.queue and self._rh_step != step:
            self._rh_step = step
            i = self.queue.popleft()
            S = self.rehearsal.shape[1]
            e, s = divmod(i, S)
            self._send(Kind.REHEARSAL, step, np.concatenate(([e, s], self.rehearsal[e, s])),
                       ack=self.rehearsal_ack)
        if self.last_tx is None or step - self.last_tx > self.H:
            self._send(Kind.HEARTBEAT_DOWN, step, ack=self.ack)

    def next_event(self, step: int) -> int:
        """The next step at which :meth:`tick` will send something unprompted.

        Parameters
        ----------
        step : int

        Returns
        -------
        int
        """
        if not self.peer:
            return 1 << 40
        svc = self.service
        if self.queue:
            return step
        if self.streaming and svc.mode == "model" and step < svc.n_steps:
            nxt = max(step, self.last_control_step + 1)
        else:
            nxt = (self.last_tx if self.last_tx is not None else step) + self.H + 1
        if self.config_slot is not None:
            nxt = min(nxt, max(step, self.config_slot.next_step))
        return nxt
