"""Issue 11, "Defects on bad input and signals": each case, through the CLI or the API, ends
in one line naming what is wrong (exit 2), a clear verdict, or exit 130 with what was kept."""

from __future__ import annotations

import json
import os
import re
import selectors
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import neuroedge as ne
from neuroedge import NeuroedgeError
from neuroedge.cli.main import main
from neuroedge.plants import LTIPlant

SHORT = ["--set", "simulation.duration=0.5", "--no-figures"]
A, B = [[0.0, 1.0], [-2.0, 0.0]], [[0.0], [1.0]]


def _one_line(capsys, rc, want, code=2):
    err = capsys.readouterr().err
    lines = err.strip("\n").split("\n")
    assert rc == code, err
    assert len(lines) == 1, err
    assert want in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def no_run(monkeypatch):
    """Any run started is a failure of the test: the error must come before."""
    def boom(*a, **k):
        raise AssertionError("the run started")
    monkeypatch.setattr("neuroedge.sim.runner.run", boom)


@pytest.mark.parametrize("args, want", [
    (["--seed", "-1"], "network.seed must be >= 0"),
    (["--set", "network.seed=1.5"], "network.seed must be an integer"),
    (["--set", "network.k=true"], "network.k must be a number, not a boolean"),
    (["--set", "link.latency_steps=true"], "link.latency_steps must be an integer, not a bool"),
    (["--set", "link.latency_steps=1000000000"], "link.latency_steps = 1000000000 is not "
                                                 "shorter than the run"),
    (["--set", "link.outages=[[-5, -1]]"], "link.outages entries must be [t0, t1] with 0 <= t0"),
    (["--set", "link.outages=[[100, 200]]"], "starts at or after the end of the run"),
    (["--set", "controller.alphaa1=0.3"], "unknown scenario key 'controller.alphaa1'"),
    (["--set", "safety.monitor=1"], "safety.monitor must be true or false"),
])
def test_bad_value_is_one_line_before_running(args, want, tmp_path, capsys, no_run):
    rc = main(["run", "linear", *SHORT, *args, "--out", str(tmp_path / "o")])
    _one_line(capsys, rc, want)
    assert not (tmp_path / "o").exists()


def test_out_is_a_file(tmp_path, capsys, no_run):
    f = tmp_path / "afile"
    f.write_text("x")
    rc = main(["run", "linear", *SHORT, "--out", str(f)])
    _one_line(capsys, rc, "is a file, not a folder")


def test_out_under_a_file(tmp_path, capsys, no_run):
    f = tmp_path / "afile"
    f.write_text("x")
    rc = main(["run", "linear", *SHORT, "--out", str(f / "sub")])
    _one_line(capsys, rc, "lies under a file")


def test_out_unwritable(tmp_path, capsys, no_run):
    if os.geteuid() == 0:  # root writes anywhere a mode allows: use a read-only file system
        target = "/sys/neuroedge-out"
        if not os.path.isdir("/sys") or os.access("/sys", os.W_OK) and _writable("/sys"):
            pytest.skip("no unwritable folder available")
    else:
        d = tmp_path / "ro"
        d.mkdir()
        d.chmod(0o500)
        target = str(d / "out")
    rc = main(["run", "linear", *SHORT, "--out", target])
    _one_line(capsys, rc, "cannot write in")


def _writable(d: str) -> bool:
    import tempfile
    try:
        with tempfile.TemporaryFile(dir=d):
            return True
    except OSError:
        return False


def test_out_checked_for_sweep_and_autonomy(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    rc = main(["sweep", "linear", "--N", "5", "--seeds", "1", "--out", str(f)])
    _one_line(capsys, rc, "is a file")
    rc = main(["autonomy", "linear", "--cut", "3", "--seeds", "1", "--out", str(f)])
    _one_line(capsys, rc, "is a file")


def test_huge_network_refused_up_front(tmp_path, capsys):
    rc = main(["run", "linear", *SHORT, "--N", "1000000", "--out", str(tmp_path / "o")])
    line = _one_line(capsys, rc, "of memory")
    assert "TiB" in line and "network.N = 1000000" in line


def test_memory_estimate_counts_the_weights():
    from neuroedge.sim.records import estimate_bytes
    # the N x N fast weights and D^T D alone, for N = 1e6
    assert estimate_bytes(1000, 2, 1, 10**6, 10**6) > 2 * 8 * 10**12


@pytest.mark.parametrize("seeds", ["0", "-2"])
def test_autonomy_without_seeds_is_an_error(seeds, tmp_path, capsys):
    rc = main(["autonomy", "linear", "--cut", "3", "--seeds", seeds, "--no-nengo",
               "--out", str(tmp_path / "o")])
    _one_line(capsys, rc, "--seeds must be >= 1")
    with pytest.raises(NeuroedgeError, match="seeds"):
        from neuroedge.studies.autonomy import compare
        compare("linear", 3.0, seeds=[], nengo=False)


@pytest.mark.parametrize("seeds", ["0", "-1"])
def test_zoo_without_seeds_is_an_error_and_writes_nothing(seeds, tmp_path, capsys,
                                                          monkeypatch):
    def boom(*a, **k):
        raise AssertionError("the zoo started")
    monkeypatch.setattr("neuroedge.studies.zoo.zoo_study", boom)
    rc = main(["zoo", "--seeds", seeds, "--out", str(tmp_path / "z")])
    _one_line(capsys, rc, f"--seeds must be >= 1, got {seeds}")
    assert not (tmp_path / "z").exists()


@pytest.mark.parametrize("args, want", [
    (["--N", "10", "--set", "network.N=20"],
     "--N and --set network.N both set network.N: give one"),
    (["--link", "always", "--set", "link.schedule=seed"],
     "--link and --set link.schedule both set link.schedule: give one"),
    (["--seed", "1", "--set", "network.seed=2"], "--seed and --set network.seed both set"),
    (["--eta", "0.1", "--set", "network.eta=0.2"], "--eta and --set network.eta both set"),
    (["--no-plasticity", "--set", "network.eta=0.2"],
     "--no-plasticity and --set network.eta both set network.eta"),
    (["--no-plasticity", "--set", "teaching.rehearsal_eta=0.2"],
     "--no-plasticity and --set teaching.rehearsal_eta both set teaching.rehearsal_eta"),
    (["--N", "10", "--set", "network={N=20}"], "--N and --set network both set network.N"),
    (["--N", "10", "--set", "network.N=10"], "--N and --set network.N both set"),  # even equal
])
def test_an_option_and_a_set_of_the_same_key_is_an_error(args, want, tmp_path, capsys,
                                                         no_run):
    rc = main(["run", "linear", *SHORT, *args, "--out", str(tmp_path / "o")])
    _one_line(capsys, rc, want)
    assert not (tmp_path / "o").exists()


def test_a_key_set_twice_with_two_values_is_an_error(tmp_path, capsys, no_run):
    """--set network.N=10 --set network.N=20 ran N = 20 and said nothing of the 10."""
    rc = main(["run", "linear", *SHORT, "--set", "network.N=10", "--set", "network.N=20",
               "--out", str(tmp_path / "o")])
    _one_line(capsys, rc, "--set network.N is given twice, with 10 and 20: give it once")
    assert not (tmp_path / "o").exists()


def test_a_scenario_name_and_a_scenario_file_together_is_an_error(tmp_path, capsys, no_run):
    """run linear --scenario auto.toml ran auto and ignored linear, silently."""
    f = tmp_path / "auto.toml"
    f.write_text((Path(ne.__file__).parent / "config" / "scenarios" / "auto.toml").read_text())
    rc = main(["run", "linear", "--scenario", str(f), "--out", str(tmp_path / "o")])
    _one_line(capsys, rc, "give a SCENARIO name or --scenario FILE, not both")
    assert not (tmp_path / "o").exists()


def test_an_option_beside_a_set_of_another_key_is_fine():
    from neuroedge.config.scenario import set_spelling

    sets = {"network.k": 3.0, "network": {"seed": 2}, "link.loss": 0.1}
    assert set_spelling(sets, "network.N") is None
    assert set_spelling(sets, "network.seed") == "network"
    assert set_spelling(sets, "link.schedule") is None
    assert set_spelling({"network.N.x": 1}, "network.N") is None


@pytest.mark.parametrize("name", ["../../etc/x", "/tmp/x", ".hidden", "a/b"])
def test_a_name_that_leaves_results_is_an_error(name, tmp_path, capsys, monkeypatch, no_run):
    """Without --out the run goes to results/NAME: a name with a path in it is refused, from
    --set or from a scenario file, before anything is written."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    rc = main(["run", "linear", *SHORT, "--set", f"name={name}"])
    _one_line(capsys, rc, f"name must be a non-empty string of letters, digits, '.', '_' and "
                          f"'-', not starting with '.', got {name!r}")
    f = tmp_path / "mine.toml"
    text = (Path(ne.__file__).parent / "config" / "scenarios" / "linear.toml").read_text()
    f.write_text(text.replace('name = "linear"', f'name = "{name}"'))
    rc = main(["run", str(f), *SHORT])
    _one_line(capsys, rc, f"got {name!r}")
    assert sorted(tmp_path.rglob("*")) == [f, work]


def test_a_link_key_file_that_is_not_hex_says_so(tmp_path):
    from neuroedge.link.wire import load_key

    f = tmp_path / "edge.key"
    want = "^" + re.escape(f"link key file '{f}' is not hex")
    for text in ("zz", "0123456789abcdef0123456789abcdef0", "a raw key, not hex, 29 bytes"):
        f.write_text(text + "\n")
        f.chmod(0o600)
        with pytest.raises(NeuroedgeError, match=want):
            load_key(f)
    f.write_text("zz")
    with pytest.raises(NeuroedgeError, match="edge.key' is not hex"):
        ne.run("linear", overrides={"simulation.duration": 0.2, "link.key_file": str(f)})
    f.write_text("00" * 32)  # hex of 32 bytes is a key
    assert load_key(f) == bytes(32)


def test_scenario_dev_null_and_folder(tmp_path, capsys):
    rc = main(["run", "--scenario", "/dev/null"])
    _one_line(capsys, rc, "is not a regular file")
    rc = main(["run", "--scenario", str(tmp_path)])
    _one_line(capsys, rc, "is a folder, not a TOML file")


def test_plant_with_a_string_dt_is_one_line():
    with pytest.raises(NeuroedgeError, match="dt must be a number"):
        LTIPlant(A, B, "x")


def test_controller_returning_a_string_is_one_line():
    with pytest.raises(NeuroedgeError, match="the controller returned 'abc' at t=0"):
        ne.run("linear", controller=lambda x, t: "abc",
               overrides={"simulation.duration": 0.2})


def test_controller_returning_1e300_gives_a_verdict_not_nan():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = ne.run("linear", controller=lambda x, t: np.array([1e300]),
                     overrides={"simulation.duration": 1.0})
    s = res.summary
    assert s["verdict"] == "diverged"
    json.dumps(s, allow_nan=False)  # no NaN or inf anywhere in the summary
    assert "state_deviation_max" in s["nonfinite_metrics"]
    assert s["state_deviation_max"] is None


def test_numpy_integer_is_an_integer():
    scn = ne.load_scenario("linear", {"network.N": np.int64(10), "network.seed": np.int32(3)})
    assert scn.network.N == 10 and type(scn.network.N) is int
    assert type(scn.network.seed) is int
    assert ne.NetworkParams(N=np.int64(7)).N == 7


def test_spike_counts_cannot_overflow():
    """``plant.x0 = [5e5, 2e5]``: u is huge, a greedy neuron fires more than an int16 holds in
    one step; the counts stay exact and positive."""
    res = ne.run("linear", overrides={"plant.x0": [5e5, 2e5], "simulation.duration": 0.3,
                                      "link.u_max": 1e12})  # the link bounds u otherwise
    spikes = res.records.spikes
    assert spikes.dtype == np.int64
    assert spikes.max() > np.iinfo(np.int16).max  # would have wrapped before
    assert res.summary["spikes"] == int(spikes.sum()) > 0
    assert res.summary["energy_pJ"] > 0


def test_ctrl_c_during_run_exits_130_and_says_nothing_was_written(monkeypatch, tmp_path,
                                                                  capsys):
    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr("neuroedge.sim.runner.run", interrupted)
    out = tmp_path / "o"
    rc = main(["run", "linear", *SHORT, "--out", str(out)])
    _one_line(capsys, rc, "interrupted: nothing was written", code=130)
    assert not out.exists()
    # a folder holding an earlier run's files: they are not this run's, and the line says so
    out.mkdir()
    for name in ("result.nc", "summary.json"):
        (out / name).write_text("an earlier run")
    rc = main(["run", "linear", *SHORT, "--out", str(out)])
    _one_line(capsys, rc, f"nothing was written (the run had not finished); {out} still holds "
                          "an earlier run's result.nc, summary.json", code=130)


def test_ctrl_c_during_sweep_exits_130_and_says_what_was_kept(monkeypatch, tmp_path, capsys):
    out = tmp_path / "s"

    def interrupted(scn, grid, seeds, *, out, **k):
        (out / "runs").mkdir(parents=True)
        (out / "runs" / "N5_seed0.json").write_text("{}")
        raise KeyboardInterrupt
    monkeypatch.setattr("neuroedge.studies.sweep.sweep", interrupted)
    rc = main(["sweep", "linear", "--N", "5", "--seeds", "2", "--out", str(out)])
    line = _one_line(capsys, rc, "interrupted: 1 finished run(s) kept in", code=130)
    assert "resume" in line


def _start_cli(args: list[str]) -> subprocess.Popen:
    """``neuroedge ARGS`` in its own process group, as a shell starts a job: a Ctrl-C at the
    terminal is a SIGINT to every process of the group."""
    script = Path(sys.executable).with_name("neuroedge")
    cmd = [str(script)] if script.is_file() else [
        sys.executable, "-c", "from neuroedge.cli.main import entry; entry()"]
    return subprocess.Popen([*cmd, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})


def _ctrl_c(proc: subprocess.Popen, timeout: float = 60.0) -> tuple[int, str, str]:
    """SIGINT to the process group; its exit code, stdout and stderr within ``timeout`` s."""
    os.killpg(proc.pid, signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"still running {timeout} s after Ctrl-C")
    return proc.returncode, out, err


def _wait_for(proc: subprocess.Popen, ready, timeout: float, what: str) -> str:
    """Read ``proc``'s stdout until ``ready(text so far)``; fail after ``timeout`` s."""
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    text, t_end = "", time.monotonic() + timeout
    while not ready(text):
        if proc.poll() is not None:
            pytest.fail(f"exited ({proc.returncode}) before {what}: {proc.stderr.read()}")
        if time.monotonic() > t_end:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            pytest.fail(f"no {what} within {timeout} s")
        if sel.select(timeout=0.2):
            text += proc.stdout.readline()
    sel.close()
    return text


def test_real_ctrl_c_during_run(tmp_path):
    """A real SIGINT in the middle of a long run: exit 130, one line, no file written."""
    out = tmp_path / "o"
    # 300,000 steps: about 5 s of loop on a free core, longer than the test waits
    proc = _start_cli(["run", "linear", "--set", "simulation.duration=3000", "--no-figures",
                       "--out", str(out)])
    _wait_for(proc, lambda t: "running linear" in t, 120, "start line")
    time.sleep(1.0)  # into the simulation (the line is printed just before it starts)
    assert proc.poll() is None, "the run ended before the Ctrl-C"
    rc, _, err = _ctrl_c(proc)
    lines = err.strip("\n").split("\n")
    assert rc == 130, err
    assert len(lines) == 1 and lines[0] == (
        "neuroedge: interrupted: nothing was written (the run had not finished)"), err
    assert not out.exists()


@pytest.mark.parametrize("jobs", [1, 2])
def test_real_ctrl_c_during_sweep(tmp_path, jobs):
    """A real SIGINT to the sweep (and its workers) once some runs are stored: exit 130, one
    line with the number of runs kept, each of them complete, no sweep.nc, no temporary file."""
    out = tmp_path / "s"
    args = ["sweep", "linear", "--N", "5,10", "--seeds", "40", "--jobs", str(jobs), "--set",
            "simulation.duration=2.0", "--out", str(out)]
    proc = _start_cli(args)
    runs = out / "runs"
    t_end = time.monotonic() + 180
    def stored():  # finished run files (pathlib's "*" also matches the ".N..json" temporaries)
        return sorted(f for f in runs.glob("*.json") if not f.name.startswith("."))

    while not (runs.is_dir() and len(stored()) >= 2):
        assert proc.poll() is None, f"exited ({proc.returncode}): {proc.stderr.read()}"
        assert time.monotonic() < t_end, "no run stored within 180 s"
        time.sleep(0.1)
    rc, _, err = _ctrl_c(proc)
    lines = err.strip("\n").split("\n")
    assert rc == 130, err
    assert len(lines) == 1, err
    kept = stored()
    assert lines[0] == (f"neuroedge: interrupted: {len(kept)} finished run(s) kept in {out}/runs "
                        "(no sweep.nc); run the same command again to resume")
    assert 2 <= len(kept) < 80  # interrupted mid-sweep
    for f in kept:  # what is kept is whole: every file parses and holds its run's summary
        rec = json.loads(f.read_text())
        assert "normalized_control_error" in json.dumps(rec)
    # no temporary file of the atomic writes left behind, nothing that looks finished
    assert sorted(out.rglob("*")) == sorted([runs, *kept])
    assert not (out / "sweep.nc").exists()


def test_scenario_tables_validated_at_load():
    with pytest.raises(NeuroedgeError, match="unknown scenario key 'controller.alphaa1'"):
        ne.load_scenario("linear", {"controller.alphaa1": 0.3})
    with pytest.raises(NeuroedgeError, match=r"obstacles\[0\]\.radius must be > 0"):
        ne.load_scenario("rendezvous-static", {"obstacles": [{"center": [0, 0, 0],
                                                              "radius": -1}]})
    with pytest.raises(NeuroedgeError, match="controller.Q has shape"):
        ne.load_scenario("linear", {"controller.Q": [[1, 0, 0]] * 3})
    with pytest.raises(NeuroedgeError, match="plant.variant must be one of"):
        ne.load_scenario("rendezvous", {"plant.variant": "kepler"})


def test_sweep_with_a_misspelt_controller_key_fails_up_front(no_run):
    from neuroedge.studies.sweep import sweep
    with pytest.raises(NeuroedgeError, match="unknown scenario key 'controller.QQ'"):
        sweep("linear", [5, 10], 2, overrides={"controller.QQ": 1.0})


def test_summary_of_a_good_run_has_no_nan():
    """A metric that is not defined (no untaught step in a run taught throughout) is None and
    named, not NaN; the verdict is unaffected."""
    s = ne.run("linear", overrides={"simulation.duration": 0.5}).summary
    json.dumps(s, allow_nan=False)
    assert s["verdict"] == "ok"
    assert s["normalized_control_error_untaught"] is None
    assert s["nonfinite_metrics"] == ["normalized_control_error_untaught"]


def test_front_page_bad_input_section():
    from neuroedge.studies.badinput import CASES, bad_input_section
    sec = bad_input_section(None, True)
    assert len(sec.rows) == len(CASES)
    for r in sec.rows:
        assert r["message"] != "NOT REJECTED" and "\n" not in r["message"], r


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signal masks")
@pytest.mark.parametrize("at", ["create", "close", "write", "replace"])
def test_a_ctrl_c_anywhere_in_atomic_write_leaves_no_temporary(tmp_path, at):
    """A Ctrl-C while atomic_write creates, closes, writes or renames its temporary leaves no
    file behind, in a fresh process with other threads running (OpenBLAS's: a process-directed
    SIGINT may be handed to any of them, so holding it back in the main thread is no guard).
    The SIGINT is sent from inside the call, right after the step named by ``at``."""
    code = f"""
import os, signal, threading, time
import numpy as np  # OpenBLAS's threads
from pathlib import Path
from neuroedge import io
busy = threading.Thread(target=lambda: time.sleep(30), daemon=True)
busy.start()  # one more thread in any case
at = {at!r}
def ctrl_c():
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.05)  # the handler runs at the next bytecode of the main thread
real_open, real_close, real_replace = os.open, os.close, os.replace
def fake_open(*a, **k):
    fd = real_open(*a, **k)
    if at == "create":
        ctrl_c()
    return fd
def fake_close(fd):
    real_close(fd)
    if at == "close":
        ctrl_c()
def fake_replace(a, b):
    if at == "replace":
        ctrl_c()
    real_replace(a, b)
io.os.open, io.os.close, io.os.replace = fake_open, fake_close, fake_replace
def write(p):
    Path(p).write_text("x")
    if at == "write":
        ctrl_c()
try:
    io.atomic_write(Path({str(tmp_path)!r}) / "x.json", write)
    print("no-interrupt")
except KeyboardInterrupt:
    print("interrupted")
"""
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env).stdout.split()
    assert out == ["interrupted"]
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, want", [
    (["faults", "linear-autonomy", "--seeds", "1", "--set", "link.loss=0.3"],
     "--set link.loss sets link.loss, which faults sets itself from --loss: give it there"),
    (["faults", "linear-autonomy", "--seeds", "1", "--set", "network={seed=5}"],
     "--set network sets network.seed, which faults sets itself from --seeds"),
    (["faults", "linear-autonomy", "--silence", "0,0.5@1", "--set", "network.silence_at=2"],
     "--set network.silence_at sets network.silence_at, which faults sets itself from "
     "--silence F@T"),
    (["zoo", "--plant", "pendulum", "--seeds", "1", "--set", "network.seed=5"],
     "--set network.seed sets network.seed, which zoo sets itself from --seeds"),
    (["autonomy", "linear", "--cut", "3", "--seeds", "1", "--set", "link.schedule=always"],
     "--set link.schedule sets link.schedule, which autonomy sets itself from --cut"),
    (["autonomy", "linear", "--cut", "3", "--seeds", "1", "--set", "teaching.design=probe"],
     "--set teaching.design sets teaching.design, which autonomy sets itself from --design"),
    (["sweep", "linear", "--N", "5", "--seeds", "1", "--set", "network.seed=2"],
     "--set network.seed sets network.seed, which the sweep sets itself from its grid"),
])
def test_a_set_of_a_key_the_study_sets_itself_is_an_error(args, want, tmp_path, capsys):
    """faults --set link.loss=0.3 ran every setting at its own --loss (0) and recorded the 0.3
    as applied; zoo and faults --set network.seed ran the grid's seeds; autonomy --set
    link.schedule replaced its cut. Each is one line, exit 2, nothing written."""
    rc = main([*args, "--out", str(tmp_path / "o")])
    _one_line(capsys, rc, want)
    assert not (tmp_path / "o").exists()


def test_a_sweep_over_N_of_an_auto_scenario_is_an_error(tmp_path, capsys):
    """sweep auto --N 5,10 ran two identical rows (the cloud chose N = 50 for both) and
    reported a +0.00 % change from N = 5 to N = 10."""
    rc = main(["sweep", "auto", "--N", "5,10", "--seeds", "1", "--out", str(tmp_path / "o")])
    _one_line(capsys, rc, "a sweep over N needs network.config = 'manual'")
    assert not (tmp_path / "o").exists()


def test_network_keys_that_auto_does_not_use_are_warned_about(tmp_path, capsys):
    """run auto --N 5 ran N = 50 and printed 'auto: N=5, ..., eta=0.001' above its table:
    now a one-line warning names the key and the network run, the summary keeps it, and the
    header shows the network run."""
    import json

    rc = main(["run", "auto", "--N", "5", "--set", "simulation.duration=4", "--no-figures",
               "--out", str(tmp_path / "o")])
    cap = capsys.readouterr()
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert rc == 0 and s["N"] != 5
    want = (f"network.config = 'auto': the cloud chose the network, so network.N is not used "
            f"(the network run: N = {s['N']}, eta = {s['eta']:.4g})")
    assert f"neuroedge: warning: {want}" in cap.err.replace("\n", "")
    assert any(w.startswith(want) for w in s["warnings"])
    assert f"auto: N={s['N']}, seed=0" in cap.out and "N=5," not in cap.out


@pytest.mark.parametrize("sets", [["link.e_th=[0.1, 0.2]"], ["controller.R=[[1e-20]]"]])
def test_an_error_found_while_the_run_is_built_comes_before_the_running_line(sets, tmp_path,
                                                                              capsys):
    """'running linear: 1000 steps ...' was printed before these errors, as if the run had
    started: it now comes once the run is checked and built."""
    rc = main(["run", "linear", *[a for s in sets for a in ("--set", s)],
               "--out", str(tmp_path / "o")])
    assert rc == 2 and "running" not in capsys.readouterr().out


def test_apf_on_a_plant_without_a_3d_position_says_so(tmp_path, capsys):
    """controller.kind = 'apf' on the 2-state workbench said 'nominal(x, t) must return 3
    components, got 1', naming an internal function: it now names the plant's sizes."""
    three = ["--set", "plant.A=[[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]", "--set",
             "plant.B=[[1.0], [0.0], [0.0]]", "--set", "plant.x0=[1.0, 1.0, 1.0]", "--set",
             "controller.Q=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]"]
    rc = main(["run", "linear", "--set", "controller.kind=apf", *three, "--set",
               "obstacles=[{center=[1.0, 1.0, 0.0], radius=0.5}]", "--out", str(tmp_path / "o")])
    _one_line(capsys, rc, "controller.kind = 'apf' pushes a 3-D position (the state's first 3 "
                          "entries) with 3 inputs; the cloud's model has 3 state(s) and 1 input(s)")


@pytest.mark.parametrize("plant", [
    {"A": [[0.0]], "B": [[1.0]], "x0": [1.0]},  # ran, its one state read as (x, x, x)
    {},  # the workbench's 2 states: a traceback from the metrics after the whole run
])
def test_obstacles_on_a_plant_without_a_3d_position_are_one_line(plant):
    ov = {"obstacles": [{"center": [1.0, 0.0, 0.0], "radius": 0.5}],
          "simulation.duration": 0.5, **{f"plant.{k}": v for k, v in plant.items()}}
    if plant:
        ov["controller.Q"] = [[1.0]]
    with pytest.raises(ne.NeuroedgeError, match=r"\[\[obstacles\]\] are keep-out spheres "
                                                r"around a 3-D position .* the plant has "
                                                rf"{len(plant.get('x0', [0, 0]))} state"):
        ne.run("linear", overrides=ov)


@pytest.mark.parametrize("flag", [["--no-plasticity"], ["--eta", "0.5"]])
def test_a_learning_flag_under_auto_is_one_line(tmp_path, capsys, flag):
    """run auto --no-plasticity gave the auto run bit for bit: the cloud chose eta anyway."""
    rc = main(["run", "auto", *flag, "--no-figures", "--out", str(tmp_path / "o")])
    _one_line(capsys, rc, f"{flag[0]} sets network.eta, which the cloud chooses under "
                          "network.config = 'auto'")
    assert not (tmp_path / "o").exists()


def test_a_plant_object_short_of_the_protocol_or_of_its_model_is_one_line():
    """A plant without dt was an AttributeError from assembly; one declaring 2 inputs against
    a 1-input cloud model a reshape error; one whose step returns 3 states for 2 a broadcast
    error from the cloud-on-plant reference, which did not name step."""
    import numpy as np

    model = ne.LTIPlant([[0, 1], [-2, 0]], [[0], [1]], 0.01, [5.0, 2.0])

    class Plant:
        n_states, n_inputs, dt = 2, 1, 0.01

        def __init__(self):
            self.state = np.array([5.0, 2.0])

        def step(self, u):
            self.state = self.state + self.dt * np.array([self.state[1],
                                                          -2 * self.state[0] + u[0]])
            return self.state

    class NoDt(Plant):
        dt = property(lambda self: (_ for _ in ()).throw(AttributeError("dt")))

    class TwoInputs(Plant):
        n_inputs = 2

    class ThreeStates(Plant):
        def step(self, u):
            return np.r_[super().step(u), 0.0]

    ov = {"simulation.duration": 0.2}
    for plant, want in ((NoDt(), r"the plant \(NoDt\) has no dt: a plant is an object with "
                                 r"state, step, n_states, n_inputs, dt"),
                        (TwoInputs(), r"the plant has 2 state\(s\) and 2 input\(s\), its cloud "
                                      r"model 2 and 1"),
                        (ThreeStates(), r"ThreeStates.step\(u\) returned shape \(3,\), "
                                        r"expected \(2,\)")):
        with pytest.raises(ne.NeuroedgeError, match=want):
            ne.run("linear", plant=plant, cloud_model=model, overrides=ov)


def test_a_kind_changed_by_set_names_the_key_the_old_kind_left(tmp_path, capsys):
    """--set controller.kind=lqr on a cbf scenario said "unknown scenario key
    'controller.alpha1'", a key the user never typed: it now says whose key it is and how to
    change the kind."""
    rc = main(["run", "rendezvous-static", "--set", "controller.kind=lqr", "--no-figures",
               "--out", str(tmp_path / "o")])
    _one_line(capsys, rc, "unknown scenario key 'controller.alpha1' for controller.kind = 'lqr' "
                          "(its keys: Q, R, kind); it is a key of kind 'cbf', kept by --set")


def test_run_arguments_of_the_wrong_kind_are_one_line():
    """plant=5, overrides=5, progress=5, link=5, cloud_model=5, cloud_reference=5,
    free_summary=5, load_scenario(None) and RunResult.write into a file were AttributeErrors,
    TypeErrors and a FileExistsError from inside the library."""
    import pathlib
    import tempfile

    ov = {"simulation.duration": 0.2}
    for kw, want in (({"plant": 5}, r"the plant \(int\) has no state"),
                     ({"cloud_model": 5}, "cloud_model must be an LTI model"),
                     ({"cloud_reference": 5}, "cloud_reference must be"),
                     ({"progress": 5}, "progress must be callable"),
                     ({"link": 5}, "link must be callable"),
                     ({"free_summary": 5}, "free_summary must be")):
        with pytest.raises(ne.NeuroedgeError, match=want):
            ne.run("linear", overrides=ov, **kw)
    with pytest.raises(ne.NeuroedgeError, match="overrides must be a dict"):
        ne.run("linear", overrides=5)
    for bad in (None, 5):
        with pytest.raises(ne.NeuroedgeError, match="a scenario is a built-in name"):
            ne.load_scenario(bad)
    with pytest.raises(ne.NeuroedgeError, match="overrides must be a dict"):
        ne.load_scenario("linear", [("network.N", 5)])
    res = ne.run("linear", overrides=ov)
    with tempfile.TemporaryDirectory() as d:
        f = pathlib.Path(d) / "afile"
        f.write_text("x")
        with pytest.raises(ne.NeuroedgeError, match="is a file"):
            res.write(f)
        with pytest.raises(ne.NeuroedgeError, match="out must be a folder's path"):
            res.write(5)
