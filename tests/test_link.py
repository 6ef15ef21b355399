"""The cloud-edge link: messages, schedules (seed section 3.2), faults.

The schedule tests script the check outcome: with ``k = 0`` and a tiny ``eta`` the network gets
no drive that could make it spike (checked: zero spikes), so ``u_hat = 0`` exactly and a check at
step n finds the error above threshold iff ``|u(t_n)| > e_th``, with ``u`` a scripted controller.
The expected counts are derived by hand from SPEC.md section 2 ("Schedule") and the message
semantics of :class:`~neuroedge.link.Link`:

* ``subscribe`` / ``unsubscribe`` / ``request`` are one message up each (no payload in the
  cloud's model mode); the reply to a request is one message down;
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
from neuroedge.link import InProcessLink, Kind, Message
from neuroedge.link.messages import HEADER_BYTES, message_bytes

DT = 0.01
CONTROL_BYTES = HEADER_BYTES + 8  # m = 1 float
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


@pytest.mark.parametrize("payload", [(), (1.5,), (1.0, -2.0, 3.25, 1e-300)])
@pytest.mark.parametrize("kind", list(Kind))
def test_message_round_trip_and_size(kind, payload):
    msg = Message(kind, seq=4_000_000_000, step=123456, t=1234.56, payload=payload)
    data = msg.encode()
    # kind u8 + seq u32 + step u32 + t f64 + n u16 = 19 bytes, then 8 per float
    assert HEADER_BYTES == 1 + 4 + 4 + 8 + 2
    assert len(data) == msg.nbytes == message_bytes(len(payload)) == 19 + 8 * len(payload)
    assert Message.decode(data) == msg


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
    np.testing.assert_array_equal(f.lost(t, np.random.default_rng(0)), f.in_outage(t))


def test_loss_probability_statistics():
    f = LinkFaults(loss=0.2)
    lost = f.lost(np.zeros(20_000), np.random.default_rng(1))
    sd = math.sqrt(0.2 * 0.8 / 20_000)
    assert abs(lost.mean() - 0.2) < 5 * sd


# ------------------------------------------------------------------ schedules: exact counts

SCRIPT_300 = {"simulation.duration": 3.0, **QUIET}


def _window(lo, hi):
    return scripted(lambda n: 1.0 if lo <= n < hi else 0.0)


CASES = {
    # name: (schedule, e_th, u(step), down, up, received steps, taught steps, windows, checks)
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


@pytest.mark.parametrize("name", list(CASES))
def test_schedule_message_counts(name):
    sched, e_th, policy, down, up, received, taught, windows, checks = CASES[name]
    res, link = run_linear(policy, {**SCRIPT_300, "link.schedule": sched, "link.e_th": [e_th]})
    s, n = res.summary, 300
    assert s["spikes"] == 0  # precondition of the script: u_hat = 0 throughout
    assert s["steps"] == n
    assert s["messages_down"] == down
    assert s["messages_up"] == up
    assert s["bytes_down"] == down * CONTROL_BYTES
    assert s["bytes_up"] == up * HEADER_BYTES
    assert s["link_duty_cycle"] == pytest.approx(received / n, abs=1e-12)
    assert int(res.records.received.sum()) == received
    assert s["taught_fraction"] == pytest.approx(taught / n, abs=1e-12)
    assert s["learning_windows"] == windows
    assert s["checks"] == checks
    assert s["weight_updates"] == taught * s["substeps"]  # eta > 0: every taught sub-step
    assert s["messages_lost"] == 0
    # the per-step message counts of the dataset add up to the same totals
    assert int(res.dataset.messages_down.sum()) == down
    assert int(res.dataset.messages_up.sum()) == up
    log = link.log.table()
    assert len(log) == down + up
    assert np.sum(log["kind"] == Kind.CONTROL) == down
    # sequence numbers count up without gaps, each direction on its own
    for is_down in (True, False):
        seq = log["seq"][(log["kind"] == Kind.CONTROL) == is_down]
        np.testing.assert_array_equal(np.sort(seq), np.arange(seq.size))


def test_seed_scripted_windows_and_events():
    res, link = run_linear(_window(100, 200), {**SCRIPT_300, "link.e_th": [0.5]})
    rec = res.records
    taught = np.zeros(300, bool)
    taught[:50] = taught[100:200] = True
    np.testing.assert_array_equal(rec.taught.astype(bool), taught)
    np.testing.assert_array_equal(np.nonzero(rec.checks)[0], [50, 100, 150, 200, 250])
    log = link.log.table()
    up = log[log["kind"] != Kind.CONTROL]
    assert [(Kind(k), int(st)) for k, st in zip(up["kind"], up["step"], strict=True)] == [
        (Kind.SUBSCRIBE, 0), (Kind.UNSUBSCRIBE, 50), (Kind.REQUEST, 100),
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


def test_random_loss_in_the_stream():
    p = 0.3
    for seed in range(20):  # a seed whose SUBSCRIBE got through (a lost one: see below)
        res, link = run_linear(scripted(lambda n: 1.0), {
            "simulation.duration": 10.0, **QUIET, "link.schedule": "always", "link.loss": p,
            "network.seed": seed})
        if not link.log.table()["lost"][0]:
            break
    n = 1000
    s = res.summary
    assert s["messages_down"] == n  # lost messages are counted as sent
    lost = link.log.table()
    lost = lost[lost["kind"] == Kind.CONTROL]["lost"]
    assert int(lost.sum()) == link.stats.lost_down
    assert s["messages_lost"] == link.stats.lost_down + link.stats.lost_up
    # a lost message is a step without the teacher; a delivered one is a taught step
    np.testing.assert_array_equal(res.records.received.astype(bool), ~lost)
    np.testing.assert_array_equal(res.records.taught.astype(bool), ~lost)
    assert abs(lost.mean() - p) < 5 * math.sqrt(p * (1 - p) / n)


def test_outages_deliver_nothing_inside_the_windows():
    windows = [[0.2, 0.35], [0.6, 0.61]]
    res, link = run_linear(scripted(lambda n: 1.0), {
        "simulation.duration": 1.0, **QUIET, "link.schedule": "always", "link.outages": windows})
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
    assert res.summary["messages_up"] == 6  # the lost request is still counted as sent
    assert res.summary["messages_down"] == 54  # no reply to the lost request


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
    assert res.summary["messages_down"] == n - L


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


def test_a_lost_subscribe_starts_no_stream():
    for seed in range(20):
        res, link = run_linear(scripted(lambda n: 1.0), {
            "simulation.duration": 0.4, **QUIET, "link.schedule": "always", "link.loss": 0.5,
            "network.seed": seed})
        log = link.log.table()
        sub = log[log["kind"] == Kind.SUBSCRIBE]
        if sub["lost"][0]:
            break
    else:
        pytest.fail("no seed lost the subscribe")  # P = 0.5 ** 20
    assert not res.records.received.any()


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
    up = log[log["kind"] != Kind.CONTROL]
    # the check at 100 (from the stream) is below threshold: unsubscribe; requests at 150..250
    assert [(Kind(k), int(st)) for k, st in zip(up["kind"], up["step"], strict=True)] == [
        (Kind.SUBSCRIBE, 0), (Kind.UNSUBSCRIBE, 100), (Kind.REQUEST, 150),
        (Kind.REQUEST, 200), (Kind.REQUEST, 250)]
    taught = np.zeros(300, bool)
    taught[:100] = True
    taught[50] = False
    np.testing.assert_array_equal(rec.taught.astype(bool), taught)
    assert s["messages_down"] == 101 + 3 and s["messages_lost"] == 1


def test_a_lost_unsubscribe_keeps_the_cloud_streaming_until_the_next_request():
    """The cloud streams on after a lost UNSUBSCRIBE (counted, ignored by the edge) until the
    edge's next request tells it the edge is on its own."""
    from neuroedge.link import CloudService, InProcessLink

    B = np.array([[0.0], [1.0]])
    cloud = CloudService(lambda x, t: np.array([1.0]), np.eye(2), B * DT, [1.0, 0.0], DT, 300)
    link = InProcessLink(cloud, LinkFaults(outages=((0.5, 0.51),)))
    link.subscribe(0, 0.0)
    u, ok = link.stream(0, 50, 0.0, DT)
    assert ok.all()
    link.unsubscribe(50, 0.5)  # lost in the outage
    link.discard(51, 100, DT)  # the edge is on its own, the cloud still streams
    assert link.stats.messages_down == 50 + 49
    link.request(100, 1.0)  # tells the cloud: not taught any more
    link.discard(101, 150, DT)
    assert link.stats.messages_down == 50 + 49 + 1
    assert link.stats.lost_up == 1


@pytest.mark.parametrize("sched", ["teach:3.0", "cut:3.0"])
def test_a_cut_after_the_end_of_the_run_is_no_cut(sched):
    res, link = run_linear(scripted(lambda n: 1.0), {
        "simulation.duration": 0.5, **QUIET, "link.schedule": sched})
    assert res.summary["steps"] == 50
    assert "normalized_control_error_after_cut" not in res.summary
    assert res.records.received[:50].all() if sched.startswith("teach") else True
