"""Any bytes on either key expression of a live zenoh pair: random, mutated and replayed
samples (hypothesis, a bounded number of examples) and a corpus of known attacks, injected by
a router on the path (:class:`~neuroedge.link.wiretap.Wiretap`). No exception escapes either
process, every sample that reaches one is counted (taken, or rejected by reason), the run
writes its results, and the edge does exactly what it does without the attacker."""

from __future__ import annotations

import json
import struct
import threading

import numpy as np
import pytest

pytest.importorskip("zenoh")
hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import neuroedge as ne  # noqa: E402
from neuroedge.cli.link_cmd import free_port  # noqa: E402
from neuroedge.config.scenario import load_scenario  # noqa: E402
from neuroedge.link.wire import _HEADER, DONE_FIELDS, MAGIC, VERSION, Frame, Kind  # noqa: E402
from neuroedge.link.wiretap import Wiretap  # noqa: E402
from neuroedge.link.zenoh_transport import open_session, serve  # noqa: E402
from neuroedge.sim.link_setup import cloud_endpoint, zenoh_link_factory  # noqa: E402

KEY = "5a" * 32
SCN = {"simulation.duration": 1.0, "link.schedule": "teach:0.5",
       "network.k_anneal": [0.25, 0.5]}
pytestmark = pytest.mark.xdist_group("zenoh-fuzz")


def _forged(kind: int, step: int = 0, n: int = 0, edge: int = 0, session: int = 0,
            seq: int = 1) -> bytes:
    """A datagram of the documented layout with a tag made up (no key)."""
    head = _HEADER.pack(MAGIC, VERSION, kind, edge, session, seq, 0, step, 0.0, n)
    return head + bytes(8 * n) + bytes(range(16))


def corpus(step: int) -> list[tuple[str, bytes]]:
    """Every case of the link's known attacks: the old one-byte frames (a forged goodbye,
    a clock far ahead, no body, a step of 2^62, an answer with no body or bad JSON), garbage,
    a spoofed edge id, forged datagrams and frames of every kind, an oversized sample."""
    old_t = b"T" + struct.pack("<q", step + 500)
    out = [("up", b"B"), ("up", b"B"), ("up", old_t), ("up", b"T"),
           ("up", b"T" + struct.pack("<q", 1 << 62)), ("down", b"E"),
           ("down", b"E" + bytes(16) + b"{not json"), ("up", b"D" + bytes(40)),
           ("down", b"D" + bytes(40)), ("up", b""), ("down", b""),
           ("up", bytes(48 + 8 * 65536)), ("down", _forged(Kind.CONTROL, step, 1, edge=7)),
           ("up", _forged(Kind.HELLO, step)), ("down", _forged(Kind.WELCOME, step)),
           ("down", _forged(Kind.CONTROL, step, 1)), ("up", _forged(Kind.SUBSCRIBE, step)),
           ("up", _forged(Frame.PROBE, session=1)), ("up", _forged(Frame.CLOCK, 2 ** 31 - 1)),
           ("up", _forged(Frame.BYE)), ("down", _forged(Frame.DONE, step, len(DONE_FIELDS))),
           ("down", _forged(Frame.ATTACH, 0, 2)), ("up", _forged(99)), ("down", _forged(3))]
    return out


_CLEAN = {}


def _clean(scn):
    """The in-process run of ``scn`` (once per session: every example runs the same)."""
    if "run" not in _CLEAN:
        _CLEAN["run"] = ne.run(scn)
    return _CLEAN["run"]


MUTATIONS = ("replay", "flip", "truncate", "extend", "kind", "edge", "step")


@st.composite
def injection(draw):
    """One sample to inject: random bytes, or a mutation of a sample seen on the wire."""
    direction = draw(st.sampled_from(("up", "down")))
    if draw(st.booleans()):
        return direction, "random", draw(st.binary(max_size=120))
    return (direction, draw(st.sampled_from(MUTATIONS)),
            draw(st.integers(min_value=0, max_value=1 << 16)))


def _mutate(seen: bytes, how: str, r) -> bytes:
    d = bytearray(seen)
    if how == "flip":
        d[r % len(d)] ^= 1 << (r % 8)
    elif how == "truncate":
        d = d[:r % len(d)]
    elif how == "extend":
        d += bytes(1 + r % 64)
    elif how == "kind":
        d[3] = r % 256
    elif how == "edge":
        d[4:6] = struct.pack("<H", 1 + r % 0xFFFE)
    elif how == "step":
        d[18:22] = struct.pack("<i", [2 ** 31 - 1, -2 ** 31, 0, r][r % 4])
    return bytes(d)


@settings(max_examples=3, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_any_bytes_on_a_live_pair_are_counted_and_change_nothing(data, monkeypatch, tmp_path):
    monkeypatch.setenv("NEUROEDGE_LINK_KEY", KEY)
    scn = load_scenario("linear-autonomy", SCN)
    ep, ep_r = (f"tcp/127.0.0.1:{free_port()}" for _ in range(2))
    cloud, failed = {}, []

    cloud_session = open_session(listen=ep)  # listening before the router connects

    def run_cloud():
        try:
            cloud.update(serve(cloud_endpoint(scn), ep, session=cloud_session, idle_s=15))
        except BaseException as exc:  # noqa: BLE001 - the test asserts none escapes
            failed.append(exc)
        finally:
            cloud_session.close()

    th = threading.Thread(target=run_cloud, daemon=True)
    th.start()
    tap_box = Wiretap(ep, ep_r)
    links = []
    state = {"corpus": False}
    teach_end = 30  # inject early in the teaching window: the run goes on long after

    def tap(step, got):
        if step >= teach_end:
            return []
        if not state["corpus"] and step >= 5:
            state["corpus"] = True
            for direction, d in corpus(step):
                tap_box.inject(direction, d)
        for direction, how, arg in data.draw(st.lists(injection(), max_size=4)):
            if how == "random":
                tap_box.inject(direction, arg)
                continue
            seen = tap_box.last(direction) if arg % 3 else tap_box.first(direction, Kind.HELLO
                                                                         if direction == "up"
                                                                         else Kind.WELCOME)
            if seen:
                tap_box.inject(direction, seen if how == "replay" else _mutate(seen, how, arg))
        return []

    factory = zenoh_link_factory(ep_r, tap=tap)

    def make(c, f, s):
        links.append(factory(c, f, s))
        return links[-1]

    try:
        res = ne.run(scn, link=make)
        th.join(20)
        tap_box.settle()
    finally:
        tap_box.close()
    assert not failed and not th.is_alive()
    res.write(tmp_path / "out")
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["verdict"]
    s = res.summary
    # every sample that reached a side is counted: taken, or rejected by reason
    assert s["link_frames_in"] == s["link_frames_taken"] + s["link_frames_dropped"]
    assert cloud["frames_in"] == cloud["frames_taken"] + cloud["frames_dropped"]
    # the router delivered every sample, bar a first PROBE (or its ATTACH) that it heard
    # before it knew the route: the edge probes again
    for side, direction, kind in ((s["link_frames_in"], "down", Frame.ATTACH),
                                  (cloud["frames_in"], "up", Frame.PROBE)):
        missing = tap_box.heard[direction] + tap_box.sent[direction] - side
        retried = sum(1 for d in tap_box.seen[direction] if len(d) > 3 and d[3] == kind)
        assert 0 <= missing <= retried - 1, (direction, missing, retried)
    rejected_down = (sum(s["link_frames_rejected"].values())
                     + sum(s["messages_rejected"].values()))
    assert rejected_down >= s["link_frames_dropped"] > 0
    assert (sum(cloud["frames_rejected"].values())
            + sum(cloud["messages_rejected"].values())) >= cloud["frames_dropped"] > 0
    # and the edge did what it does with nobody on the path (lock-step: the in-process run)
    clean = _clean(scn)
    np.testing.assert_array_equal(res.records.spikes, clean.records.spikes)
    for k in ("messages_up", "messages_down", "bytes_up", "bytes_down", "taught_fraction",
              "normalized_control_error_after_cut", "verdict"):
        assert s[k] == clean.summary[k], k
