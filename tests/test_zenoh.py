"""The eclipse-zenoh transport on loopback: lock-step equality with the in-process transport,
two processes, bad endpoints and keys. Every test is bounded in time and leaves no process
(the cloud runs in a daemon thread that exits on the edge's goodbye, or in a child process
that the fixture kills)."""

from __future__ import annotations

import json
import re
import socket
import threading
import time

import numpy as np
import pytest

import neuroedge as ne
from neuroedge import NeuroedgeError
from neuroedge.cli.link_cmd import free_port, start_cloud_process
from neuroedge.cli.main import main
from neuroedge.config.scenario import load_scenario
from neuroedge.link.wire import Codec, Dims, Kind
from neuroedge.link.zenoh_transport import check_endpoint, open_session, serve
from neuroedge.sim.link_setup import cloud_endpoint, zenoh_link_factory

pytest.importorskip("zenoh")
KEY = "00112233445566778899aabbccddeeff" * 2


@pytest.fixture
def key_env(monkeypatch):
    monkeypatch.setenv("NEUROEDGE_LINK_KEY", KEY)


def _cloud_thread(scn, ep):
    th = threading.Thread(target=serve, args=(cloud_endpoint(scn), ep),
                          kwargs={"idle_s": 20}, daemon=True)
    th.start()
    return th


@pytest.mark.parametrize("overrides", [{"link.loss": 0.3}, {"link.latency_steps": 3}])
def test_lock_step_zenoh_equals_in_process(key_env, overrides):
    scn = load_scenario("linear-autonomy", overrides)
    ep = f"tcp/127.0.0.1:{free_port()}"
    th = _cloud_thread(scn, ep)
    rz = ne.run(scn, link=zenoh_link_factory(ep))
    th.join(10)
    assert not th.is_alive()  # the cloud ended on the edge's goodbye
    ri = ne.run(scn)
    np.testing.assert_array_equal(rz.records.spikes, ri.records.spikes)
    np.testing.assert_array_equal(rz.records.u_hat, ri.records.u_hat)
    np.testing.assert_array_equal(rz.records.taught, ri.records.taught)
    for k in ("normalized_control_error_after_cut", "messages_up", "messages_down",
              "bytes_up", "bytes_down", "messages_lost", "link_retries", "u_held_steps",
              "messages_rejected_cloud", "messages_other_session_cloud"):
        assert rz.summary[k] == ri.summary[k], k
    assert sum(rz.summary["messages_rejected"].values()) == 0


def test_the_cloud_in_another_peer_reports_what_it_rejected(key_env):
    """A datagram forged by a third peer on the edge's up key is rejected by the cloud, and
    the edge's summary says so, by reason, as one process says it (messages_rejected_cloud
    was missing over zenoh)."""
    from neuroedge.link.zenoh_transport import keys

    scn = load_scenario("linear-autonomy", {"simulation.duration": 2.0,
                                            "link.schedule": "teach:1.5",
                                            "network.k_anneal": [0.75, 1.5]})
    ep = f"tcp/127.0.0.1:{free_port()}"
    th = _cloud_thread(scn, ep)
    attacker = open_session(connect=ep)
    pub = attacker.declare_publisher(keys(0)[0])
    t_end = time.monotonic() + 10
    while not pub.matching_status.matching and time.monotonic() < t_end:
        time.sleep(0.01)  # the route to the cloud's subscriber (a lock-step run is quick)

    sent = []

    forged, _ = Codec(bytes(32), "edge", Dims(nx=2, m=1)).seal(Kind.HEARTBEAT_UP, 0, 0, 0.0)

    def tap(step, got):
        if 50 <= step <= 150 and step % 10 == 0:  # a few: the third peer's route may be late
            pub.put(b"D" + bytes(40))  # not a datagram of this link: a frame rejected
            pub.put(forged)  # a datagram of this link's format under another key
            sent.append(step)
        return []

    try:
        rz = ne.run(scn, link=zenoh_link_factory(ep, tap=tap))
    finally:
        attacker.close()
    th.join(10)
    s = rz.summary
    assert 1 <= s["messages_rejected_cloud"]["bad_mac"] <= len(sent)
    assert sum(s["messages_rejected_cloud"].values()) == s["messages_rejected_cloud"]["bad_mac"]
    assert 1 <= s["link_frames_rejected_cloud"]["malformed"] <= len(sent)
    assert s["messages_rejected_cloud"].keys() == ne.run(
        scn).summary["messages_rejected_cloud"].keys()


def test_run_transport_zenoh_two_processes(tmp_path):
    outs = {}
    for transport in ("zenoh", "inprocess"):
        outs[transport] = tmp_path / transport
        assert main(["run", "linear-autonomy", "--transport", transport, "--no-figures",
                     "--set", "link.loss=0.1", "--out", str(outs[transport])]) == 0
    z, i = (json.loads((outs[t] / "summary.json").read_text()) for t in ("zenoh", "inprocess"))
    for k in ("spikes", "normalized_control_error", "normalized_control_error_after_cut",
              "messages_up", "messages_down", "bytes_up", "bytes_down", "messages_lost"):
        assert z[k] == i[k], k


@pytest.mark.parametrize("ep", ["tcp/127.0.0.1", "tcp/127.0.0.1:0", "http/127.0.0.1:80",
                                "tcp/:7447", "tcp/127.0.0.1:99999"])
def test_bad_endpoints_are_one_line_errors(ep):
    with pytest.raises(NeuroedgeError, match="endpoint"):
        check_endpoint(ep)


def test_an_endpoint_that_cannot_bind_is_an_error():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(NeuroedgeError, match="cannot open a zenoh session"):
            open_session(listen=f"tcp/127.0.0.1:{port}")


def test_no_cloud_and_no_key_are_errors(monkeypatch, tmp_path):
    monkeypatch.delenv("NEUROEDGE_LINK_KEY", raising=False)
    ep = f"tcp/127.0.0.1:{free_port()}"
    assert main(["edge", "run", "linear-autonomy", "--connect", ep, "--out",
                 str(tmp_path / "e")]) == 2  # no key
    (tmp_path / "empty.key").write_text("")
    assert main(["cloud", "serve", "linear-autonomy", "--listen", ep, "--key-file",
                 str(tmp_path / "empty.key")]) == 2
    monkeypatch.setenv("NEUROEDGE_LINK_KEY", KEY)
    scn = load_scenario("linear-autonomy", {"simulation.duration": 0.5})
    with pytest.raises(NeuroedgeError, match="no cloud answered"):
        ne.run(scn, link=zenoh_link_factory(ep, timeout_s=0.5))


@pytest.fixture
def children():
    procs = []
    yield procs
    for p in procs:  # no process left behind
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)


def _start_cloud(scenario, ep, overrides, procs):
    procs.append(start_cloud_process(scenario, ep, overrides))
    return procs[-1]


def test_the_cloud_killed_and_restarted_the_edge_resynchronises(key_env, children):

    ov = {"simulation.duration": 8.0, "link.schedule": "teach:6.0",
          "network.k_anneal": [3.0, 6.0]}
    scn = load_scenario("linear-autonomy", ov)
    ep = f"tcp/127.0.0.1:{free_port()}"
    _start_cloud("linear-autonomy", ep, ov, children)
    state = {}

    def tap(step, got):
        if "killed" not in state and step >= 100:  # t = 1 s
            children[0].kill()  # SIGKILL
            children[0].wait()
            state["killed"] = step
            _start_cloud("linear-autonomy", ep, ov, children)  # up again within seconds
        return []

    t0 = time.perf_counter()
    res = ne.run(scn, link=zenoh_link_factory(ep, tap=tap))
    assert time.perf_counter() - t0 < 120
    s = res.summary
    assert state["killed"] == 100
    # silent for link.timeout_s, then declared lost; a new session opened; taught again
    assert s["link_lost_events"] == 1 and s["link_handshakes"] == 2
    (t_lost, t_back), = s["link_lost_periods"]
    assert t_lost == pytest.approx(1.0, abs=0.02) and 4.0 < t_back < 6.0
    taught = res.records.taught.astype(bool)
    assert taught[:100].all() and not taught[110:400].any()
    assert taught[int(t_back / 0.01) + 1:600].all()
    assert s["cloud_silent_steps"] > 0


def test_auto_over_zenoh_is_configured_and_checked_through_the_datagrams(key_env):
    """``auto``: the edge is built from the CONFIG datagram and the handover decided by the
    READY the cloud process sends on the edge's READOUT; the same run and bytes as
    in-process."""
    scn = load_scenario("auto")
    ep = f"tcp/127.0.0.1:{free_port()}"
    th = _cloud_thread(scn, ep)
    rz = ne.run(scn, link=zenoh_link_factory(ep))
    th.join(10)
    assert not th.is_alive()
    ri = ne.run(scn)
    np.testing.assert_array_equal(rz.records.spikes, ri.records.spikes)
    for k in ("messages_up", "messages_down", "bytes_up", "bytes_down", "handover_at_s",
              "ready_at_s", "verdict"):
        assert rz.summary[k] == ri.summary[k], k
    assert ri.summary["handover_at_s"] is not None


def test_realtime_pacing_latency_and_overruns(key_env):
    """``--realtime``: one step per dt of wall clock (the run cannot be faster than its
    teaching window), the wall-clock latency of u recorded, and a step held up on purpose
    (50 ms at the first step from 20 at which a datagram arrives: in real time one may not arrive
    at step 20 itself) counted as an overrun; bounded in time."""
    ov = {"simulation.duration": 1.0, "link.schedule": "teach:0.5",
          "network.k_anneal": [0.25, 0.5]}
    scn = load_scenario("linear-autonomy", ov)
    ep = f"tcp/127.0.0.1:{free_port()}"
    th = _cloud_thread(scn, ep)
    held = {}

    def tap(step, got):  # called at a step where datagrams arrived: the first from step 20
        if step >= 20 and "slept" not in held:
            held["slept"] = True
            time.sleep(0.05)  # the edge's step overruns its 10 ms budget
        return []

    t0 = time.perf_counter()
    res = ne.run(scn, link=zenoh_link_factory(ep, realtime=True, tap=tap))
    wall = time.perf_counter() - t0
    th.join(10)
    assert not th.is_alive()
    s = res.summary
    assert 0.5 <= wall < 60  # 50 taught steps at 10 ms each, at least
    assert s["realtime"] and s["realtime_steps"] >= 50
    assert s["realtime_overruns"] >= 1 and s["realtime_overrun_max_s"] >= 0.03
    assert s["u_wall_latency_samples"] >= 40
    assert 0 < s["u_wall_latency_p50_s"] <= s["u_wall_latency_p99_s"] <= s[
        "u_wall_latency_max_s"] < 5.0
    assert "realtime" not in ne.run(scn).summary  # lock-step in-process: no such keys


def test_realtime_needs_zenoh(tmp_path, capsys):
    assert main(["run", "linear-autonomy", "--realtime", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--realtime" in err[0]


def test_an_edge_refuses_a_cloud_of_another_scenario(key_env):
    """cloud serve of one scenario and edge run of another both exited 0, the edge reporting
    an error of 2.3 as a result. The cloud says the tables both must share (plant, controller,
    simulation, obstacles) when the edge connects; the edge refuses another one, naming the
    key, and runs with the same one (the link's keys may differ: faults are the edge's)."""
    from neuroedge.sim.link_setup import scenario_fingerprint

    ov = {"simulation.duration": 0.5, "link.schedule": "always"}
    edge_scn = load_scenario("linear", ov)
    for cloud_ov, want in (({"plant.x0": [1.0, 0.0]}, "its [plant] differs: plant.x0 is "
                                                      "[1.0, 0.0] on the cloud, [5.0, 2.0] here"),
                           ({"link.loss": 0.2}, None)):
        cloud_scn = load_scenario("linear", {**ov, **cloud_ov})
        ep = f"tcp/127.0.0.1:{free_port()}"
        th = threading.Thread(target=serve, args=(cloud_endpoint(cloud_scn), ep),
                              kwargs={"idle_s": 20, "scenario": scenario_fingerprint(cloud_scn)},
                              daemon=True)
        th.start()
        factory = zenoh_link_factory(ep, scenario=edge_scn)
        if want:
            with pytest.raises(NeuroedgeError, match=re.escape(
                    f"the cloud on {ep} serves another scenario: {want}; start both")):
                ne.run(edge_scn, link=factory)
        else:
            assert ne.run(edge_scn, link=factory).summary["taught_fraction"] == 1.0
        th.join(10)
        assert not th.is_alive()  # the cloud ended on the edge's goodbye


def test_edge_run_exits_3_on_a_diverged_run_and_checks_out_first(key_env, tmp_path):
    """edge run printed 'verdict: diverged' and exited 0 (run exits 3); with --out a file it
    ran the whole edge and then failed with a FileExistsError traceback."""
    (tmp_path / "afile").write_text("x")
    ep = f"tcp/127.0.0.1:{free_port()}"
    assert main(["edge", "run", "linear-autonomy", "--connect", ep, "--out",
                 str(tmp_path / "afile")]) == 2  # no cloud needed to say so
    unstable = ["--set", "plant.A=[[0.0, 1.0], [2.0, 0.0]]", "--set", "network.eta=0",
                "--set", "teaching.rehearsal_eta=0", "--set", "simulation.duration=4"]
    scn = load_scenario("linear-autonomy", {"plant.A": [[0.0, 1.0], [2.0, 0.0]],
                                            "network.eta": 0, "teaching.rehearsal_eta": 0,
                                            "simulation.duration": 4})
    th = _cloud_thread(scn, ep)
    assert main(["edge", "run", "linear-autonomy", "--connect", ep, *unstable, "--out",
                 str(tmp_path / "e")]) == 3
    th.join(10)
    s = json.loads((tmp_path / "e" / "summary.json").read_text())
    assert s["verdict"] == "diverged"


def test_the_readiness_record_is_the_same_over_zenoh(key_env):
    """Over zenoh the cloud's readiness check runs in the cloud's peer: the summary said 0
    checks, 0 passed beside ready_at_s = 2.5. The record is now the edge's view, the same on
    both links."""
    scn = load_scenario("auto", {"simulation.duration": 3.0})
    ep = f"tcp/127.0.0.1:{free_port()}"
    th = _cloud_thread(scn, ep)
    rz = ne.run(scn, link=zenoh_link_factory(ep)).summary
    th.join(10)
    ri = ne.run(scn).summary
    keep = ("checks", "answered", "passed")
    assert {k: rz["readiness"][k] for k in keep} == {k: ri["readiness"][k] for k in keep}
    assert rz["readiness"]["passed"] >= 1 and rz["ready_at_s"] == ri["ready_at_s"]
    assert rz["readiness"]["last"]["t"] == ri["readiness"]["last"]["t"]
    # the summary says which link carried the run
    assert rz["link_transport"] == f"zenoh {ep}" and ri["link_transport"] == "in-process"


def test_two_keys_say_so(key_env, tmp_path):
    """Cloud and edge with different keys: every frame of the edge fails the cloud's tag, so
    no epoch opens; the edge says a cloud listens but does not answer, and names the key."""
    other = tmp_path / "other.key"
    other.write_text("ff" * 32)
    other.chmod(0o600)
    cloud = load_scenario("linear-autonomy", {"simulation.duration": 2.0,
                                              "link.key_file": str(other)})
    edge = load_scenario("linear-autonomy", {"simulation.duration": 2.0})
    ep = f"tcp/127.0.0.1:{free_port()}"
    th = threading.Thread(target=serve, args=(cloud_endpoint(cloud), ep),
                          kwargs={"idle_s": 3}, daemon=True)
    th.start()
    with pytest.raises(NeuroedgeError, match="a cloud is listening on the zenoh link but did "
                       "not answer within 2 s: do the two sides hold the same key"):
        ne.run(edge, link=zenoh_link_factory(ep, find_s=2.0))
    th.join(10)
    assert not th.is_alive()


def test_sigterm_on_a_zenoh_run_ends_its_cloud_child_too(tmp_path):
    """run --transport zenoh sent SIGTERM left its cloud serve child orphaned: the signal
    ended the process without its cleanup. It is now handled as Ctrl-C."""
    import os
    import signal
    import subprocess
    import sys

    psutil = pytest.importorskip("psutil")
    proc = subprocess.Popen(
        [sys.executable, "-c", "from neuroedge.cli.main import entry; entry()", "run",
         "rendezvous", "--transport", "zenoh", "--no-figures", "--out", str(tmp_path / "o")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    try:
        for line in proc.stdout:  # the cloud child is up before the run starts
            if line.startswith("running"):
                break
        children = psutil.Process(proc.pid).children(recursive=True)
        assert children, "no cloud child"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 130 and "interrupted" in err, err
        gone, alive = psutil.wait_procs(children, timeout=10)
        assert not alive
    finally:
        if proc.poll() is None:
            proc.kill()


def test_every_sample_on_the_wire_is_a_sealed_datagram(key_env, monkeypatch):
    """Every payload either side publishes, frames of the transport included, is a datagram of
    the documented format whose tag verifies under the frame key or the epoch's key: nothing
    unauthenticated can start, pace or end either side."""
    import hashlib
    import hmac
    import struct

    from neuroedge.link import zenoh_transport as zt
    from neuroedge.link.wire import _HEADER, Frame

    published = []

    class Recorder:
        def __init__(self, pub):
            self.pub = pub

        def put(self, data):
            published.append(bytes(data))
            self.pub.put(data)

        def __getattr__(self, name):
            return getattr(self.pub, name)

    real_open = zt.open_session

    def recording_open(*a, **kw):
        sess = real_open(*a, **kw)

        class Wrapped:
            def declare_publisher(self, key):
                return Recorder(sess.declare_publisher(key))

            def __getattr__(self, name):
                return getattr(sess, name)

        return Wrapped()

    monkeypatch.setattr(zt, "open_session", recording_open)
    scn = load_scenario("linear-autonomy", {"simulation.duration": 1.0,
                                            "link.schedule": "teach:0.5",
                                            "network.k_anneal": [0.25, 0.5]})
    ep = f"tcp/127.0.0.1:{free_port()}"
    th = _cloud_thread(scn, ep)
    res = ne.run(scn, link=zenoh_link_factory(ep))
    th.join(10)
    assert not th.is_alive() and res.summary["taught_fraction"] > 0
    key = bytes.fromhex(KEY)
    attach = [d for d in published if d[3] == Frame.ATTACH]
    epochs = {(int(struct.unpack_from("<d", d, 32)[0]), _HEADER.unpack_from(d)[4])
              for d in attach}
    keys_ = [zt.frame_key(key)] + [zt.epoch_key(key, e, n) for e, n in epochs]
    kinds = {int(k) for k in Kind} | {int(k) for k in Frame}
    seen = set()
    for d in published:
        magic, ver, kind, edge, *_, n = _HEADER.unpack_from(d)
        assert (magic, ver, edge) == (b"NE", 2, 0) and kind in kinds
        assert len(d) == 48 + 8 * n
        assert any(hmac.compare_digest(hmac.new(k, d[:-16], hashlib.sha256).digest()[:16],
                                       d[-16:]) for k in keys_), kind
        seen.add(kind)
    assert {Frame.PROBE, Frame.ATTACH, Frame.CLOCK, Frame.DONE, Frame.BYE, Kind.HELLO,
            Kind.WELCOME, Kind.CONTROL} <= seen


def test_no_key_material_in_any_output_file_or_process_list(tmp_path, capsys):
    """The key (hex, and its bytes) appears in no line either process prints, no file of the
    run, and no command line of the processes (it travels in a 0600 file)."""
    kf = tmp_path / "edge.key"
    assert main(["keygen", str(kf)]) == 0
    key_hex = kf.read_text().strip()
    key = bytes.fromhex(key_hex)
    ep = f"tcp/127.0.0.1:{free_port()}"
    ov = {"simulation.duration": 1.0, "link.schedule": "teach:0.5",
          "network.k_anneal": [0.25, 0.5]}
    child = start_cloud_process("linear-autonomy", ep, ov,
                                extra=["--key-file", str(kf), "--report",
                                       str(tmp_path / "cloud.json")])
    try:
        cmdline = open(f"/proc/{child.pid}/cmdline", "rb").read()
        assert main(["edge", "run", "linear-autonomy", "--connect", ep, "--key-file", str(kf),
                     "--set", "simulation.duration=1.0", "--set", "link.schedule='teach:0.5'",
                     "--set", "network.k_anneal=[0.25, 0.5]", "--out", str(tmp_path / "e")]) == 0
        child.wait(timeout=20)
        cloud_out = child.stdout.read()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=5)
    printed = capsys.readouterr()
    texts = [printed.out, printed.err, cloud_out, cmdline.decode(errors="replace")]
    for f in (tmp_path / "e").iterdir():
        texts.append(f.read_bytes().decode("latin-1"))
    texts.append((tmp_path / "cloud.json").read_text())
    for t in texts:
        assert key_hex not in t and key_hex.upper() not in t
        assert key.decode("latin-1") not in t
    assert "done after" in cloud_out and json.loads((tmp_path / "cloud.json").read_text())[
        "steps"] > 0


def test_a_session_that_fails_to_close_keeps_the_run_and_its_exit_code(key_env, tmp_path,
                                                                      monkeypatch, capsys):
    """zenoh's close timing out (under a flood) was an exception inside run(): rc 1, no
    summary.json, no result.nc. The edge writes its results first, and a failure to close is a
    one-line warning."""
    from neuroedge.link import zenoh_transport as zt

    real_open = zt.open_session

    class Stuck:
        def __init__(self, sess):
            self.sess = sess

        def close(self):
            self.sess.close()
            raise RuntimeError("close operation timed out")

        def __getattr__(self, name):
            return getattr(self.sess, name)

    ov = {"simulation.duration": 0.5, "link.schedule": "teach:0.3",
          "network.k_anneal": [0.1, 0.3]}
    scn = load_scenario("linear-autonomy", ov)
    ep = f"tcp/127.0.0.1:{free_port()}"
    th = _cloud_thread(scn, ep)
    monkeypatch.setattr(zt, "open_session", lambda *a, **kw: Stuck(real_open(*a, **kw)))
    rc = main(["edge", "run", "linear-autonomy", "--connect", ep, "--set",
               "simulation.duration=0.5", "--set", "link.schedule='teach:0.3'", "--set",
               "network.k_anneal=[0.1, 0.3]", "--out", str(tmp_path / "e")])
    th.join(10)
    err = capsys.readouterr().err
    assert rc == 0
    assert (tmp_path / "e" / "summary.json").is_file() and (tmp_path / "e" / "result.nc").is_file()
    assert "warning: the zenoh session did not close cleanly: close operation timed out" in err


def test_an_edge_killed_and_restarted_rejoins_its_running_cloud_at_once(tmp_path, children):
    """A restarted edge's sequence numbers start again at 1, and the cloud rejected them as
    replays (252 datagrams, the rendezvous not learned). Now the new edge process opens a new
    transport epoch: the cloud serves it at once with a fresh session, and the run completes
    as a run with nobody killed does."""
    import os
    import signal
    import subprocess
    import sys

    kf = tmp_path / "edge.key"
    assert main(["keygen", str(kf)]) == 0
    ov = {"simulation.duration": 3.0, "link.schedule": "teach:1.5",
          "network.k_anneal": [0.75, 1.5]}
    sets = ["--set", "simulation.duration=3.0", "--set", "link.schedule='teach:1.5'",
            "--set", "network.k_anneal=[0.75, 1.5]"]
    ep = f"tcp/127.0.0.1:{free_port()}"
    children.append(start_cloud_process("linear-autonomy", ep, ov, extra=[
        "--key-file", str(kf), "--report", str(tmp_path / "cloud.json")]))
    edge = [sys.executable, "-c", "from neuroedge.cli.main import entry; entry()", "edge",
            "run", "linear-autonomy", "--connect", ep, "--key-file", str(kf), *sets]
    first = subprocess.Popen([*edge, "--realtime", "--out", str(tmp_path / "first")],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    children.append(first)
    line = first.stdout.readline()
    assert "looking for the cloud" in line, line
    time.sleep(1.5)  # in real time: mid-way through the teaching window
    assert first.poll() is None
    os.kill(first.pid, signal.SIGKILL)
    first.wait(timeout=10)
    again = subprocess.run([*edge, "--out", str(tmp_path / "again")], capture_output=True,
                           text=True, timeout=120)
    assert again.returncode == 0, again.stdout + again.stderr
    children[0].wait(timeout=20)  # the cloud ends on the restarted edge's goodbye
    s = json.loads((tmp_path / "again" / "summary.json").read_text())
    clean = ne.run(load_scenario("linear-autonomy", ov)).summary
    for k in ("normalized_control_error_after_cut", "taught_fraction", "messages_down",
              "verdict"):
        assert s[k] == clean[k], k
    assert sum(s["messages_rejected_cloud"].values()) == 0 and s["link_handshakes"] == 1
    report = json.loads((tmp_path / "cloud.json").read_text())
    assert report["epochs"] == 2 and not (tmp_path / "first" / "summary.json").exists()


class _FakeZenoh:
    """A zenoh session stand-in: publishers collect what is put."""

    def __init__(self):
        self.out = []

    def declare_publisher(self, key):
        return type("P", (), {"put": lambda _, data: self.out.append(bytes(data))})()

    def declare_subscriber(self, key):
        return None


def test_epochs_a_replayed_probe_or_hello_of_an_old_epoch_opens_nothing(key_env):
    """The cloud's side of the epochs, frame by frame: a new edge process's PROBE and CLOCK
    open a new epoch with a fresh session; the old process's PROBE is refused, its CLOCK is
    of no epoch in force, and its HELLO fails the new epoch's tag."""
    import secrets

    from neuroedge.link.protocol import EdgeEndpoint
    from neuroedge.link.wire import _HEADER, Frame
    from neuroedge.link.zenoh_transport import _EdgeServer, _frame_codec, epoch_key

    scn = load_scenario("linear-autonomy")
    key = bytes.fromhex(KEY)
    fake = _FakeZenoh()
    srv = _EdgeServer(fake, 0, cloud_endpoint(scn))

    def edge_process():
        codec = _frame_codec(key, "edge", 0)
        return codec, secrets.randbits(32) or 1

    def attach(codec, epoch):
        probe, _ = codec.seal(Frame.PROBE, epoch, 0, 0.0)
        srv.take(probe)
        head = _HEADER.unpack_from(fake.out[-1])
        assert head[2] == Frame.ATTACH and head[6] == _HEADER.unpack_from(probe)[5]
        nonce = head[4]
        clock, _ = codec.seal(Frame.CLOCK, nonce, -(1 << 31), 0.0)
        srv.take(clock)
        return probe, clock, nonce

    c1, e1 = edge_process()
    probe1, clock1, n1 = attach(c1, e1)
    dims = srv.cloud.dims
    hello_edge = EdgeEndpoint(epoch_key(key, e1, n1), dims, srv.cloud.params, scn.dt,
                              lambda *a: None)
    sent = []
    hello_edge._send_cb = lambda data, *a: sent.append(data)
    hello_edge.open(0)
    srv.take(sent[-1])  # the first process's HELLO, taken in its epoch
    clock, _ = c1.seal(Frame.CLOCK, n1, 0, 0.0)
    srv.take(clock)
    assert srv.cloud.peer and srv.epochs == 1
    session1 = srv.cloud.session
    # the edge process restarts: a new epoch, a fresh endpoint, at once
    c2, e2 = edge_process()
    _, _, n2 = attach(c2, e2)
    assert srv.epochs == 2 and not srv.cloud.peer and n2 != n1
    before = srv.frames.rejected["replay"]
    srv.take(probe1)  # the old process's PROBE, replayed: refused
    assert srv.frames.rejected["replay"] == before + 1
    other = srv.frames.other_session
    srv.take(clock1)  # its CLOCK: no epoch in force names that nonce
    assert srv.frames.other_session == other + 1 and srv.epochs == 2
    bad = srv.cloud.codec.rejected["bad_mac"]
    srv.take(sent[-1])  # its HELLO: sealed with the old epoch's key
    assert srv.cloud.codec.rejected["bad_mac"] == bad + 1 and not srv.cloud.peer
    assert srv.cloud.session != session1
