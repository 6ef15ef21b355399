"""The cloud-edge link: messages, schedules (seed section 3.2), faults.

The schedule tests script the check outcome: with ``k = 0`` and a tiny ``eta`` the network gets
no drive that could make it spike (checked: zero spikes), so ``u_hat = 0`` exactly and a check at
step n finds the error above threshold iff ``|u(t_n)| > e_th``, with ``u`` a scripted controller.
The expected counts are derived by hand from SPEC.md section 2 ("Schedule") and the message
semantics of :class:`~neuroedge.link.Link`:

* the edge opens its session before t = 0 (HELLO up, WELCOME down) unless the link is cut at
  t = 0; ``subscribe`` / ``unsubscribe`` / ``request`` are one message up each (no payload in
  the cloud's model mode); SUBSCRIBE and UNSUBSCRIBE are acknowledged (an ACK down); the
  reply to a request is one message down;
* an edge that has sent nothing for a second (100 steps) sends a heartbeat; so does the
  cloud (never, in these 3 s scripts: it streams or replies often enough);
* while taught, ``u`` is streamed: one message down per step;
* at a check while taught, the ``u`` of that step comes from the stream (no extra message);
  if the error is below threshold the edge unsubscribes;
* at a check while on its own, the edge requests ``u``; if above threshold it subscribes and the
  stream restarts at that step (so ``u`` of that step crosses twice: reply and stream).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import neuroedge as ne
from neuroedge import LinkFaults, NeuroedgeError, Schedule
from neuroedge.link import InProcessLink, Kind
from neuroedge.link.messages import HEADER_BYTES, TAG_BYTES, message_bytes
from neuroedge.link.wire import Codec, Dims

DT = 0.01
CONTROL_BYTES = message_bytes(1)  # m = 1 float
BARE_BYTES = message_bytes(0)
QUIET = {"network.k": 0.0, "network.eta": 1e-6}  # the network never spikes: u_hat = 0


def scripted(u_of_step):
    def policy(x, t):
        return np.array([u_of_step(int(round(t / DT)))], dtype=float)
    return policy


def run_linear(policy=None, overrides=None, scenario="linear"):
    links = []

    def make_link(cloud, faults, seed):
        links.append(InProcessLink(cloud, faults, seed=seed))
        return links[-1]

    res = ne.run(scenario, controller=policy, overrides=overrides or {}, link=make_link)
    return res, links[0]


# ------------------------------------------------------------------ messages


@pytest.mark.parametrize("payload", [(1.5,), (-2.0,), (1e-300,)])
@pytest.mark.parametrize("step", [0, 123456, -5000])
def test_message_round_trip_and_size(step, payload):
    key = bytes(range(32))
    dims = Dims(nx=2, m=1, u_max=10.0)
    tx, rx = Codec(key, "cloud", dims, edge_id=7), Codec(key, "edge", dims, edge_id=7)
    tx.seq = 4_000_000_000
    data, seq = tx.seal(Kind.CONTROL, 99, step, step * DT, payload, ack=12)
    # magic 2 + version 1 + kind 1 + edge 2 + session 4 + seq 4 + ack 4 + step 4 + t 8 + n 2
    assert HEADER_BYTES == 2 + 1 + 1 + 2 + 4 + 4 + 4 + 4 + 8 + 2 == 32 and TAG_BYTES == 16
    assert len(data) == message_bytes(1) == 32 + 8 + 16
    msg = rx.open(data, step * DT, 99)
    assert (msg.kind, msg.edge, msg.session, msg.seq, msg.ack, msg.step, msg.t) == (
        Kind.CONTROL, 7, 99, 4_000_000_001, 12, step, step * DT)
    assert tuple(msg.payload) == payload


# ------------------------------------------------------------------ schedule parsing


@pytest.mark.parametrize(
    "text, kind, cut", [("seed", "seed", math.inf), (" always ", "always", math.inf),
                        ("cut:3", "cut", 3.0), ("cut:0", "cut", 0.0), ("cut:72.5", "cut", 72.5),
                        ("teach:3", "teach", 3.0), ("teach:0.5", "teach", 0.5)])
def test_schedule_parse(text, kind, cut):
    s = Schedule.parse(text)
    assert (s.kind, s.cut_time, s.first_steps, s.check_every) == (kind, cut, 50, 50)
    assert Schedule.parse(str(s)) == s


@pytest.mark.parametrize("text", ["sometimes", "cut:", "cut:-1", "cut:abc", "cut:inf",
                                  "cut:nan", "Seed", "", "teach:", "teach:-2", "always:3"])
def test_schedule_parse_rejects(text):
    with pytest.raises(NeuroedgeError, match="schedule"):
        Schedule.parse(text)


def test_schedule_parse_rejects_bad_periods():
    with pytest.raises(NeuroedgeError, match="first_steps"):
        Schedule.parse("seed", first_steps=0)
    with pytest.raises(NeuroedgeError, match="check_every"):
        Schedule.parse("seed", check_every=0)


@pytest.mark.parametrize("T, step", [(3.0, 300), (0.0, 0), (0.005, 1), (0.73, 73),
                                     (0.7301, 74)])
def test_cut_step_is_the_first_step_at_or_after_the_cut(T, step):
    assert Schedule.parse(f"cut:{T}").cut_step(DT) == step
    assert Schedule.parse(f"teach:{T}").cut_step(DT) == step
    assert Schedule.parse("seed").cut_step(DT) is None


# ------------------------------------------------------------------ faults


@pytest.mark.parametrize(
    "kwargs, match",
    [({"loss": 1.0}, "loss"), ({"loss": -0.1}, "loss"), ({"latency_steps": -1}, "latency"),
     ({"latency_steps": 1.5}, "latency"), ({"outages": ((2.0, 1.0),)}, "outages"),
     ({"outages": ((1.0,),)}, "outages"), ({"outages": ((0.0, math.nan),)}, "outages")],
)
def test_faults_validated(kwargs, match):
    with pytest.raises(NeuroedgeError, match=match):
        LinkFaults(**kwargs)


def test_outage_windows_are_half_open():
    f = LinkFaults(outages=((1.0, 2.0), (5.0, 5.5)))
    t = np.array([0.99, 1.0, 1.5, 1.999, 2.0, 4.9, 5.0, 5.49, 5.5])
    np.testing.assert_array_equal(f.in_outage(t), [0, 1, 1, 1, 0, 0, 1, 1, 0])


# ------------------------------------------------------------------ schedules: exact counts

# the message counts below follow the seed's literal check (link.check = "seed"; the default
# "predictive" check is tested in tests/test_check.py)
SCRIPT_300 = {"simulation.duration": 3.0, "link.check": "seed", **QUIET}


def _window(lo, hi):
    return scripted(lambda n: 1.0 if lo <= n < hi else 0.0)


CASES = {
    # name: (schedule, e_th, u(step), u down, requests up, received steps, taught steps,
    #        windows, checks); "u down": CONTROL messages, "requests up": SUBSCRIBE,
    #        UNSUBSCRIBE and REQUEST (HELLO, WELCOME, ACKs and heartbeats: see HEARTBEATS)
    # never above after the first 50 steps: check at 50 from the stream, unsubscribe, then
    # request + reply at 100, 150, 200, 250
    "seed-never": ("seed", 1e9, scripted(lambda n: 1.0), 50 + 1 + 4, 1 + 1 + 4,
                   50 + 1 + 4, 50, 1, 5),
    # always above: the stream never stops; checks at 50..250 use the streamed u
    "seed-always-above": ("seed", 1e-12, scripted(lambda n: 1.0), 300, 1, 300, 300, 1, 5),
    # above from step 100 to 199: unsubscribe at 50; request at 100 finds it above ->
    # subscribe, step 100 taught with the reply, stream 101..149; check at 150 above (u_150
    # from the stream), stream 151..199; check at 200 below -> unsubscribe; request + reply at
    # 250. Every step's u crosses once.
    "seed-scripted": ("seed", 0.5, _window(100, 200), 50 + 1 + 1 + 49 + 1 + 49 + 1 + 1,
                      1 + 1 + 1 + 1 + 1 + 1, 51 + 100 + 1 + 1, 150, 2, 5),
    "always": ("always", 1e-12, scripted(lambda n: 1.0), 300, 1, 300, 300, 1, 0),
    # cut at step 100, taught throughout: the check at 50 uses the stream
    "cut-taught": ("cut:1.0", 1e-12, scripted(lambda n: 1.0), 100, 1, 100, 100, 1, 1),
    # cut at step 100, below threshold at 50: nothing after the unsubscribe
    "cut-untaught": ("cut:1.0", 1e9, scripted(lambda n: 1.0), 51, 2, 51, 50, 1, 1),
    "cut-75": ("cut:0.75", 1e-12, scripted(lambda n: 1.0), 75, 1, 75, 75, 1, 1),
    "cut-0": ("cut:0", 1e-12, scripted(lambda n: 1.0), 0, 0, 0, 0, 0, 0),
    # teacher at every step until the cut, whatever the error: no checks
    "teach-below": ("teach:1.0", 1e9, scripted(lambda n: 1.0), 100, 1, 100, 100, 1, 0),
    "teach-above": ("teach:1.37", 1e-12, scripted(lambda n: 1.0), 137, 1, 137, 137, 1, 0),
    "teach-0": ("teach:0", 1e-12, scripted(lambda n: 1.0), 0, 0, 0, 0, 0, 0),
}


# heartbeats up: the edge is quiet while it is streamed to; more than 100 steps after its
# SUBSCRIBE at step 0 it sends one (at 101 and 202 when streamed to the end, at 101 when
# streamed until 137); a cut
# ends everything at the cut
HEARTBEATS = {"seed-always-above": 2, "always": 2, "teach-above": 1}


@pytest.mark.parametrize("name", list(CASES))
def test_schedule_message_counts(name):
    sched, e_th, policy, down, up, received, taught, windows, checks = CASES[name]
    res, link = run_linear(policy, {**SCRIPT_300, "link.schedule": sched, "link.e_th": [e_th]})
    s, n = res.summary, 300
    assert s["spikes"] == 0  # precondition of the script: u_hat = 0 throughout
    assert s["steps"] == n
    log = link.log.table()
    count = {k: int(np.sum(log["kind"] == k)) for k in Kind}
    session = 0 if sched in ("cut:0", "teach:0") else 1
    acks = count[Kind.SUBSCRIBE] + count[Kind.UNSUBSCRIBE]
    assert count[Kind.HELLO] == count[Kind.WELCOME] == session
    assert count[Kind.ACK] == acks
    assert count[Kind.HEARTBEAT_UP] == HEARTBEATS.get(name, 0)
    assert count[Kind.HEARTBEAT_DOWN] == 0
    assert count[Kind.CONTROL] == down
    assert count[Kind.SUBSCRIBE] + count[Kind.UNSUBSCRIBE] + count[Kind.REQUEST] == up
    extra_down = session + acks
    extra_up = session + HEARTBEATS.get(name, 0)
    assert s["messages_down"] == down + extra_down
    assert s["messages_up"] == up + extra_up
    assert s["bytes_down"] == down * CONTROL_BYTES + extra_down * BARE_BYTES
    assert s["bytes_up"] == (up + extra_up) * BARE_BYTES
    assert s["link_retries"] == 0 and sum(s["messages_rejected"].values()) == 0
    assert s["link_duty_cycle"] == pytest.approx(received / n, abs=1e-12)
    assert int(res.records.received.sum()) == received
    assert s["taught_fraction"] == pytest.approx(taught / n, abs=1e-12)
    assert s["learning_windows"] == windows
    assert s["checks"] == checks
    assert s["weight_updates"] == taught * s["substeps"]  # eta > 0: every taught sub-step
    assert s["messages_lost"] == 0
    # the per-step message counts of the dataset add up to the totals after t = 0
    live = log[log["step"] >= 0]
    assert int(res.dataset.messages_down.sum()) == int(np.sum(live["kind"] >= 16))
    assert int(res.dataset.messages_up.sum()) == int(np.sum(live["kind"] < 16))
    assert len(log) == s["messages_down"] + s["messages_up"]
    # sequence numbers count up from 1 without gaps, each direction on its own
    for is_down in (True, False):
        seq = log["seq"][(log["kind"] >= 16) == is_down]
        np.testing.assert_array_equal(seq, np.arange(1, seq.size + 1))


def test_seed_scripted_windows_and_events():
    res, link = run_linear(_window(100, 200), {**SCRIPT_300, "link.e_th": [0.5]})
    rec = res.records
    taught = np.zeros(300, bool)
    taught[:50] = taught[100:200] = True
    np.testing.assert_array_equal(rec.taught.astype(bool), taught)
    np.testing.assert_array_equal(np.nonzero(rec.checks)[0], [50, 100, 150, 200, 250])
    log = link.log.table()
    up = log[log["kind"] < 16]
    assert [(Kind(k), int(st)) for k, st in zip(up["kind"], up["step"], strict=True)] == [
        (Kind.HELLO, -50), (Kind.SUBSCRIBE, 0), (Kind.UNSUBSCRIBE, 50), (Kind.REQUEST, 100),
        (Kind.SUBSCRIBE, 100), (Kind.UNSUBSCRIBE, 200), (Kind.REQUEST, 250)]
    np.testing.assert_allclose(log["t"], log["step"] * DT)
    # the teacher the edge used is the cloud's u at taught steps
    np.testing.assert_array_equal(rec.u_teacher[taught, 0], np.where(
        (np.arange(300) >= 100) & (np.arange(300) < 200), 1.0, 0.0)[taught])


@pytest.mark.parametrize("T", [0.5, 0.73, 1.0])
@pytest.mark.parametrize("kind", ["cut", "teach"])
@pytest.mark.parametrize("scenario", ["linear", "linear-autonomy"])
def test_cut_stops_all_traffic(scenario, kind, T):
    res, link = run_linear(None, {"simulation.duration": 1.5, "link.schedule": f"{kind}:{T}"},
                           scenario=scenario)
    cut = math.ceil(T / DT - 1e-9)
    log = link.log.table()
    assert len(log) > 0
    assert log["step"].max() < cut
    assert np.all(log["t"] < T)
    assert not res.records.received[cut:].any()
    assert not res.records.taught[cut:].any()
    assert not res.records.checks[cut:].any()
    if kind == "teach":
        assert res.records.taught[:cut].all() and not res.records.checks.any()
    assert int(res.dataset.messages_up[cut:].sum()) == 0
    assert int(res.dataset.messages_down[cut:].sum()) == 0
    s = res.summary
    assert s["cut_time"] == T
    for key in ("normalized_control_error_after_cut", "state_deviation_max_after_cut"):
        assert key in s and math.isfinite(s[key])
    # recomputed from the dataset
    u, uh = res.dataset.u.values[cut:], res.dataset.u_hat.values[cut:]
    assert s["normalized_control_error_after_cut"] == pytest.approx(
        np.linalg.norm(u - uh) / np.linalg.norm(u), rel=1e-12)


# ------------------------------------------------------------------ faults in the loop


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_loss_in_the_stream(seed):
    p = 0.3
    res, link = run_linear(scripted(lambda n: 1.0), {
        "simulation.duration": 10.0, **QUIET, "link.schedule": "always", "link.loss": p,
        "network.seed": seed, "link.hold_s": 0.0})
    n = 1000
    s = res.summary
    log = link.log.table()
    assert s["messages_down"] + s["messages_up"] == len(log)  # lost ones counted as sent
    ctl = log[log["kind"] == Kind.CONTROL]
    # the stream starts once the (retried) SUBSCRIBE got through, and runs to the end
    first = int(ctl["step"][0])
    np.testing.assert_array_equal(ctl["step"], np.arange(first, n))
    assert first < 20
    assert int(log["lost"].sum()) == s["messages_lost"] == link.stats.lost_down + \
        link.stats.lost_up
    # a lost u is a step without the teacher; a delivered one is a taught step
    got = np.zeros(n, bool)
    got[ctl["step"][~ctl["lost"]]] = True
    np.testing.assert_array_equal(res.records.received.astype(bool), got)
    np.testing.assert_array_equal(res.records.taught.astype(bool), got)
    assert abs(ctl["lost"].mean() - p) < 5 * math.sqrt(p * (1 - p) / ctl.size)


def test_the_last_u_is_held_over_short_gaps_only():
    hold = 3
    res, link = run_linear(scripted(lambda n: 1e-4 * n), {
        "simulation.duration": 10.0, **QUIET, "link.schedule": "always", "link.loss": 0.3,
        "link.hold_s": hold * DT})
    rec, log = res.records, link.log.table()
    ctl = log[(log["kind"] == Kind.CONTROL) & ~log["lost"]]
    arrived = np.zeros(1000, bool)
    arrived[ctl["step"]] = True
    np.testing.assert_array_equal(rec.received.astype(bool), arrived)
    first = int(ctl["step"][0])
    last_seen = np.maximum.accumulate(np.where(arrived, np.arange(1000), -10**6))
    age = np.arange(1000) - last_seen
    want_taught = (age <= hold) & (np.arange(1000) >= first)
    np.testing.assert_array_equal(rec.taught.astype(bool), want_taught)
    # a held step is taught with the u of the step last received (u = 1e-4 step here)
    t = np.flatnonzero(want_taught)
    np.testing.assert_array_equal(rec.u_teacher[t, 0], 1e-4 * last_seen[t])
    assert res.summary["u_held_steps"] == int((want_taught & ~arrived).sum()) > 0


def test_outages_deliver_nothing_inside_the_windows():
    windows = [[0.2, 0.35], [0.6, 0.61]]
    res, link = run_linear(scripted(lambda n: 1.0), {
        "simulation.duration": 1.0, **QUIET, "link.schedule": "always", "link.outages": windows,
        "link.hold_s": 0.0})
    t = np.arange(100) * DT
    inside = np.zeros(100, bool)
    for t0, t1 in windows:
        inside |= (t >= t0 - 1e-12) & (t < t1 - 1e-12)
    assert inside.sum() == 16
    np.testing.assert_array_equal(res.records.received.astype(bool), ~inside)
    np.testing.assert_array_equal(res.records.taught.astype(bool), ~inside)
    assert res.summary["messages_lost"] == 16


def test_outage_loses_a_check_request():
    # on its own after step 50; the request at step 100 falls in the outage: no reply
    res, link = run_linear(scripted(lambda n: 1.0), {
        **SCRIPT_300, "link.e_th": [1e9], "link.outages": [[0.95, 1.05]]})
    rec = res.records
    assert rec.checks[100] == 1 and rec.received[100] == 0
    assert rec.received[150] == 1
    # HELLO, SUBSCRIBE, UNSUBSCRIBE, 4 requests (the lost one still counted as sent)
    assert res.summary["messages_up"] == 7
    # WELCOME, 2 ACKs, 51 u streamed, replies to the requests but the lost one
    assert res.summary["messages_down"] == 1 + 2 + 51 + 3


@pytest.mark.parametrize("L", [1, 7])
def test_latency_teacher_is_u_from_L_steps_earlier(L):
    res, link = run_linear(None, {"simulation.duration": 1.0, "link.schedule": "always",
                                  "link.latency_steps": L})
    rec, u_ref = res.records, res.dataset.u.values
    n = 100
    assert not rec.taught[:L].any() and not rec.received[:L].any()
    assert rec.taught[L:].all()
    np.testing.assert_array_equal(rec.u_teacher[L:], u_ref[: n - L])
    assert not np.allclose(u_ref[L:], u_ref[: n - L])  # a stale u is a different u
    log = link.log.table()
    # the cloud streams every step's u; the last L are still in flight at the end
    assert np.sum(log["kind"] == Kind.CONTROL) == n
    assert res.summary["u_latency_p50_s"] == pytest.approx(L * DT, abs=1e-12)
    assert res.summary["u_latency_p99_s"] == pytest.approx(L * DT, abs=1e-12)


def test_latency_in_measured_mode_teaches_with_the_state_L_steps_earlier():
    L = 5
    K = np.array([[0.2361, 1.2133]])
    res, link = run_linear(lambda x, t: -K @ x, {
        "simulation.duration": 1.0, "simulation.cloud": "measured", "link.schedule": "always",
        "link.latency_steps": L})
    rec = res.records
    assert not rec.taught[:L].any() and rec.taught[L:].all()
    want = -(rec.x[: 100 - L] @ K.T)
    np.testing.assert_allclose(rec.u_teacher[L:], want, rtol=1e-12, atol=1e-14)


def test_a_lost_subscribe_is_retried_until_the_stream_starts():
    for seed in range(40):
        res, link = run_linear(scripted(lambda n: 1.0), {
            "simulation.duration": 1.0, **QUIET, "link.schedule": "always", "link.loss": 0.5,
            "network.seed": seed})
        log = link.log.table()
        sub = log[log["kind"] == Kind.SUBSCRIBE]
        if sub.size >= 2 and sub["lost"][0] and not sub["lost"].all():
            break
    else:
        pytest.fail("no seed lost the first subscribe only")
    # resent with a doubling backoff (5, 10, 20, then every 25 steps) until acknowledged (by
    # its ACK or the first u streamed; both may be lost too, then it is resent once more)
    gaps = np.diff(sub["step"])
    np.testing.assert_array_equal(gaps, np.minimum(5 * 2 ** np.arange(gaps.size), 25))
    first_ok = int(sub["step"][np.argmin(sub["lost"])])
    rec = res.records
    assert not rec.received[:first_ok].any()
    ctl = log[log["kind"] == Kind.CONTROL]
    assert int(ctl["step"][0]) == first_ok  # the stream starts at the delivered SUBSCRIBE
    np.testing.assert_array_equal(rec.received[first_ok:].astype(bool),
                                  ~ctl["lost"][ctl["step"] >= first_ok])
    assert res.summary["link_retries"] >= sub.size - 1


def test_no_check_reply_is_delivered_inside_an_outage_with_latency():
    res, link = run_linear(scripted(lambda n: 1.0), {
        **SCRIPT_300, "link.e_th": [1e9], "link.latency_steps": 10,
        "link.outages": [[0.95, 1.05]]})
    inside = slice(95, 105)
    assert res.records.checks[100] == 1
    assert not res.records.received[inside].any()


def test_lost_count_matches_undelivered_stream_with_latency_and_outage():
    L = 10
    res, link = run_linear(scripted(lambda n: 1.0), {
        "simulation.duration": 2.0, **QUIET, "link.schedule": "always",
        "link.latency_steps": L, "link.outages": [[0.95, 1.05]]})
    rec = res.records
    undelivered = int((rec.received[L:] == 0).sum())
    assert undelivered == 20  # sent in the outage (10) + arriving in it (10)
    log = link.log.table()
    assert int(log[log["kind"] == Kind.CONTROL]["lost"].sum()) == undelivered
    assert res.summary["messages_lost"] == undelivered


def test_a_lost_u_at_a_taught_check_keeps_the_edge_taught():
    # the check at step 50 (t = 0.5) falls in a 10 ms outage: its streamed u is lost, the
    # edge cannot compare and keeps its mode (no UNSUBSCRIBE); step 50 runs untaught
    res, link = run_linear(scripted(lambda n: 1.0), {
        **SCRIPT_300, "link.e_th": [1e9], "link.outages": [[0.5, 0.51]]})
    s, rec = res.summary, res.records
    log = link.log.table()
    up = log[log["kind"] < 16]
    # the check at 100 (from the stream) is below threshold: unsubscribe; requests at 150..250
    assert [(Kind(k), int(st)) for k, st in zip(up["kind"], up["step"], strict=True)] == [
        (Kind.HELLO, -50), (Kind.SUBSCRIBE, 0), (Kind.UNSUBSCRIBE, 100), (Kind.REQUEST, 150),
        (Kind.REQUEST, 200), (Kind.REQUEST, 250)]
    taught = np.zeros(300, bool)
    taught[:100] = True
    taught[50] = False
    np.testing.assert_array_equal(rec.taught.astype(bool), taught)
    # WELCOME, 2 ACKs, 101 u streamed, 3 replies; the one lost is the u of step 50
    assert s["messages_down"] == 3 + 101 + 3 and s["messages_lost"] == 1


def test_a_lost_unsubscribe_is_retried_and_the_stream_stops():
    """A lost UNSUBSCRIBE is resent after the retry delay (5 steps); the cloud streams on
    until the resent one arrives, then acknowledges it."""
    from neuroedge.link import CloudService, InProcessLink

    B = np.array([[0.0], [1.0]])
    cloud = CloudService(lambda x, t: np.array([1.0]), np.eye(2), B * DT, [1.0, 0.0], DT, 300)
    link = InProcessLink(cloud, LinkFaults(outages=((0.5, 0.51),)))
    link.open(-10)
    link.subscribe(0, 0.0)
    u, ok = link.stream(0, 50, 0.0, DT)
    assert ok.all()
    link.unsubscribe(50, 0.5)  # lost in the outage
    link.discard(51, 100, DT)  # the edge is on its own, the cloud still streams
    link.close()
    log = link.log.table()
    unsub = log[log["kind"] == Kind.UNSUBSCRIBE]
    np.testing.assert_array_equal(unsub["step"], [50, 55])
    np.testing.assert_array_equal(unsub["lost"], [True, False])
    ctl = log[log["kind"] == Kind.CONTROL]
    np.testing.assert_array_equal(ctl["step"], np.arange(55))  # the u of 50 lost, counted
    acks = log[log["kind"] == Kind.ACK]
    np.testing.assert_array_equal(acks["step"], [0, 55])
    assert link.summary()["link_retries"] == 1
    assert link.stats.lost_up == 1 and link.stats.lost_down == 1


@pytest.mark.parametrize("sched", ["teach:3.0", "cut:3.0"])
def test_a_cut_after_the_end_of_the_run_is_no_cut(sched):
    res, link = run_linear(scripted(lambda n: 1.0), {
        "simulation.duration": 0.5, **QUIET, "link.schedule": sched})
    assert res.summary["steps"] == 50
    assert "normalized_control_error_after_cut" not in res.summary
    assert res.records.received[:50].all() if sched.startswith("teach") else True


# -- CONFIG, READOUT and READY carry their content ------------------------------------------


def test_config_payload_round_trips_the_chosen_configuration():
    from neuroedge.config.scenario import load_scenario
    from neuroedge.control.autoconfig import config_floats
    from neuroedge.sim.assembly import assemble
    from neuroedge.sim.link_setup import decode_config, encode_config

    cfg = assemble(load_scenario("auto")).network_config
    p = encode_config(cfg, 2)
    assert p.size == config_floats(cfg) and np.all(np.isfinite(p))
    assert decode_config(p, 2) == {"network": cfg["network"], "teaching": cfg["teaching"]}
    for bad in (p[:-1], np.append(p, 0.0), np.where(np.arange(p.size) == 9, 7.0, p)):
        with pytest.raises(NeuroedgeError, match="CONFIG"):
            decode_config(bad, 2)  # short, long, a choice out of range


def _auto_with(change):
    import neuroedge as ne

    def make_link(cloud, faults, seed):
        change(cloud)
        return InProcessLink(cloud, faults, seed=seed)

    return ne.run("auto", link=make_link)


def test_the_edge_is_built_from_the_config_datagram():
    def tamper(cloud):  # the cloud sends another lam than it chose
        cloud.link_config = cloud.link_config.copy()
        cloud.link_config[2] *= 1.01

    with pytest.raises(NeuroedgeError, match="CONFIG datagram"):
        _auto_with(tamper)


def test_the_handover_follows_the_ready_the_cloud_sends():
    import neuroedge as ne

    ref = ne.run("auto").summary
    assert ref["handover_at_s"] < 3.0  # the check passes before the cut
    seen = []

    def never(cloud):
        check = cloud.readiness

        def answer(upload, step):
            seen.append(np.asarray(upload).copy())
            check(upload, step)
            return False

        cloud.readiness = answer

    s = _auto_with(never).summary
    assert s["ready_at_s"] is None and s["handover_at_s"] == 3.0
    assert seen and all(u.size == ref["readiness"]["upload_floats"] for u in seen)
    assert any(np.any(u != 0) for u in seen)  # the learned state, not zeros


def test_config_survives_loss_by_retries():
    import neuroedge as ne

    s = ne.run("auto", overrides={"link.loss": 0.5, "network.seed": 3}).summary
    assert s["network_config"]["mode"] == "auto" and s["taught_fraction"] > 0


# -- each request is acknowledged by its own seq --------------------------------------------


def _cloud_link(params=None):
    """An in-process link to a model-mode cloud streaming u = 1 (3 s at 100 Hz); the cloud
    answers a READOUT with READY 0.0."""
    from neuroedge.link import CloudService, LinkParams, LinkSetup

    B = np.array([[0.0], [1.0]])
    cloud = CloudService(lambda x, t: np.array([1.0]), np.eye(2), B * DT, [1.0, 0.0], DT, 300)
    cloud.readiness = lambda upload, step: False
    setup = LinkSetup(params or LinkParams(), Dims(nx=2, m=1), bytes(range(32)))
    return InProcessLink(cloud, LinkFaults(), setup=setup)


def _drop_first(link, kind):
    """Lose the first up-link datagram of ``kind`` (counted and logged as lost)."""
    up = link.transport.up
    offer, dropped = up.offer, []

    def filtered(data, step, k, seq, deliver=True):
        if k == kind and not dropped:
            dropped.append(seq)
            up.stats.lost_up += 1  # offer counts it sent; it is lost on the way
            up.log.append(int(k), seq, step, step * DT, len(data), True)
            up.stats.messages_up += 1
            up.stats.bytes_up += len(data)
            return True
        return offer(data, step, k, seq, deliver)

    up.offer = filtered
    return dropped


def test_a_later_datagram_does_not_acknowledge_a_lost_subscribe():
    """The SUBSCRIBE at step 0 is lost; at step 1, before its retry (step 5), the edge uploads
    a READOUT (higher seq) that the cloud answers. The answer must not acknowledge the lost
    SUBSCRIBE: it is resent at step 5 and the stream starts there."""
    link = _cloud_link()
    link.open(-10)
    dropped = _drop_first(link, Kind.SUBSCRIBE)
    link.subscribe(0, 0.0)
    assert dropped  # the SUBSCRIBE sent at step 0
    assert link.readiness_check(1, 0.01, np.zeros(3)) is False  # READY arrived
    u, ok = link.stream(2, 50, 0.02, DT)
    link.close()
    log = link.log.table()
    sub = log[log["kind"] == Kind.SUBSCRIBE]
    np.testing.assert_array_equal(sub["step"], [0, 5])  # retried after retry_s
    np.testing.assert_array_equal(sub["lost"], [True, False])
    np.testing.assert_array_equal(ok, np.arange(2, 50) >= 5)  # taught from the retry on
    assert link.summary()["link_retries"] == 1


def test_a_later_datagram_does_not_acknowledge_a_lost_unsubscribe():
    """The UNSUBSCRIBE at step 50 is lost; a READOUT at step 51 is answered. The cloud must
    still be told: the UNSUBSCRIBE is resent at step 55 and the stream stops there."""
    link = _cloud_link()
    link.open(-10)
    link.subscribe(0, 0.0)
    u, ok = link.stream(0, 50, 0.0, DT)
    assert ok.all()
    _drop_first(link, Kind.UNSUBSCRIBE)
    link.unsubscribe(50, 0.5)
    assert link.readiness_check(51, 0.51, np.zeros(3)) is False
    link.discard(52, 200, DT)
    link.close()
    log = link.log.table()
    unsub = log[log["kind"] == Kind.UNSUBSCRIBE]
    np.testing.assert_array_equal(unsub["step"], [50, 55])
    ctl = log[log["kind"] == Kind.CONTROL]
    np.testing.assert_array_equal(ctl["step"], np.arange(55))  # the stream stops at 55


def test_a_heartbeat_sooner_than_the_retry_does_not_acknowledge_a_lost_subscribe():
    """With a heartbeat every other step (``heartbeat_s`` 10 ms, shorter than the 50 ms retry
    delay), the edge's heartbeat at step 2 is answered before the retry of a lost SUBSCRIBE
    (step 5). The edge must still be taught: the SUBSCRIBE is resent until acknowledged by its
    own seq."""
    from neuroedge.link import LinkParams

    link = _cloud_link(LinkParams(heartbeat_s=0.01))
    link.open(-10)
    _drop_first(link, Kind.SUBSCRIBE)
    link.subscribe(0, 0.0)
    u, ok = link.stream(0, 100, 0.0, DT)
    link.close()
    log = link.log.table()
    sub = log[log["kind"] == Kind.SUBSCRIBE]
    np.testing.assert_array_equal(sub["step"], [0, 5])
    np.testing.assert_array_equal(ok, np.arange(100) >= 5)


def test_acks_name_the_request_and_a_late_older_stream_request_changes_nothing():
    """At the endpoints: the cloud's ACK names the request it answers, its stream and
    heartbeats name the stream request in force, and a SUBSCRIBE delivered after a newer
    UNSUBSCRIBE (reordered) is answered but does not restart the stream."""
    from neuroedge.link import CloudService, LinkParams
    from neuroedge.link.protocol import CloudEndpoint, EdgeEndpoint
    from neuroedge.link.wire import _HEADER

    B = np.array([[0.0], [1.0]])
    svc = CloudService(lambda x, t: np.array([1.0]), np.eye(2), B * DT, [1.0, 0.0], DT, 300)
    key, dims, p = bytes(range(32)), Dims(nx=2, m=1), LinkParams()
    up, down = [], []
    edge = EdgeEndpoint(key, dims, p, DT, lambda d, s, k, q: up.append((k, q, d)))
    cloud = CloudEndpoint(key, dims, p, DT, svc, lambda d, s, k, q: down.append((k, d)),
                          session=5)

    def deliver_down(step):
        for _, d in down:
            edge.receive(d, step)
        down.clear()

    def acks(kind):
        return [_HEADER.unpack_from(d)[6] for k, d in down if k == kind]

    edge.open(0)
    cloud.receive(up.pop()[2], 0)
    deliver_down(0)
    assert edge.linked
    edge.set_stream(True, 1)
    edge.set_stream(False, 2)
    (k1, sub, d_sub), (k2, unsub, d_unsub) = up[-2:]
    assert (k1, k2) == (Kind.SUBSCRIBE, Kind.UNSUBSCRIBE)
    cloud.receive(d_unsub, 2)
    cloud.receive(d_sub, 2)  # the older one, late
    assert acks(Kind.ACK) == [unsub, sub] and not cloud.streaming
    cloud.tick(200)
    assert acks(Kind.HEARTBEAT_DOWN) == [unsub]  # the request in force
    deliver_down(2)
    assert edge.stream_slot is None  # the UNSUBSCRIBE's own ACK acknowledged it


def _drop_down(link, kind, n):
    """Lose the first ``n`` down-link datagrams of ``kind`` (the cloud sends through its
    ``_send_cb``, the down channel's ``offer``: counted and logged, not delivered)."""
    cloud, dropped = link.transport.cloud, []
    send = cloud._send_cb

    def filtered(data, step, k, seq, deliver=True):
        if k == kind and len(dropped) < n:
            dropped.append(seq)
            deliver = False
        return send(data, step, k, seq, deliver)

    cloud._send_cb = filtered
    return dropped


def test_a_config_sent_before_the_edge_has_its_session_is_sent_again_with_the_welcome():
    """The first HELLO and the first two WELCOMEs are lost, so the edge's HELLO retries and
    the cloud's CONFIG retries fall out of step. Every CONFIG that arrives before the edge
    has its session names a session it does not know, and it cannot take it. When a resent
    HELLO arrives, the cloud answers with the WELCOME and the CONFIG at once, and does not
    wait out the CONFIG's backoff: the edge is configured at the step its WELCOME arrives
    (before t = 0 here; at step 0 without the resend, one step too late)."""
    from neuroedge.link import CloudService, LinkParams, LinkSetup

    B = np.array([[0.0], [1.0]])
    cloud = CloudService(lambda x, t: np.array([1.0]), np.eye(2), B * DT, [1.0, 0.0], DT, 300)
    cloud.link_config = np.arange(5.0)
    setup = LinkSetup(LinkParams(), Dims(nx=2, m=1), bytes(range(32)))
    link = InProcessLink(cloud, LinkFaults(), setup=setup)
    lost_hello = _drop_first(link, Kind.HELLO)
    lost_welcome = _drop_down(link, Kind.WELCOME, 2)
    link.open(-40)
    got_at = None
    for s in range(-40, 1):
        if link.configuration(s) is not None:
            got_at = s
            break
    got = link.configuration(s)
    link.close()
    log = link.log.table()
    assert lost_hello and len(lost_welcome) == 2
    welcome = log[log["kind"] == Kind.WELCOME]
    welcomes = welcome["step"][~np.isin(welcome["seq"], lost_welcome)]
    assert got_at is not None and got_at < 0
    assert got_at == welcomes[0]  # with the WELCOME that gave the edge its session
    np.testing.assert_array_equal(got, np.arange(5.0))


def test_a_link_lost_to_the_end_counts_its_time():
    """An outage from 4 s to the end: link_lost_at_end was True with link_lost_s 0 and no
    period (only losses the link came back from were counted)."""
    import neuroedge as ne

    s = ne.run("linear", overrides={"link.outages": [[4.0, 10.0]]}).summary
    assert s["link_lost_at_end"] and s["link_lost_events"] == 1
    (a, b), = s["link_lost_periods"]
    assert 3.5 < a < 4.0 and b == pytest.approx(10.0)
    assert s["link_lost_s"] == pytest.approx(b - a)


@pytest.mark.parametrize("args,kw,want", [
    (("seed",), {"first_steps": -1}, "must be >= 1"),  # ran a 1 s run for minutes, growing
    (("seed",), {"check_every": 0}, "must be >= 1"),
    (("seed",), {"check": "x"}, "link.check must be one of"),
    (("seed",), {"check_sum": float("nan")}, "link.check_sum must be a number > 0"),
    (("foo",), {}, "link schedule kind must be one of"),
    (("cut", -1.0), {}, "its time must be >= 0 s"),
])
def test_a_schedule_built_directly_is_checked(args, kw, want):
    from neuroedge import NeuroedgeError, Schedule

    with pytest.raises(NeuroedgeError, match=want):
        Schedule(*args, **kw)
