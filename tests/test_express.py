"""The in-process link's express path (:mod:`neuroedge.link.express`) against the reference it
replaces: the same link driven datagram by datagram (``InProcessLink.express = False``), every
datagram sealed and checked. Compared after every call: the call's output and every state
either end, both fault channels and the link keep (sequence numbers, replay windows, timers,
counters, the message log, the bytes in flight, the random streams)."""

from __future__ import annotations

from collections import deque
from dataclasses import is_dataclass

import numpy as np
import pytest

import neuroedge as ne
from neuroedge.link import CloudService, InProcessLink, LinkFaults, LinkParams
from neuroedge.link.inprocess import LinkSetup
from neuroedge.link.messages import MessageLog
from neuroedge.link.wire import Dims, Kind, ReplayWindow

DT = 0.01
_SKIP = {"_send_cb", "clock", "service", "key", "_mac", "dims", "params", "faults", "rng",
         "stats", "log", "transport", "edge", "cloud", "tap", "rehearsal", "express",
         "process"}


def _norm(v):
    """A value in a form == compares exactly (arrays by dtype, shape and bytes)."""
    if isinstance(v, np.ndarray):
        return ("nd", v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, np.generic):
        return ("np", repr(v.item()))
    if isinstance(v, float):
        return ("f", repr(v))
    if isinstance(v, dict):
        return ("d", sorted((repr(k), _norm(x)) for k, x in v.items()))
    if isinstance(v, list | tuple | deque):
        return ("l", [_norm(x) for x in v])
    if isinstance(v, set | frozenset):
        return ("s", sorted(repr(x) for x in v))
    if isinstance(v, ReplayWindow) or is_dataclass(v) and not isinstance(v, type):
        return ("o", type(v).__name__, _state(v))
    if hasattr(v, "window") and hasattr(v, "seal"):  # a Codec
        return ("codec", _state(v))
    return v


def _state(obj) -> dict:
    return {k: _norm(x) for k, x in vars(obj).items() if k not in _SKIP and not callable(x)}


def snapshot(link: InProcessLink) -> dict:
    tr = link.transport
    return {
        "link": _state(link), "edge": _state(link.edge), "cloud": _state(tr.cloud),
        "up": _state(tr.up), "down": _state(tr.down),
        "faults": (_state(tr.up.process), _state(tr.down.process)),
        "rng": (repr(tr.up.rng.bit_generator.state), repr(tr.down.rng.bit_generator.state)),
        "stats": tr.stats.as_dict(), "log": link.log.table().tobytes(),
    }


def _pair(seed: int, faults: LinkFaults, params: LinkParams, u_max: float, n_steps: int):
    rng = np.random.default_rng(seed)
    u_ref = rng.normal(0.0, 1.0, (n_steps, 2))
    B = np.array([[0.0, 0.0], [1.0, 0.5]])
    links = []
    for express in (False, True):
        cloud = CloudService(lambda x, t: np.zeros(2), np.eye(2), B * DT, [1.0, 0.0], DT,
                             n_steps)
        cloud.u_ref = u_ref.copy()  # a teacher that moves, some of it out of bounds
        setup = LinkSetup(params, Dims(nx=2, m=2, u_max=u_max), bytes(range(32)))
        link = InProcessLink(cloud, faults, seed=seed, setup=setup)
        link.express = express
        links.append(link)
    return links


def _script(rng: np.random.Generator, n_steps: int):
    """Calls the closed loop makes: blocks of teaching, checks, blocks on its own."""
    s = 0
    yield ("open", -int(rng.integers(1, 30)))
    while s < n_steps - 1:
        kind = rng.choice(["teach", "check", "alone", "one"], p=[0.45, 0.2, 0.2, 0.15])
        n = int(rng.integers(1, 400 if kind == "teach" else 60))
        n1 = min(s + n, n_steps)
        if kind == "teach":
            yield ("subscribe", s)
            yield ("stream", s, n1)
            yield ("unsubscribe", n1)
        elif kind == "check":
            yield ("request", s)
        elif kind == "one":
            yield ("stream", s, min(s + 1, n_steps))
        else:
            yield ("discard", s, n1)
        s = n1
    yield ("close",)


def _call(link, op):
    if op[0] == "open":
        return link.open(op[1])
    if op[0] == "subscribe":
        return link.subscribe(op[1], op[1] * DT)
    if op[0] == "unsubscribe":
        return link.unsubscribe(op[1], op[1] * DT)
    if op[0] == "stream":
        return link.stream(op[1], op[2], op[1] * DT, DT)
    if op[0] == "request":
        return link.request(op[1], op[1] * DT, arrival_t=(op[1] + 2) * DT)
    if op[0] == "discard":
        return link.discard(op[1], op[2], DT)
    return link.close()


FAULTS = [
    LinkFaults(),
    LinkFaults(loss=0.1),
    LinkFaults(loss=0.3, latency_steps=3),
    LinkFaults(latency_steps=1, outages=((2.0, 2.6), (5.0, 9.0))),  # long: the link is lost
    LinkFaults(loss=0.7, latency_steps=12),  # the cloud stops streaming to a silent edge
    LinkFaults(loss=0.05, latency_steps=40, outages=((3.0, 3.05),)),
    LinkFaults(burst_fraction=0.2, burst_length=8, burst_loss=0.9, loss=0.02,
               latency_steps=2),  # burst loss
    LinkFaults(duplicate=0.05, reorder=0.05, reorder_steps=4, latency_steps=1),
    LinkFaults(loss=0.3, latency_steps=20, outages=((2.0, 3.0),), burst_fraction=0.1,
               burst_length=20, duplicate=0.02, reorder=0.02),  # all at once
]
PARAMS = [
    LinkParams(),
    LinkParams(heartbeat_s=0.05, timeout_s=0.2, hold_s=0.0),
    LinkParams(heartbeat_s=0.02, timeout_s=0.05, max_age_s=0.025, hold_s=0.1,
               replay_window=8),  # latency above max_age: stale datagrams
]


@pytest.mark.parametrize("fi", range(len(FAULTS)))
@pytest.mark.parametrize("pi", range(len(PARAMS)))
def test_express_is_the_datagram_path(fi, pi):
    """Every call's output and every state, after every call, on random scripts."""
    for seed in range(3):
        n_steps = 1500
        ref, fast = _pair(seed, FAULTS[fi], PARAMS[pi], [np.inf, 2.5, 1.5][seed], n_steps)
        for op in _script(np.random.default_rng([fi, pi, seed]), n_steps):
            a, b = _call(ref, op), _call(fast, op)
            if isinstance(a, tuple):
                for x, y in zip(a, b, strict=True):
                    np.testing.assert_array_equal(x, y, err_msg=str(op))
            else:
                assert _norm(a) == _norm(b), op
            sa, sb = snapshot(ref), snapshot(fast)
            for k in sa:
                assert sa[k] == sb[k], (op, k)


@pytest.mark.parametrize("what", ["stale", "silent"])
def test_express_rare_branches(what):
    """What ends a block only rarely, made to happen (and checked that it did): CONTROLs
    stale by an ulp (``now - t`` of a 3-step latency is 0.03 plus or minus one, ``max_age``
    0.03), and the cloud's stop after ten link timeouts without a heartbeat (the up channel
    made to lose almost everything while u still arrives)."""
    seen = 0
    for seed in range(3):
        if what == "stale":
            ref, fast = _pair(seed, LinkFaults(latency_steps=3), LinkParams(max_age_s=0.03),
                              np.inf, 3000)
            ops = list(_script(np.random.default_rng([9, seed]), 3000))
        else:
            ref, fast = _pair(seed, LinkFaults(loss=0.01), LinkParams(), np.inf, 5000)
            ops = [("open", -5), ("subscribe", 0), ("stream", 0, 200), ("deaf",),
                   ("stream", 200, 5000), ("close",)]
        stops = []
        tick = ref.transport.cloud.tick

        def watch(step, c=ref.transport.cloud, tick=tick, stops=stops):
            was = c.streaming
            tick(step)
            stops.append(was and not c.streaming)

        ref.transport.cloud.tick = watch
        for op in ops:
            if op == ("deaf",):
                for link in (ref, fast):
                    link.transport.up.process.loss = 0.98
                continue
            a, b = _call(ref, op), _call(fast, op)
            if isinstance(a, tuple):
                for x, y in zip(a, b, strict=True):
                    np.testing.assert_array_equal(x, y, err_msg=str(op))
            assert snapshot(ref) == snapshot(fast), op
        seen += ref.edge.rejected["stale"] if what == "stale" else sum(stops)
    assert seen > 0


@pytest.mark.parametrize("faults, steps", [
    (LinkFaults(loss=0.1, latency_steps=2), range(6)),
    (LinkFaults(burst_fraction=0.1, burst_length=20, latency_steps=2), range(6)),
    # copies and hold-backs: datagram by datagram throughout
    (LinkFaults(duplicate=0.05, reorder=0.05, latency_steps=2), [5000])])
def test_express_takes_the_steady_stream(faults, steps):
    """The express path is taken (the test above would pass if it never were): a long
    stream is one block (bursts included), not 5,000 datagram steps; with copies and
    hold-backs it is not taken at all."""
    ref, fast = _pair(0, faults, LinkParams(), np.inf, 6000)
    for link in (ref, fast):
        link.open(-5)
        link.subscribe(0, 0.0)
    calls = []
    fast._stream_step = lambda s, *a, _f=fast._stream_step: (calls.append(s), _f(s, *a))[1]
    u_ref, ok_ref = ref.stream(0, 5000, 0.0, DT)
    u, ok = fast.stream(0, 5000, 0.0, DT)
    np.testing.assert_array_equal(u, u_ref)
    np.testing.assert_array_equal(ok, ok_ref)
    assert len(calls) in steps  # the steps until the SUBSCRIBE's ACK arrives (or all)
    assert snapshot(ref) == snapshot(fast)


def _rehearsal_pair(seed, faults, params, u_max, episodes=4, samples=30, n_steps=600):
    """Two links to a cloud that serves a random rehearsal table (express off, on)."""
    rng = np.random.default_rng(seed)
    table = rng.normal(0.0, 1.0, (episodes, samples, 4))
    B = np.array([[0.0, 0.0], [1.0, 0.5]])
    links = []
    for express in (False, True):
        cloud = CloudService(lambda x, t: np.zeros(2), np.eye(2), B * DT, [1.0, 0.0], DT,
                             n_steps)
        cloud.rehearsal_table = table.copy()
        dims = Dims(nx=2, m=2, u_max=u_max, episodes=episodes, samples=samples)
        link = InProcessLink(cloud, faults, seed=seed,
                             setup=LinkSetup(params, dims, bytes(range(32))))
        link.express = express
        links.append(link)
    return links


@pytest.mark.parametrize("fi", range(len(FAULTS)))
@pytest.mark.parametrize("pi", range(len(PARAMS)))
def test_express_download_is_the_datagram_path(fi, pi):
    """The rehearsal download, then a stream: every state after every call (the table's
    samples with a u out of bounds are rejected and asked for again, in both)."""
    for seed in range(3):
        ref, fast = _rehearsal_pair(seed, FAULTS[fi], PARAMS[pi], [np.inf, 2.5, 1.5][seed])
        start = -int(np.random.default_rng([fi, pi, seed]).integers(150, 700))
        for op in [("open", start), ("rehearsal", start), ("subscribe", 0),
                   ("stream", 0, 300), ("close",)]:
            if op[0] == "rehearsal":
                a = ref.rehearsal(start, 0)
                b = fast.rehearsal(start, 0)
                for x, y in zip(a, b, strict=True):
                    np.testing.assert_array_equal(x, y)
                assert ref.rehearsal_end_step == fast.rehearsal_end_step
            else:
                a, b = _call(ref, op), _call(fast, op)
                if isinstance(a, tuple):
                    for x, y in zip(a, b, strict=True):
                        np.testing.assert_array_equal(x, y, err_msg=str(op))
            sa, sb = snapshot(ref), snapshot(fast)
            for k in sa:
                assert sa[k] == sb[k], (op, k)


def test_express_takes_the_steady_download():
    """The download is taken in blocks (the test above would pass if it never were)."""
    ref, fast = _rehearsal_pair(0, LinkFaults(loss=0.1, latency_steps=2), LinkParams(), np.inf,
                                episodes=10, samples=200)
    calls = []
    fast._at = lambda s, _f=fast._at: (calls.append(s), _f(s))[1]
    for link in (ref, fast):
        link.open(-5000)
        link.rehearsal(-5000, 0)
    assert ref.edge.rehearsal_complete and fast.edge.rehearsal_complete
    assert snapshot(ref) == snapshot(fast)
    assert len(calls) < 0.1 * (ref.rehearsal_end_step + 5000)  # of about 2,300 steps


def test_express_download_stops_where_the_table_completes(monkeypatch):
    """A cloud whose queue holds duplicates after the last missing sample (here: every
    request's samples queued five times): the download ends the step the table completes,
    with samples still queued, as datagram by datagram."""
    from neuroedge.link.protocol import CloudEndpoint

    receive = CloudEndpoint.receive

    def doubling(self, data, step):  # both links' clouds: the class, not an instance
        asked = self.rehearsal_ack
        receive(self, data, step)
        if self.rehearsal_ack != asked:
            self.queue.extend(list(self.queue) * 4)

    monkeypatch.setattr(CloudEndpoint, "receive", doubling)
    for faults in (LinkFaults(), LinkFaults(loss=0.2, latency_steps=2)):
        ref, fast = _rehearsal_pair(1, faults, LinkParams(), np.inf)
        for link in (ref, fast):
            link.open(-2000)
            link.rehearsal(-2000, 0)
        assert ref.edge.rehearsal_complete and ref.transport.cloud.queue  # duplicates left
        assert snapshot(ref) == snapshot(fast)
        assert ref.rehearsal_end_step == fast.rehearsal_end_step


def _streaming_pair(faults=None, params=None):
    ref, fast = _pair(0, faults or LinkFaults(latency_steps=3), params or LinkParams(), np.inf,
                      3000)
    for link in (ref, fast):
        link.open(-5)
        link.subscribe(0, 0.0)
        link.stream(0, 100, 0.0, DT)
    return ref, fast


@pytest.mark.parametrize("attack", ["forged", "replayed"])
def test_a_datagram_put_in_flight_is_checked_not_taken(attack):
    """A datagram put in flight to the edge (a forged tag, or a replay of a real one) reaches
    the edge's checks and counters, as datagram by datagram."""
    ref, fast = _streaming_pair()
    real = ref.transport.down.q[0][1]
    arrival, last = ref.transport.down.q[-1]
    seq = int.from_bytes(last[10:14], "little")
    forged = last[:10] + (seq + 1).to_bytes(4, "little") + last[14:]  # the next seq, old tag
    for link in (ref, fast):
        if attack == "forged":
            link.transport.down.q.append((arrival, forged))
        else:
            link.transport.down.q.append((102, real))
    for link in (ref, fast):
        link.stream(100, 1000, 1.0, DT)
    assert ref.edge.rejected["bad_mac" if attack == "forged" else "replay"] == 1
    assert snapshot(ref) == snapshot(fast)


def test_a_hook_on_a_channel_is_called():
    """A channel whose offer is replaced (here: every heartbeat up lost) is not bypassed."""
    ref, fast = _streaming_pair(LinkFaults(), LinkParams(heartbeat_s=0.1, timeout_s=0.2))
    for link in (ref, fast):
        up, offer = link.transport.up, link.transport.up.offer

        def no_heartbeats(data, step, k, seq, deliver=True, up=up, offer=offer):
            return offer(data, step, k, seq, deliver and k != int(Kind.HEARTBEAT_UP))

        up.offer = no_heartbeats
    for link in (ref, fast):
        link.stream(100, 3000, 1.0, DT)
    assert not ref.transport.cloud.streaming  # the cloud gave up on a silent edge
    a, b = snapshot(ref), snapshot(fast)
    for k in a:
        if k not in ("up",):  # the channel's instance hook itself differs (two closures)
            assert a[k] == b[k], k


def test_replay_window_accept_ascending_is_accept_in_turn():
    rng = np.random.default_rng(1)
    for _ in range(300):
        size = int(rng.integers(1, 80))
        w1, w2 = ReplayWindow(size), ReplayWindow(size)
        for q in rng.choice(200, int(rng.integers(0, 40)), replace=False):
            if w1.fresh(int(q)):
                w1.accept(int(q))
                w2.accept(int(q))
        seqs = w1.highest + 1 + np.cumsum(rng.integers(1, 4, int(rng.integers(0, 150))))
        for q in seqs:
            w1.accept(int(q))
        w2.accept_ascending(seqs)
        assert (w1.highest, w1.mask) == (w2.highest, w2.mask)


def test_message_log_extend_keeps_the_order():
    a, b = MessageLog(), MessageLog()
    rows = np.zeros(5000, dtype=MessageLog.DTYPE)
    rows["seq"] = np.arange(5000)
    for i in range(3):
        a.append(1, i, i, 0.0, 48, False)
        b.append(1, i, i, 0.0, 48, False)
    for r in rows:
        a.append(*r.tolist())
    b.extend(rows)
    a.append(2, 9, 9, 1.0, 56, True)
    b.append(2, 9, 9, 1.0, 56, True)
    assert a.table().tobytes() == b.table().tobytes()


@pytest.mark.parametrize("scenario, overrides", [
    ("linear", {}),
    ("linear", {"link.loss": 0.2, "link.latency_steps": 3, "link.outages": [[2.0, 2.5]]}),
    ("rendezvous-autonomy", {"simulation.duration": 40.0}),
    ("linear", {"link.burst_fraction": 0.2, "link.burst_length": 15, "link.duplicate": 0.05,
                "link.reorder": 0.05, "link.latency_steps": 2}),
])
def test_whole_runs_are_the_same(monkeypatch, scenario, overrides):
    """A run's records, summary and message log, with and without the express path."""
    out = []
    for express in (False, True):
        monkeypatch.setattr(InProcessLink, "express", express)
        links = []

        def make_link(cloud, faults, seed, links=links):
            links.append(InProcessLink(cloud, faults, seed=seed))
            return links[-1]

        res = ne.run(scenario, overrides=overrides, link=make_link, compare_free=False)
        out.append((res, links[0]))
    (ra, la), (rb, lb) = out
    for name in ("x", "u_teacher", "u_applied", "taught", "received", "checks"):
        np.testing.assert_array_equal(getattr(ra.records, name), getattr(rb.records, name))
    drop = ("time", "wall", "_s_cpu", "cpu")
    sa = {k: v for k, v in ra.summary.items() if not any(d in k for d in drop)}
    sb = {k: v for k, v in rb.summary.items() if not any(d in k for d in drop)}
    assert _norm(sa) == _norm(sb)
    assert la.log.table().tobytes() == lb.log.table().tobytes()
