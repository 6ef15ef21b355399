"""The network transport: eclipse-zenoh in peer mode on explicit endpoints, lock-step.

Key expressions, per edge ``E``: ``neuroedge/E/up`` (edge -> cloud) and ``neuroedge/E/down``
(cloud -> edge). Every zenoh sample is one datagram of the protocol's format
(docs/protocol.md), sealed with the edge's key: a protocol datagram (:class:`Kind`) or one of
the transport's own frames (:class:`Frame`), which have their own sequence numbers and replay
window:

* PROBE (up) finds the cloud and opens a transport *epoch*: its session field is the edge's
  epoch, random per edge process. ATTACH (down) answers it with a fresh random nonce (its
  session field) and the cloud's scenario tables. The epoch is in force at the cloud once a
  CLOCK naming that nonce arrives; a replayed PROBE gets a nonce nobody can use, and a PROBE
  of an epoch already superseded is refused. The protocol's datagrams of an epoch are sealed
  with a key derived from the edge's key, the epoch and the nonce: those of an earlier epoch
  (a restarted edge's or cloud's) fail the tag of a later one.
* CLOCK (up, the header's step): the edge's clock has reached ``step``; the cloud handles
  what has arrived, runs its timers for ``step`` and answers DONE.
* DONE (down): the cloud is done with the header's step; its payload says its next
  unprompted event and its counters of rejected input.
* BYE (up): the edge is done; the cloud may exit.

Every receive path turns any bytes into a datagram for the protocol, a transport frame, or a
counted rejection; a frame that cannot be valid by its header costs no MAC, and a forged or
replayed protocol datagram never enters the traffic counters.

Lock-step: the clock frames make a run as fast as possible and deterministic; the fault model
is applied on the edge's side exactly as in the in-process transport, so both give the same
spikes, errors and bytes. Multicast scouting is off: peers find each other only through the
endpoints given.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import secrets
import struct
import time
import warnings
from collections import OrderedDict

import numpy as np

from neuroedge.errors import LinkError, NeuroedgeError
from neuroedge.link.faults import LinkFaults
from neuroedge.link.messages import LinkStats, MessageLog
from neuroedge.link.transport import Transport, fault_channels
from neuroedge.link.wire import (
    DONE_FIELDS,
    DOWN_KINDS,
    REASONS,
    UP_KINDS,
    Codec,
    Frame,
    FrameDims,
    ReplayWindow,
    pack_text,
    unpack_text,
)

_UP_KINDS = frozenset(int(k) for k in UP_KINDS)
_DOWN_KINDS = frozenset(int(k) for k in DOWN_KINDS)
_PROBE, _CLOCK, _BYE, _ATTACH, _DONE = (int(Frame.PROBE), int(Frame.CLOCK), int(Frame.BYE),
                                        int(Frame.ATTACH), int(Frame.DONE))
_UP_FRAMES = frozenset((_PROBE, _CLOCK, _BYE))
_DOWN_FRAMES = frozenset((_ATTACH, _DONE))
_EPOCH = struct.Struct("<II")
OPEN_STEP = -(1 << 31)  # the CLOCK that puts an epoch in force, before the edge's first step
#: datagrams whose tag fails that the edge checks while it waits for one step's DONE; the
#: datagrams beyond them in that wait are dropped unchecked (counted as ``flood``): the work
#: a flood costs a step is bounded, the transport's own frames are always checked
FLOOD_BUDGET = 256
_NO_CLOUD = ("no cloud answered on the zenoh link (is `neuroedge cloud serve` running on that "
             "endpoint?)")


class TransportWarning(UserWarning):
    """The transport could not do something at the end (close its session): the run's
    results stand."""


def frame_key(key: bytes) -> bytes:
    """The key of the transport's frames, derived from the edge's key.

    Parameters
    ----------
    key : bytes

    Returns
    -------
    bytes
    """
    return hmac.new(bytes(key), b"neuroedge/frames", hashlib.sha256).digest()


def epoch_key(key: bytes, epoch: int, nonce: int) -> bytes:
    """The key of the protocol's datagrams in the transport epoch (``epoch``, ``nonce``).

    Parameters
    ----------
    key : bytes
        The edge's key.
    epoch, nonce : int
        The edge's epoch (PROBE) and the cloud's nonce (ATTACH).

    Returns
    -------
    bytes
    """
    return hmac.new(bytes(key), b"neuroedge/epoch" + _EPOCH.pack(epoch, nonce),
                    hashlib.sha256).digest()


def _frame_codec(key: bytes, side: str, edge_id: int) -> Codec:
    """A codec of the transport's frames: no age check (the CLOCK is the clock itself)."""
    return Codec(frame_key(key), side, FrameDims(), edge_id, max_age=math.inf, skew=math.inf,
                 frames=True)


def _nonzero32() -> int:
    return secrets.randbits(32) or 1


def close_session(session) -> None:
    """Close a zenoh session; a failure (zenoh's close timing out under load) is a
    :class:`TransportWarning`, never an error: what the run wrote stands.

    Parameters
    ----------
    session : zenoh.Session
    """
    try:
        session.close()
    except Exception as exc:  # zenoh raises its own error type
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        warnings.warn(f"the zenoh session did not close cleanly: {text}", TransportWarning,
                      stacklevel=2)


class _Screen:
    """The protocol datagrams a receiver takes in before its endpoint sees them: format,
    edge id, kind and tag (:meth:`Codec.screen`), then a datagram already taken in this
    session (a replay) is refused too; what is refused is counted by the codec's reasons and
    never enters the traffic counters."""

    def __init__(self, window: int):
        self.size = int(window)
        self.windows: OrderedDict[int, ReplayWindow] = OrderedDict()

    def take(self, codec: Codec, data: bytes) -> bool:
        head = codec.screen(data)
        if head is None:
            return False
        sess, seq = head[4], head[5]
        w = self.windows.get(sess)
        if w is None:
            w = self.windows[sess] = ReplayWindow(self.size)
            if len(self.windows) > 4:  # the last few sessions only
                self.windows.popitem(last=False)
        if not w.fresh(seq):
            codec.reject("replay")
            return False
        w.accept(seq)
        return True


def free_port() -> int:
    """A free TCP port on the loopback interface.

    Returns
    -------
    int
    """
    import contextlib
    import socket

    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def check_endpoint(endpoint: str) -> str:
    """A zenoh endpoint ``tcp/HOST:PORT`` (or ``udp/...``), else a one-line error.

    Parameters
    ----------
    endpoint : str

    Returns
    -------
    str
    """
    proto, _, rest = str(endpoint).partition("/")
    host, _, port = rest.rpartition(":")
    if proto not in ("tcp", "udp") or not host or not port.isdigit() or not (
            0 < int(port) < 65536):
        raise NeuroedgeError(f"endpoint {endpoint!r}: expected tcp/HOST:PORT, e.g. "
                             "tcp/127.0.0.1:7447")
    return endpoint


def require_zenoh():
    """The ``zenoh`` module, or a one-line error naming the extra that installs it.

    Returns
    -------
    module

    Raises
    ------
    LinkError
        eclipse-zenoh is not installed.
    """
    try:
        import zenoh
    except ImportError:
        raise LinkError("the zenoh transport needs the zenoh extra (eclipse-zenoh): "
                        "pip install 'neuroedge[zenoh]'") from None
    return zenoh


def open_session(listen: str | None = None, connect: str | None = None, mode: str = "peer"):
    """A zenoh peer session listening on / connecting to explicit endpoints, no scouting.

    Parameters
    ----------
    listen, connect : str, optional
        Endpoints (``tcp/127.0.0.1:7447``).
    mode : {"peer", "router"}
        A router forwards between the peers connected to it (:mod:`neuroedge.link.wiretap`).

    Returns
    -------
    zenoh.Session
    """
    zenoh = require_zenoh()
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints",
                      f'["{check_endpoint(listen)}"]' if listen else "[]")
    conf.insert_json5("connect/endpoints",
                      f'["{check_endpoint(connect)}"]' if connect else "[]")
    try:
        return zenoh.open(conf)
    except Exception as exc:  # zenoh raises its own error type
        where = listen or connect
        raise LinkError(f"cannot open a zenoh session on {where}: "
                        f"{str(exc).splitlines()[0] if str(exc) else exc}") from None


def keys(edge_id: int) -> tuple[str, str]:
    """The up and down key expressions of edge ``edge_id``.

    Parameters
    ----------
    edge_id : int

    Returns
    -------
    tuple of str
    """
    return f"neuroedge/{edge_id}/up", f"neuroedge/{edge_id}/down"


class ZenohTransport(Transport):
    """The edge's side of the zenoh transport (lock-step).

    Parameters
    ----------
    connect : str
        The cloud's endpoint.
    faults : LinkFaults
    seed : int
    dt : float
    edge_id : int
    timeout_s : float
        How long to wait for the cloud's answer to a clock frame before the step is taken
        as silent (the cloud is gone); once it is, each step waits only 20 ms until the
        cloud answers again (a restarted cloud: the edge probes for it at every such step).
    session : zenoh.Session, optional
        An open session (default: a new one connected to ``connect``, closed by
        :meth:`close`; one given is the caller's to close, after the results are written).
    realtime : bool
        Real-time pacing: step ``s`` starts at ``epoch + (s - s0) dt`` of the wall clock (the
        edge waits for it); the edge waits for the cloud's answer to a clock frame at most
        ``realtime_wait`` of a step, and what arrives later is delivered at its next pump. A
        step the edge reaches more than one step late has overrun its budget (counted).
    realtime_wait : float
        The share of a step the edge waits for the cloud's answer (real time).
    key : bytes
        The edge's key.
    find_s : float, optional
        How long to look for the cloud at the start (default ``max(2 timeout_s, 1)``).
    """

    def __init__(self, connect: str, faults: LinkFaults, seed: int, dt: float,
                 edge_id: int = 0, timeout_s: float = 5.0, session=None,
                 realtime: bool = False, realtime_wait: float = 0.5, key: bytes = b"",
                 find_s: float | None = None):
        self.stats, self.log = LinkStats(), MessageLog()
        self.up, self.down = fault_channels(faults, seed, dt, self.stats, self.log)
        self.own_session = session is None
        self.key = bytes(key)
        self.frames = _frame_codec(self.key, "edge", edge_id)  # checks the key's length
        self.session = session or open_session(connect=connect)
        up_key, down_key = keys(edge_id)
        self.pub = self.session.declare_publisher(up_key)
        self.sub = self.session.declare_subscriber(down_key)
        self.timeout_s = float(timeout_s)
        self.cloud_next = 0
        self._late: list[bytes] = []
        self.cloud_silent_steps = 0  # steps the cloud did not answer (gone or restarting)
        self.cloud_counters = {"rejected": {}, "other_session": 0}  # as the cloud last said
        self.cloud_frames = {}  # the cloud's counters of rejected frames, as it last said
        self.cloud_scenario = None  # the shared tables of the cloud's scenario, if it says
        self.cloud_gone = False
        self.gone_wait_s = 0.02
        self.dt = float(dt)
        self.realtime = bool(realtime)
        self.realtime_wait = float(realtime_wait)
        self.rt_epoch: float | None = None  # wall time (monotonic) at which step rt_step0 starts
        self.rt_step0 = 0
        self.rt_last = None  # the last step pumped
        self.rt_steps = 0  # steps paced
        self.rt_overruns = 0  # steps reached more than one step after their start
        self.rt_overrun_max_s = 0.0
        self.rt_unanswered = 0  # clock frames the cloud had not answered within the wait
        self.rt_sent: dict[int, float] = {}  # step -> wall time its first clock frame left
        self.epoch = _nonzero32()  # this edge process's transport epoch
        self.nonce = 0  # the cloud's nonce of the epoch (0: none yet)
        self.attachments = 0  # epochs opened (a restarted cloud opens another)
        self.probe_seqs: set[int] = set()
        self.endpoint = None  # the protocol's endpoint (bind)
        self._screen = _Screen(64)
        self.frames_in = 0  # samples received on the down key
        self.frames_taken = 0  # of them: datagrams for the endpoint and valid frames
        self.frames_dropped = 0  # of them: rejected (counted by reason)
        self.frames.rejected["flood"] = 0  # over a step's budget of failed tags, unchecked
        self.flood_budget = FLOOD_BUDGET
        self._failed = 0  # failed tags in this step's wait
        self._wait_for_cloud(max(2 * self.timeout_s, 1.0) if find_s is None else find_s)

    # -- the epoch -----------------------------------------------------------------------------
    def bind(self, endpoint) -> None:
        """Seal and check the protocol's datagrams of ``endpoint`` (an
        :class:`~neuroedge.link.protocol.EdgeEndpoint`) with the epoch's key.

        Parameters
        ----------
        endpoint : EdgeEndpoint
        """
        self.endpoint = endpoint
        endpoint.codec.rekey(epoch_key(self.key, self.epoch, self.nonce))

    def _seal(self, frame: int, step: int = 0) -> bytes:
        session = self.epoch if frame == _PROBE else self.nonce
        data, seq = self.frames.seal(frame, session, step, step * self.dt)
        if frame == _PROBE:
            self.probe_seqs.add(seq)
            if len(self.probe_seqs) > 64:
                self.probe_seqs.discard(min(self.probe_seqs))
        return data

    def _wait_for_cloud(self, patience: float) -> None:
        """PROBE frames until the cloud answers (the peers may still be connecting)."""
        t_end = time.monotonic() + patience
        while time.monotonic() < t_end:
            self.pub.put(self._seal(_PROBE))
            if self._until_done(None, 0.2) is None:
                continue
            # the epoch is in force at the cloud with its first CLOCK, before any datagram
            self.pub.put(self._seal(_CLOCK, OPEN_STEP))
            if self._until_done(OPEN_STEP, max(t_end - time.monotonic(), 0.2)) is not None:
                self._answered_at = time.monotonic()
                return
        if self.pub.matching_status.matching:
            raise NeuroedgeError(f"a cloud is listening on the zenoh link but did not answer "
                                 f"within {patience:g} s: do the two sides hold the same key?")
        raise NeuroedgeError(_NO_CLOUD + f" (looked for {patience:g} s)")

    def _attach(self, msg) -> bool:
        """An authentic ATTACH: adopt its nonce if it answers one of this epoch's PROBEs;
        whether it did (else counted as a replay)."""
        p = msg.payload
        if msg.ack not in self.probe_seqs or int(p[0]) != self.epoch:
            self.frames.reject("replay")
            return False
        if msg.session != self.nonce:  # the cloud's first answer, or a restarted cloud's
            self.nonce = msg.session
            self.attachments += 1
            self.frames.window.reset()
            self.frames.window.accept(msg.seq)
            if self.endpoint is not None:
                self.bind(self.endpoint)
            try:
                said = json.loads(unpack_text(p[2:], int(p[1]))) if p[1] else None
            except (ValueError, UnicodeDecodeError, RecursionError):
                said = None  # the cloud's own text (authentic), not readable: not used
            if isinstance(said, dict):
                self.cloud_scenario = said.get("scenario")
        return True

    def _done(self, msg) -> None:
        v = msg.payload.tolist()
        named = dict(zip(DONE_FIELDS, v, strict=True))
        self._said_next = int(named["next"])
        self.cloud_counters = {"rejected": {r: int(named[r]) for r in REASONS},
                               "other_session": int(named["other_session"])}
        self.cloud_frames = {r: int(named[f"frame_{r}"]) for r in REASONS}
        self.cloud_frames["other_session"] = int(named["frame_other_session"])

    # -- receiving -------------------------------------------------------------------------
    def _take(self, data: bytes, out: list) -> int | None:
        """One sample from the down key: a datagram for the protocol (into ``out``), a
        frame handled, or a counted rejection. The step of a DONE, else None."""
        self.frames_in += 1
        kind = data[3] if len(data) > 3 else -1
        if kind in _DOWN_KINDS:
            if self.endpoint is None:
                self.frames.reject("malformed")  # no protocol before the endpoint exists
            elif self._failed >= self.flood_budget:
                self.frames.reject("flood")  # this step's budget of failed tags is spent
            else:
                codec = self.endpoint.codec
                bad = codec.rejected["bad_mac"]
                if self._screen.take(codec, data):
                    self.frames_taken += 1
                    out.append(data)
                    return None
                self._failed += codec.rejected["bad_mac"] - bad
        elif kind in _DOWN_FRAMES:
            msg = self.frames.check(data, 0.0, None if kind == _ATTACH else self.nonce)
            if msg is not None:
                if kind == _ATTACH:
                    ok = self._attach(msg)
                else:
                    self.frames.window.accept(msg.seq)
                    self._done(msg)
                    ok = True
                if ok:
                    self.frames_taken += 1
                    return msg.step if kind == _DONE else None
        else:
            self.frames.reject("malformed")
        self.frames_dropped += 1
        return None

    def _until_done(self, step: int | None, timeout: float, partial: bool = False):
        """The cloud's datagrams until its answer to the clock frame of ``step`` (``None``:
        an ATTACH answering a PROBE); None if it does not come within ``timeout``.
        ``partial`` (real time): the datagrams that came are kept in ``self._late`` for the
        caller; those still on the way are read at the next call."""
        out = []
        t_end = time.monotonic() + timeout
        nonce = self.nonce
        self._failed = 0
        while True:
            left = t_end - time.monotonic()
            if left <= 0:
                if partial:
                    self._late = out
                return None
            s = self.sub.try_recv()
            if s is None:
                time.sleep(min(5e-5, left))
                continue
            done = self._take(s.payload.to_bytes(), out)
            if self.nonce != nonce:
                if step is None:
                    return out
                nonce = self.nonce  # a restarted cloud attached: the clock again, to it
                self.pub.put(self._seal(_CLOCK, OPEN_STEP))
                self.pub.put(self._seal(_CLOCK, step))
            if done is not None and done == step:
                self.cloud_next = self._said_next
                return out

    def send_up(self, data, step, kind, seq):
        """Queue a datagram for the cloud (sent at the next :meth:`pump`).

        Parameters
        ----------
        data, step, kind, seq
            The datagram, its send step, kind and sequence number.
        """
        self.up.offer(data, step, kind, seq)

    def pump(self, step):
        """Send what is due, a clock frame, and collect the cloud's datagrams of ``step``.

        Parameters
        ----------
        step : int

        Returns
        -------
        tuple
            Datagrams for the edge, and the number sent to the cloud.
        """
        wait = self.gone_wait_s if self.cloud_gone else self.timeout_s
        if self.realtime:
            wait = min(wait, self._pace(step))
        n_up = 0
        for d in self.up.due(step):
            self.pub.put(d)
            n_up += 1
        self.rt_sent.setdefault(step, time.monotonic())
        if self.cloud_gone:
            self.pub.put(self._seal(_PROBE))  # a restarted cloud answers with a new nonce
        self.pub.put(self._seal(_CLOCK, step))
        # a cloud that did not answer is waited for briefly until it answers again
        got = self._until_done(step, wait, partial=self.realtime)
        if got is None and self.realtime and (
                time.monotonic() - self._answered_at <= self.timeout_s):
            # not answered within this step's wait: what came is delivered now, the rest at
            # the next pump (real time never waits for a slow cloud)
            self.rt_unanswered += 1
            got, self._late = self._late, []
            self.cloud_next = step + 1
        elif got is None:
            self.cloud_silent_steps += 1
            self.cloud_gone = True
            self.cloud_next = step + 1
            got, self._late = self._late, []
        else:
            self.cloud_gone = False
            self._answered_at = time.monotonic()
        for d in got:
            self.down.offer(d, step, d[3], struct.unpack_from("<I", d, 10)[0])
        return self.down.due(step), n_up
    def _pace(self, step: int) -> float:
        """Real time: wait for the start of ``step``; count an overrun if it is more than a
        step past; the time left to wait for the cloud's answer (s)."""
        now = time.monotonic()
        if self.rt_epoch is None:
            self.rt_epoch, self.rt_step0 = now, step
        start = self.rt_epoch + (step - self.rt_step0) * self.dt
        if step != self.rt_last:
            self.rt_last = step
            self.rt_steps += 1
            late = now - start
            if late > self.dt:
                self.rt_overruns += 1
                self.rt_overrun_max_s = max(self.rt_overrun_max_s, late)
        if now < start:
            time.sleep(start - now)
        return max(start + self.realtime_wait * self.dt - time.monotonic(), 0.0)

    def wall_latency(self, step: int) -> float | None:
        """Real time: the wall time since the first clock frame of ``step`` left (the
        cloud's cue for the u of that step), None in lock-step.

        Parameters
        ----------
        step : int

        Returns
        -------
        float or None
        """
        if not self.realtime:
            return None
        t = self.rt_sent.get(step)
        return None if t is None else time.monotonic() - t

    def realtime_summary(self) -> dict:
        """Real time: pacing counters for ``summary.json`` (empty in lock-step).

        Returns
        -------
        dict
        """
        if not self.realtime:
            return {}
        return {"realtime": True, "realtime_steps": self.rt_steps,
                "realtime_overruns": self.rt_overruns,
                "realtime_overrun_max_s": self.rt_overrun_max_s,
                "realtime_unanswered_steps": self.rt_unanswered}

    def next_event(self, step):
        """The next step at which the cloud or the wire has something.

        Parameters
        ----------
        step : int

        Returns
        -------
        int
        """
        nxt = self.cloud_next
        a = self.down.next_arrival()
        if a is not None:
            nxt = min(nxt, a)
        return max(nxt, step)

    def frame_summary(self) -> dict:
        """The transport's counters for ``summary.json``: frames received on the down key,
        taken, rejected (by reason, the edge's and, as it last said, the cloud's).

        Returns
        -------
        dict
        """
        mine = dict(self.frames.rejected, other_session=self.frames.other_session)
        return {"link_frames_in": self.frames_in, "link_frames_taken": self.frames_taken,
                "link_frames_dropped": self.frames_dropped, "link_frames_rejected": mine,
                "link_frames_rejected_cloud": dict(self.cloud_frames),
                "link_epochs": self.attachments}

    def close(self):
        """Say goodbye to the cloud (BYE) and close the session if it is this transport's (a
        failure to close is a :class:`TransportWarning`)."""
        try:
            if self.nonce:
                self.pub.put(self._seal(_BYE))
                time.sleep(0.05)
        finally:
            if self.own_session:
                close_session(self.session)


def _bounded(v) -> float:
    return float(min(int(v), 1 << 53))


class _EdgeServer:
    """The cloud's side of one edge's link on a zenoh session: the edge's frames in, the
    cloud's out; a fresh :class:`~neuroedge.link.protocol.CloudEndpoint` for each transport
    epoch (a restarted edge is served at once)."""

    def __init__(self, session, edge_id: int, make, scenario: dict | None = None,
                 realtime: bool = False):
        up_key, down_key = keys(edge_id)
        self.pub = session.declare_publisher(down_key)
        self.sub = session.declare_subscriber(up_key)
        self.make = make
        self.cloud = make(self._send)
        self.key = self.cloud.codec.key
        self.edge_id = int(edge_id)
        self.frames = _frame_codec(self.key, "cloud", edge_id)
        text = b"" if scenario is None else json.dumps({"scenario": scenario}).encode()
        self.text, self.text_len = pack_text(text), len(text)
        self.epoch: tuple[int, int] | None = None  # (edge epoch, nonce) in force
        self.pending: OrderedDict[int, int] = OrderedDict()  # edge epoch -> nonce offered
        self.retired: set[int] = set()  # edge epochs superseded: their PROBEs are refused
        self.before = dict.fromkeys((*REASONS, "other_session"), 0)  # earlier epochs' counts
        self.screen = _Screen(self.cloud.codec.window.size)
        self.datagrams: list[bytes] = []  # taken since the last CLOCK
        self.step = -(1 << 62)
        self.steps = self.frames_in = self.taken = self.dropped = self.epochs = 0
        self.n_datagrams = 0
        self.done = False
        self.realtime = realtime
        self.arrivals: list[float] = []  # real time: wall time of each clock frame
        self.work: list[float] = []  # real time: the cloud's time per clock frame

    def _send(self, data, step, kind, seq):
        self.pub.put(data)

    def counters(self) -> dict:
        """Protocol rejections of every epoch so far, by reason, and of another session."""
        c = self.cloud.codec
        out = {r: self.before[r] + c.rejected[r] for r in REASONS}
        out["other_session"] = self.before["other_session"] + c.other_session
        return out

    def _open_epoch(self, epoch: int, nonce: int) -> None:
        if self.epoch is not None:
            self.retired.add(self.epoch[0])
            for k, v in self.counters().items():
                self.before[k] = v
            self.cloud = self.make(self._send)
        self.cloud.codec.rekey(epoch_key(self.key, epoch, nonce))
        self.epoch = (epoch, nonce)
        self.pending.pop(epoch, None)
        self.screen = _Screen(self.cloud.codec.window.size)
        self.datagrams.clear()
        self.frames.window.reset()
        self.step = -(1 << 62)
        self.epochs += 1

    def take(self, data: bytes) -> None:
        """One sample from the up key: a datagram for the endpoint, a frame handled, or a
        counted rejection."""
        self.frames_in += 1
        kind = data[3] if len(data) > 3 else -1
        if self._take(kind, data):
            self.taken += 1
        else:
            self.dropped += 1

    def _take(self, kind: int, data: bytes) -> bool:
        if kind in _UP_KINDS:
            if not self.screen.take(self.cloud.codec, data):
                return False
            self.n_datagrams += 1
            self.datagrams.append(data)  # handled at the step of the CLOCK that follows
            return True
        if kind not in _UP_FRAMES:
            self.frames.reject("malformed")
            return False
        head = self.frames.screen(data)
        if head is None:
            return False
        sess, seq, step, t = head[4], head[5], head[7], head[8]
        if kind == _PROBE:
            return self._probe(sess, seq)
        if self.epoch is not None and sess == self.epoch[1]:
            if not self.frames.window.fresh(seq):
                self.frames.reject("replay")
                return False
        elif sess in self.pending.values():  # the edge answers the nonce offered: a new epoch
            self._open_epoch(next(e for e, n in self.pending.items() if n == sess), sess)
        else:
            self.frames.other_session += 1  # another epoch's frame, or a replay of one
            return False
        if not math.isfinite(t) or (kind == _CLOCK and step < self.step):
            # the edge's clock never goes back within an epoch
            self.frames.reject("stale")
            return False
        self.frames.window.accept(seq)
        if kind == _BYE:
            self.done = True
        else:
            self._clock(step)
        return True

    def _probe(self, epoch: int, seq: int) -> bool:
        if epoch in self.retired or epoch == 0:
            self.frames.reject("replay")  # an edge process that is gone
            return False
        if self.epoch is not None and epoch == self.epoch[0]:
            nonce = self.epoch[1]  # the edge in force probing again: the same nonce
        else:
            nonce = self.pending.get(epoch)
            if nonce is None:
                nonce = self.pending[epoch] = _nonzero32()
                if len(self.pending) > 8:  # a bounded number of offers outstanding
                    self.pending.popitem(last=False)
        payload = np.concatenate(([float(epoch), float(self.text_len)], self.text))
        data, _ = self.frames.seal(_ATTACH, nonce, 0, 0.0, payload, ack=seq)
        self.pub.put(data)
        return True

    def _clock(self, t: int) -> None:
        t0 = time.monotonic()
        self.step = t
        cloud = self.cloud
        for d in self.datagrams:
            cloud.receive(d, t)
        self.datagrams.clear()
        cloud.tick(t)
        self.steps += 1
        c = self.counters()
        f = self.frames
        vals = [cloud.next_event(t + 1), *(c[r] for r in REASONS), c["other_session"],
                *(f.rejected[r] for r in REASONS), f.other_session]
        data, _ = f.seal(_DONE, self.epoch[1], t, t * cloud.dt,
                         np.array([_bounded(v) for v in vals]))
        self.pub.put(data)
        if self.realtime:
            self.arrivals.append(t0)
            self.work.append(time.monotonic() - t0)

    def poll(self) -> int:
        """Take what has arrived; the number of samples taken."""
        n = 0
        while not self.done:
            s = self.sub.try_recv()
            if s is None:
                break
            n += 1
            self.take(s.payload.to_bytes())
        return n

    def report(self) -> dict:
        """Counters for ``cloud serve --report``.

        Returns
        -------
        dict
        """
        return {"steps": self.steps, "epochs": self.epochs, "frames_in": self.frames_in,
                "frames_taken": self.taken, "frames_dropped": self.dropped,
                "sent": self.cloud.codec.seq,
                "messages_rejected": self.counters(),
                "frames_rejected": dict(self.frames.rejected,
                                        other_session=self.frames.other_session)}


def _serve(edges: dict, idle_s: float) -> None:
    """Poll every edge's server until each has said goodbye, or ``idle_s`` without a sample."""
    last = time.monotonic()
    while not all(ed.done for ed in edges.values()):
        if sum(ed.poll() for ed in edges.values()):
            last = time.monotonic()
        elif time.monotonic() - last > idle_s:
            break
        else:
            time.sleep(5e-5)


def serve(endpoint_cloud, listen: str, edge_id: int = 0, session=None, idle_s: float = 60.0,
          log=None, realtime: bool = False, scenario: dict | None = None) -> dict:
    """Serve one edge over zenoh until it says goodbye (BYE) or is silent ``idle_s``; a
    restarted edge (a new epoch) is served at once.

    Parameters
    ----------
    endpoint_cloud : callable
        ``endpoint_cloud(send) -> CloudEndpoint``.
    listen : str
        The endpoint to listen on.
    edge_id : int
    session : zenoh.Session, optional
    idle_s : float
    log : callable, optional
    realtime : bool
        The edge paces in real time: the cloud (clocked by the edge's frames in both modes)
        also records the wall-clock interval between clock frames and its own time per frame,
        and logs their median and 99th percentile at the end.
    scenario : dict, optional
        The shared tables of the cloud's scenario
        (:func:`~neuroedge.sim.link_setup.scenario_fingerprint`), said in the answer to the
        edge's PROBE: an edge of another scenario refuses to run.

    Returns
    -------
    dict
        ``steps`` (clock frames answered), ``epochs`` opened, ``frames_in`` and
        ``frames_taken`` (samples received, and of them taken), ``sent`` (datagrams),
        ``messages_rejected`` and ``frames_rejected`` (by reason).
    """
    own = session is None
    session = session or open_session(listen=listen)
    ed = _EdgeServer(session, edge_id, endpoint_cloud, scenario, realtime)
    try:
        _serve({edge_id: ed}, idle_s)
    finally:
        if own:
            close_session(session)
    if log:
        log(f"served {ed.steps} clock frames")
        if realtime and len(ed.arrivals) > 1:
            gap, w = np.diff(ed.arrivals) * 1e3, np.asarray(ed.work) * 1e3
            log(f"real time: a clock frame every {np.median(gap):.2f} ms (median; p99 "
                f"{np.percentile(gap, 99):.2f} ms, steps the edge skipped included); the "
                f"cloud's time per frame {np.median(w):.3f} ms (p99 {np.percentile(w, 99):.3f})")
    return ed.report()


def serve_many(makers: dict, listen: str, session=None, idle_s: float = 60.0,
               scenario: dict | None = None) -> dict:
    """Serve several edges at once over one zenoh session (one cloud, one loop): each edge
    ``E`` on its own key expressions with its own :class:`CloudEndpoint` and key.

    Parameters
    ----------
    makers : dict
        ``edge_id -> make(send) -> CloudEndpoint``.
    listen : str
    session : zenoh.Session, optional
    idle_s : float
        Exit when every edge has said goodbye, or after this long without a frame.
    scenario : dict, optional
        The shared tables of the edges' scenario (as :func:`serve`).

    Returns
    -------
    dict
        ``frames`` and ``datagrams`` handled, ``cpu_s`` (process time of the loop),
        ``wall_s``, per edge ``steps`` (clock frames answered) and ``sent`` (datagrams).
    """
    own = session is None
    session = session or open_session(listen=listen)
    edges = {e: _EdgeServer(session, e, make, scenario) for e, make in makers.items()}
    cpu0, wall0 = time.process_time(), time.perf_counter()
    try:
        _serve(edges, idle_s)
    finally:
        if own:
            close_session(session)
    return {"frames": sum(ed.frames_in for ed in edges.values()),
            "datagrams": sum(ed.n_datagrams for ed in edges.values()),
            "cpu_s": time.process_time() - cpu0, "wall_s": time.perf_counter() - wall0,
            "steps": {e: ed.steps for e, ed in edges.items()},
            "sent": {e: ed.cloud.codec.seq for e, ed in edges.items()}}
