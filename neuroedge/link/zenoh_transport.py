"""The network transport: eclipse-zenoh in peer mode on explicit endpoints, lock-step.

Key expressions, per edge ``E``: ``neuroedge/E/up`` (edge -> cloud) and ``neuroedge/E/down``
(cloud -> edge). Every zenoh sample is one frame: a one-byte tag then its body.

* ``D`` + datagram: a protocol datagram (docs/protocol.md), the only frames counted as traffic.
* ``T`` + step (i64): the edge's clock has reached ``step``; the cloud handles what has
  arrived, runs its timers for ``step`` and answers ``E``.
* ``E`` + step (i64) + next (i64) [+ JSON]: the cloud is done with ``step``; its next
  unprompted event is at step ``next``. When its counters of rejected datagrams changed, the
  JSON ``{"rejected": {reason: n}, "other_session": n}`` follows (the summary's
  ``messages_rejected_cloud``, as in one process).
* ``B``: the edge is done; the cloud may exit.

Lock-step: the clock frames make a run as fast as possible and deterministic; the fault model
is applied on the edge's side exactly as in the in-process transport, so both give the same
spikes, errors and bytes. Multicast scouting is off: peers find each other only through the
endpoints given.
"""

from __future__ import annotations

import json
import struct
import time

from neuroedge.errors import LinkError, NeuroedgeError
from neuroedge.link.faults import LinkFaults
from neuroedge.link.messages import LinkStats, MessageLog
from neuroedge.link.transport import Transport, fault_channels
from neuroedge.link.wire import _HEADER

_STEP = struct.Struct("<q")
_DONE = struct.Struct("<qq")


def _done_frame(t: int, nxt: int, cloud, sent: list) -> bytes:
    """The ``E`` frame for step ``t``; the cloud's counters follow when they changed since
    the last frame (``sent``: the last counters sent, a one-element list)."""
    counts = {"rejected": dict(cloud.rejected), "other_session": int(cloud.codec.other_session)}
    if counts == sent[0]:
        return b"E" + _DONE.pack(t, nxt)
    sent[0] = counts
    return b"E" + _DONE.pack(t, nxt) + json.dumps(counts).encode()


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


def open_session(listen: str | None = None, connect: str | None = None):
    """A zenoh peer session listening on / connecting to explicit endpoints, no scouting.

    Parameters
    ----------
    listen, connect : str, optional
        Endpoints (``tcp/127.0.0.1:7447``).

    Returns
    -------
    zenoh.Session
    """
    zenoh = require_zenoh()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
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
        cloud answers again (a restarted cloud).
    session : zenoh.Session, optional
        An open session (default: a new one connected to ``connect``).
    realtime : bool
        Real-time pacing: step ``s`` starts at ``epoch + (s - s0) dt`` of the wall clock (the
        edge waits for it); the edge waits for the cloud's answer to a clock frame at most
        ``realtime_wait`` of a step, and what arrives later is delivered at its next pump. A
        step the edge reaches more than one step late has overrun its budget (counted).
    realtime_wait : float
        The share of a step the edge waits for the cloud's answer (real time).
    """

    def __init__(self, connect: str, faults: LinkFaults, seed: int, dt: float,
                 edge_id: int = 0, timeout_s: float = 5.0, session=None,
                 realtime: bool = False, realtime_wait: float = 0.5):
        self.stats, self.log = LinkStats(), MessageLog()
        self.up, self.down = fault_channels(faults, seed, dt, self.stats, self.log)
        self.session = session or open_session(connect=connect)
        up_key, down_key = keys(edge_id)
        self.pub = self.session.declare_publisher(up_key)
        self.sub = self.session.declare_subscriber(down_key)
        self.timeout_s = float(timeout_s)
        self.cloud_next = 0
        self._late: list[bytes] = []
        self.cloud_silent_steps = 0  # steps the cloud did not answer (gone or restarting)
        self.cloud_counters = {"rejected": {}, "other_session": 0}  # as the cloud last said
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
        self._wait_for_cloud(patience=max(2 * self.timeout_s, 1.0))

    def _wait_for_cloud(self, patience: float = 10.0) -> None:
        """Clock frames until the cloud answers (the peers may still be connecting)."""
        t_end = time.monotonic() + patience
        while time.monotonic() < t_end:
            self.pub.put(b"T" + _STEP.pack(-(1 << 62)))
            if self._until_done(-(1 << 62), 0.2) is not None:
                self._answered_at = time.monotonic()
                return
        raise NeuroedgeError("no cloud answered on the zenoh link (is `neuroedge cloud serve` "
                             "running on that endpoint?)")

    def _until_done(self, step: int, timeout: float, partial: bool = False):
        """The cloud's datagrams until its answer to the clock frame of ``step``; None if it
        does not come within ``timeout``. ``partial`` (real time): the datagrams that came are
        kept in ``self._late`` for the caller; those still on the way are read at the next
        call."""
        out = []
        t_end = time.monotonic() + timeout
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
            frame = s.payload.to_bytes()
            tag = frame[:1]
            if tag == b"D":
                out.append(frame[1:])
            elif tag == b"E":
                done, nxt = _DONE.unpack_from(frame, 1)
                if len(frame) > 1 + _DONE.size:
                    said = json.loads(frame[1 + _DONE.size:])
                    if "rejected" in said:
                        self.cloud_counters = said
                    if "scenario" in said:
                        self.cloud_scenario = said["scenario"]
                if done == step:
                    self.cloud_next = nxt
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
            self.pub.put(b"D" + d)
            n_up += 1
        self.rt_sent.setdefault(step, time.monotonic())
        self.pub.put(b"T" + _STEP.pack(step))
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
            if len(d) >= _HEADER.size:
                kind, seq = d[3], struct.unpack_from("<I", d, 10)[0]
            else:
                kind, seq = 0, 0
            self.down.offer(d, step, kind, seq)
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

    def close(self):
        """Say goodbye to the cloud and close the session."""
        try:
            self.pub.put(b"B")
            time.sleep(0.05)
        finally:
            self.session.close()


def _probe_answer(t: int, scenario: dict | None) -> bytes:
    """The answer to the edge's first clock frame (the cloud is there): with the shared tables
    of the cloud's scenario when it has them, for the edge to check."""
    tail = b"" if scenario is None else json.dumps({"scenario": scenario}).encode()
    return b"E" + _DONE.pack(t, 0) + tail


def serve(endpoint_cloud, listen: str, edge_id: int = 0, session=None, idle_s: float = 60.0,
          log=None, realtime: bool = False, scenario: dict | None = None) -> int:
    """Serve one edge over zenoh until it says goodbye (``B``) or is silent ``idle_s``.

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
        edge's first clock frame: an edge of another scenario refuses to run.

    Returns
    -------
    int
        Clock frames answered.
    """
    own = session is None
    session = session or open_session(listen=listen)
    up_key, down_key = keys(edge_id)
    pub = session.declare_publisher(down_key)
    sub = session.declare_subscriber(up_key)
    cloud = endpoint_cloud(lambda data, step, kind, seq: pub.put(b"D" + data))
    step, answered, sent = 0, 0, [None]
    pending: list[bytes] = []
    arrivals: list[float] = []  # real time: wall time of each clock frame
    work: list[float] = []  # real time: the cloud's time per clock frame
    last = time.monotonic()
    try:
        while True:
            s = sub.try_recv()
            if s is None:
                if time.monotonic() - last > idle_s:
                    break
                time.sleep(5e-5)
                continue
            last = time.monotonic()
            frame = s.payload.to_bytes()
            tag = frame[:1]
            if tag == b"D":
                pending.append(frame[1:])  # sent at the step of the clock frame that follows
            elif tag == b"T":
                (t,) = _STEP.unpack_from(frame, 1)
                if t > -(1 << 61):
                    step = t
                    for d in pending:
                        cloud.receive(d, step)
                    pending.clear()
                    cloud.tick(step)
                    pub.put(_done_frame(t, cloud.next_event(step + 1), cloud, sent))
                else:
                    pub.put(_probe_answer(t, scenario))
                answered += 1
                if realtime and t > -(1 << 61):
                    arrivals.append(last)
                    work.append(time.monotonic() - last)
            elif tag == b"B":
                break
    finally:
        if own:
            session.close()
    if log:
        log(f"served {answered} clock frames")
        if realtime and len(arrivals) > 1:
            import numpy as np

            gap, w = np.diff(arrivals) * 1e3, np.asarray(work) * 1e3
            log(f"real time: a clock frame every {np.median(gap):.2f} ms (median; p99 "
                f"{np.percentile(gap, 99):.2f} ms, steps the edge skipped included); the "
                f"cloud's time per frame {np.median(w):.3f} ms (p99 {np.percentile(w, 99):.3f})")
    return answered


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
        ``wall_s``, per edge ``steps`` (clock frames answered).
    """
    own = session is None
    session = session or open_session(listen=listen)
    edges = {}
    for e, make in makers.items():
        up_key, down_key = keys(e)
        pub = session.declare_publisher(down_key)
        edges[e] = {"sub": session.declare_subscriber(up_key), "pub": pub,
                    "cloud": make(lambda data, step, kind, seq, pub=pub: pub.put(b"D" + data)),
                    "pending": [], "step": 0, "steps": 0, "done": False, "sent": [None]}
    frames = datagrams = 0
    last = time.monotonic()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    try:
        while not all(ed["done"] for ed in edges.values()):
            busy = False
            for ed in edges.values():
                while True:
                    s = ed["sub"].try_recv()
                    if s is None:
                        break
                    busy = True
                    frames += 1
                    frame = s.payload.to_bytes()
                    tag = frame[:1]
                    if tag == b"D":
                        ed["pending"].append(frame[1:])
                        datagrams += 1
                    elif tag == b"T":
                        (t,) = _STEP.unpack_from(frame, 1)
                        if t > -(1 << 61):
                            ed["step"] = t
                            for d in ed["pending"]:
                                ed["cloud"].receive(d, t)
                            ed["pending"].clear()
                            ed["cloud"].tick(t)
                            nxt = ed["cloud"].next_event(t + 1)
                            ed["steps"] += 1
                            ed["pub"].put(_done_frame(t, nxt, ed["cloud"], ed["sent"]))
                        else:
                            ed["pub"].put(_probe_answer(t, scenario))
                    elif tag == b"B":
                        ed["done"] = True
            if busy:
                last = time.monotonic()
            elif time.monotonic() - last > idle_s:
                break
            else:
                time.sleep(5e-5)
    finally:
        if own:
            session.close()
    return {"frames": frames, "datagrams": datagrams, "cpu_s": time.process_time() - cpu0,
            "wall_s": time.perf_counter() - wall0,
            "steps": {e: ed["steps"] for e, ed in edges.items()},
            "sent": {e: ed["cloud"].codec.seq for e, ed in edges.items()}}
