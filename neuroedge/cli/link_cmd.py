"""``neuroedge cloud serve`` and ``neuroedge edge run``: cloud and edge as two processes over
eclipse-zenoh (lock-step), and the helper behind ``neuroedge run --transport zenoh``.

:func:`register` adds the commands to a typer app; ``cli/main.py`` wires it in.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import subprocess
import sys
from pathlib import Path

import typer
from rich.console import Console

from neuroedge.cli import READING_HELP, SCENARIO_HELP, SET_HELP, Command, Reading, exit_for
from neuroedge.link.zenoh_transport import free_port  # noqa: F401 - re-exported
from neuroedge.sim.verdict import FAIL_ON_HELP

console = Console()
cloud_app = typer.Typer(help="The cloud side of the link, as its own process.",
                        no_args_is_help=True)
edge_app = typer.Typer(help="The edge side of the link, as its own process.",
                       no_args_is_help=True)


def _scenario(scenario: str, set_: list[str], key_file: Path | None, reading: str = "text"):
    from neuroedge.config.readings import reading_overrides
    from neuroedge.config.scenario import load_scenario, parse_set

    overrides = {**reading_overrides(str(reading), load_scenario(scenario)), **parse_set(set_)}
    if key_file is not None:
        overrides["link.key_file"] = str(key_file)
    return load_scenario(scenario, overrides)


@cloud_app.command("serve", cls=Command)
def cloud_serve(
    scenario: str = typer.Argument(..., metavar="SCENARIO", help=SCENARIO_HELP),
    listen: str = typer.Option(..., "--listen", help="endpoint, e.g. tcp/127.0.0.1:7447"),
    key_file: Path | None = typer.Option(None, "--key-file", help="the edge's key (hex); "
                                         "else NEUROEDGE_LINK_KEY"),
    set_: list[str] = typer.Option([], "--set", help=SET_HELP),
    reading: Reading = typer.Option(Reading.text, "--reading", help=READING_HELP),
    idle: float = typer.Option(60.0, "--idle", help="exit after this long without a frame (s)"),
    edges: int = typer.Option(1, "--edges", min=1, help="serve edges 0 .. EDGES-1 at once, edge i "
                              "with network.seed = i and its key in KEY_DIR/edge-i.key"),
    key_dir: Path | None = typer.Option(None, "--key-dir", help="folder of the edges' keys "
                                        "(with --edges)"),
    report: Path | None = typer.Option(None, "--report", help="write the cloud's counters "
                                       "(frames, datagrams, rejections by reason; CPU time "
                                       "with --edges) to this JSON file"),
    realtime: bool = typer.Option(False, "--realtime", help="the edge paces in real time "
                                  "(edge run --realtime): also log the wall-clock interval "
                                  "between its clock frames and the cloud's time per frame"),
) -> None:
    """Serve one edge of SCENARIO over zenoh until it says goodbye (or several: --edges).
    The cloud is clocked by the edge's clock frames, lock-step or real time alike.
    \f
    Parameters
    ----------
    scenario, listen, key_file, set_, reading, idle, edges, key_dir, report, realtime
        The command's arguments and options (``--help``).
    """
    from neuroedge.errors import NeuroedgeError
    from neuroedge.io import write_json
    from neuroedge.link.zenoh_transport import serve
    from neuroedge.sim.link_setup import cloud_endpoint, scenario_fingerprint

    if not idle > 0:
        raise NeuroedgeError(f"--idle must be > 0 seconds, got {idle:g}")
    if edges > 1 or key_dir is not None:
        _serve_many(scenario, listen, set_, edges, key_dir, idle, report, reading)
        return
    scn = _scenario(scenario, set_, key_file, reading)
    make = cloud_endpoint(scn)
    from neuroedge.link.zenoh_transport import open_session

    session = open_session(listen=listen)
    print(f"cloud: serving {scn.name} on {listen}", flush=True)
    try:
        out = serve(make, listen, scn.link.edge_id, session=session, idle_s=idle,
                    log=(lambda msg: print(f"cloud: {msg}", flush=True)) if realtime else None,
                    realtime=realtime, scenario=scenario_fingerprint(scn))
    except KeyboardInterrupt:
        from neuroedge.cli.main import interrupted

        interrupted("the cloud stopped serving (it writes nothing; the edge sees the link lost)")
    finally:
        _close(session)
    if report is not None:
        write_json(report, out)
    rejected = sum(out["messages_rejected"].values()) + sum(out["frames_rejected"].values())
    print(f"cloud: done after {out['steps']} clock frames, {out['epochs']} epoch(s), "
          f"{rejected} frame(s) rejected", flush=True)


def _close(session) -> None:
    """Close a zenoh session; a failure is one warning line on stderr, never an error."""
    import warnings

    from neuroedge.link.zenoh_transport import close_session

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        close_session(session)
    for w in caught:
        print(f"neuroedge: warning: {w.message}", file=sys.stderr, flush=True)


def _serve_many(scenario, listen, set_, edges, key_dir, idle, report, reading="text") -> None:
    from neuroedge.errors import NeuroedgeError
    from neuroedge.io import write_json
    from neuroedge.link.zenoh_transport import open_session, serve_many
    from neuroedge.sim.link_setup import cloud_endpoint, scenario_fingerprint

    if edges < 1 or key_dir is None:
        raise NeuroedgeError("--edges N needs N >= 1 and --key-dir DIR (DIR/edge-i.key)")
    makers = {}
    for i in range(edges):
        scn = _scenario(scenario, [*set_, f"network.seed={i}", f"link.edge_id={i}"],
                        Path(key_dir) / f"edge-{i}.key", reading)
        makers[i] = cloud_endpoint(scn)
    session = open_session(listen=listen)
    print(f"cloud: serving {edges} edges of {scenario} on {listen}", flush=True)
    try:
        out = serve_many(makers, listen, session=session, idle_s=idle,
                         scenario=scenario_fingerprint(scn))
    except KeyboardInterrupt:
        from neuroedge.cli.main import interrupted

        interrupted("the cloud stopped serving (nothing written: --report is written at the "
                    "end)")
    finally:
        _close(session)
    if report is not None:
        write_json(report, out)
    print(f"cloud: done: {out['datagrams']} datagrams in, {sum(out['sent'].values())} out, "
          f"{out['cpu_s']:.2f} s CPU over {out['wall_s']:.2f} s", flush=True)


@edge_app.command("run", cls=Command)
def edge_run(
    scenario: str = typer.Argument(..., metavar="SCENARIO", help=SCENARIO_HELP),
    connect: str = typer.Option(..., "--connect", help="the cloud's endpoint"),
    key_file: Path | None = typer.Option(None, "--key-file", help="this edge's key (hex); "
                                         "else NEUROEDGE_LINK_KEY"),
    set_: list[str] = typer.Option([], "--set", help=SET_HELP),
    reading: Reading = typer.Option(Reading.text, "--reading", help=READING_HELP),
    out: Path | None = typer.Option(None, "--out", help="output folder (default results/NAME)"),
    realtime: bool = typer.Option(False, "--realtime", help="real-time pacing: one control "
                                  "step per dt of wall clock (100 Hz at dt = 10 ms), never "
                                  "waiting for a slow cloud; records the wall-clock latency "
                                  "of u and the steps that overran"),
    wait_cloud: float = typer.Option(10.0, "--wait-cloud", help="how long to look for the "
                                     "cloud at the start (s); a cloud that comes back later "
                                     "in the run is found again whenever it answers"),
    fail_on: str = typer.Option("", "--fail-on", help=FAIL_ON_HELP),
) -> None:
    """Run SCENARIO's edge against a cloud on CONNECT; write result.nc and summary.json. The
    exit code is the verdict's, as for ``neuroedge run``.
    \f
    Parameters
    ----------
    scenario, connect, key_file, set_, reading, out, realtime, wait_cloud, fail_on
        The command's arguments and options (``--help``).
    """
    from neuroedge.cli.main import interrupted, print_summary, print_verdict, write_finished
    from neuroedge.errors import NeuroedgeError
    from neuroedge.io import check_output_dir
    from neuroedge.link.zenoh_transport import check_endpoint, open_session
    from neuroedge.sim.link_setup import zenoh_link_factory
    from neuroedge.sim.runner import run

    if not wait_cloud > 0:
        raise NeuroedgeError(f"--wait-cloud must be > 0 seconds, got {wait_cloud:g}")
    scn = _scenario(scenario, set_, key_file, reading)
    out = check_output_dir(out or Path("results") / scn.name)  # before the run, as run's
    session = open_session(connect=check_endpoint(connect))
    try:  # the session is closed after the results are written: a failure to close is a warning
        console.print(f"edge: looking for the cloud on {connect} for up to {wait_cloud:g} s")
        try:
            res = run(scn, link=zenoh_link_factory(connect, realtime=realtime, scenario=scn,
                                                   find_s=wait_cloud, session=session))
        except KeyboardInterrupt:
            interrupted("nothing was written (the edge's run had not finished)")
        write_finished(lambda: res.write(out), out)
    finally:
        _close(session)
    print_summary(res.summary, f"{scn.name} over zenoh ({connect})")
    print_verdict(res.summary)
    console.print(f"wrote {out / 'result.nc'}, {out / 'summary.json'}")
    exit_for([res.summary.get("verdict")], fail_on)


@contextlib.contextmanager
def local_cloud(scenario: str, overrides: dict, key_file: str | None = None,
                realtime: bool = False):
    """A ``neuroedge cloud serve`` child process on a free loopback port; yields the link
    factory of an edge connected to it; the child is ended on exit.

    Parameters
    ----------
    scenario : str
        Name or TOML file.
    overrides : dict
        Dotted scenario keys (passed to the child as ``--set``).
    key_file : str, optional
        The key file (default: a fresh random key handed over in the environment).
    realtime : bool
        Real-time pacing (``--realtime`` of both sides).

    Yields
    ------
    callable
        The link factory.
    """
    from neuroedge.link.wire import KEY_ENV
    from neuroedge.sim.link_setup import zenoh_link_factory

    ep = f"tcp/127.0.0.1:{free_port()}"
    env = dict(os.environ)
    if key_file is None and env.get(KEY_ENV) is None:
        env[KEY_ENV] = secrets.token_hex(32)
    extra = ["--key-file", str(key_file)] if key_file is not None else []
    child = start_cloud_process(scenario, ep, overrides, env=env, idle=30.0,
                                extra=[*extra, *(["--realtime"] if realtime else [])])
    try:
        old = os.environ.get(KEY_ENV)
        os.environ[KEY_ENV] = env.get(KEY_ENV, old or "")
        try:
            yield zenoh_link_factory(ep, realtime=realtime)
        finally:
            if old is None:
                os.environ.pop(KEY_ENV, None)
            else:
                os.environ[KEY_ENV] = old
        with contextlib.suppress(subprocess.TimeoutExpired):
            child.wait(timeout=5)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=5)


def start_cloud_process(scenario: str, ep: str, overrides: dict | None = None, env=None,
                        idle: float = 30.0, extra=()) -> subprocess.Popen:
    """Start ``neuroedge cloud serve SCENARIO --listen EP`` as a child process and wait for
    its "serving" line; a one-line error (the child ended) if it does not come.

    Parameters
    ----------
    scenario : str
    ep : str
        The endpoint to listen on.
    overrides : dict, optional
        Dotted scenario keys (``--set``).
    env : dict, optional
        The child's environment (default: this one).
    idle : float
        ``--idle`` (s).
    extra : sequence of str
        More arguments (``--key-file F``, ``--realtime``).

    Returns
    -------
    subprocess.Popen
        The child (its stdout a text pipe); the caller ends it.
    """
    from neuroedge.config.scenario import toml_value
    from neuroedge.link.zenoh_transport import require_zenoh

    require_zenoh()  # here, in one line, rather than as the child's failure to start
    sets = []
    for k, v in (overrides or {}).items():
        sets += ["--set", f"{k}={toml_value(v)}"]
    cmd = [sys.executable, "-c", "from neuroedge.cli.main import entry; entry()", "cloud",
           "serve", str(scenario), "--listen", ep, "--idle", f"{idle:g}", *sets, *extra]
    child = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True)
    line = child.stdout.readline()
    if "serving" not in line:
        rest = ""
        if child.poll() is None:
            child.kill()
        child.wait(timeout=5)
        rest = child.stdout.read()
        raise_error(f"the cloud process did not start: {(line + rest).strip()}")
    return child


def raise_error(msg: str):
    """Raise a :class:`NeuroedgeError`.

    Parameters
    ----------
    msg : str
    """
    from neuroedge.errors import NeuroedgeError

    raise NeuroedgeError(msg)


def register(app: typer.Typer) -> None:
    """Add ``cloud`` and ``edge`` to ``app``.

    Parameters
    ----------
    app : typer.Typer
    """
    app.add_typer(cloud_app, name="cloud")
    app.add_typer(edge_app, name="edge")
    app.command("keygen", cls=Command)(keygen)
    app.command("attack", cls=Command)(attack_cmd)


def attack_cmd(
    scenario: str = typer.Argument(..., metavar="SCENARIO", help=SCENARIO_HELP),
    attacks: str = typer.Option(",".join(("forgery", "replay", "malformed", "flood",
                                          "impersonation")), "--attacks",
                                help="the attacks to run, separated by commas"),
    rate: float = typer.Option(2000.0, "--rate", help="the flood's forged datagrams per "
                               "second, each way"),
    set_: list[str] = typer.Option([], "--set", help=SET_HELP),
    out: Path | None = typer.Option(None, "--out", help="output folder (default "
                                    "results/attack-NAME)"),
) -> None:
    """Attack SCENARIO's link over a live zenoh pair (lock-step), as an outsider would:
    forged, replayed, malformed, flooded and impersonated samples from a router on the path,
    against the same pair with nobody on it. Prints the table, writes attack.json.
    \f
    Parameters
    ----------
    scenario, attacks, rate, set_, out
        The command's arguments and options (``--help``).
    """
    from rich.table import Table

    from neuroedge.config.scenario import load_scenario, parse_set
    from neuroedge.io import check_output_dir, write_json
    from neuroedge.link.wire import KEY_ENV
    from neuroedge.studies.attack import attack

    scn = load_scenario(scenario, parse_set(set_))
    out = check_output_dir(out or Path("results") / f"attack-{scn.name}")
    if scn.link.key_file is None and os.environ.get(KEY_ENV) is None:
        os.environ[KEY_ENV] = secrets.token_hex(32)  # both ends are in this process

    def say(row):
        err, clear = row.get("error_after_cut"), row.get("min_clearance_m")
        console.print(f"{row['attack']}: {row.get('verdict', row.get('crashed'))}, "
                      f"{row.get('counted_total', 0)} counted, error after the cut "
                      f"{'-' if err is None else f'{err:.3g}'}, min clearance "
                      f"{'-' if clear is None else f'{clear:.3g} m'}, "
                      f"{'holds' if row['holds'] else 'DOES NOT HOLD'}")

    rows = attack(scn, [a.strip() for a in attacks.split(",") if a.strip()], rate=rate,
                  progress=say)
    wide = console if console.is_terminal else Console(width=160)
    table = Table(title=f"attacks on {scn.name} over zenoh (lock-step)")
    for col in ("attack", "sent up/down", "counted by reason", "verdict", "error after cut",
                "min clearance (m)", "holds"):
        table.add_column(col)
    for r in rows:
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(r.get("counted", {}).items()))
        err, clear = r.get("error_after_cut"), r.get("min_clearance_m")
        table.add_row(r["attack"], f"{r['sent_up']}/{r['sent_down']}", reasons or "-",
                      str(r.get("verdict", r.get("crashed"))),
                      "-" if err is None else f"{err:.3g}",
                      "-" if clear is None else f"{clear:.3g}", "yes" if r["holds"] else "NO")
    wide.print(table)
    write_json(out / "attack.json", {"scenario": scn.name, "rows": rows})
    console.print(f"wrote {out / 'attack.json'}")


def keygen(path: Path = typer.Argument(..., help="the key file to write (never overwritten)")
           ) -> None:
    """Write a fresh random link key (32 bytes, hex) to PATH, readable by its owner only
    (mode 0600); give the same file to `cloud serve` and `edge run` (--key-file).
    \f
    Parameters
    ----------
    path : Path
    """
    from neuroedge.link.wire import write_key

    console.print(f"wrote a new link key to {write_key(path)} (mode 0600)")

