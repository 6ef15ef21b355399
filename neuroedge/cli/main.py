"""The ``neuroedge`` command line. Every command calls the public Python API."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from neuroedge.cli import (
    FIGURES_HELP,
    JOBS_HELP,
    READING_HELP,
    SCENARIO_HELP,
    SEEDS_HELP,
    SET_HELP,
    DeprecatedOption,
    Design,
    GroupedCommands,
    Reading,
    Schedule,
    Transport,
    VideoFormat,
    exit_for,
    tidy_help,
)
from neuroedge.errors import NeuroedgeError
from neuroedge.io import check_output_dir, write_json
from neuroedge.sim.verdict import EXIT_BAD_INPUT, EXIT_INTERRUPTED, FAIL_ON_HELP

RUNNING, STUDIES, LINK, INSPECTING = ("Running scenarios", "Studies", "The link",
                                      "Inspecting and rendering")


class _Commands(GroupedCommands):
    panels = (RUNNING, STUDIES, LINK, INSPECTING)
    order = ("run", "sweep", "faults", "warmup",  # running scenarios
             "reproduce", "autonomy", "compare", "zoo", "suite", "readings",  # studies
             "cloud", "edge", "keygen", "attack",  # the link
             "scenarios", "plot", "animate")  # inspecting and rendering
    #: the heading of each command in ``neuroedge --help``
    panel_of = {**dict.fromkeys(("run", "sweep", "faults", "warmup"), RUNNING),
                **dict.fromkeys(("reproduce", "autonomy", "compare", "zoo", "suite",
                                 "readings"), STUDIES),
                **dict.fromkeys(("cloud", "edge", "keygen", "attack"), LINK),
                **dict.fromkeys(("scenarios", "plot", "animate"), INSPECTING)}


app = typer.Typer(
    cls=_Commands,
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Neuromorphic cloud-edge control: reproduce and extend the seed's experiments.",
)
console = Console()
if not console.is_terminal:  # files and pipes: room for the wide tables
    console = Console(width=160)


def _version(value: bool) -> None:
    if value:
        from neuroedge import __version__

        print(f"neuroedge {__version__}")
        raise typer.Exit(0)


@app.callback()
def _options(version: bool = typer.Option(False, "--version", callback=_version,
                                          is_eager=True, help="print the version and exit")):
    """Neuromorphic cloud-edge control: reproduce and extend the seed's experiments."""

SUMMARY_ROWS = [
    ("normalized_control_error", "normalized control error ||u-u_hat||/||u|| (end of step)",
     "{:.4g}"),
    ("normalized_control_error_applied", "  ... of the u the plant held (causal)", "{:.4g}"),
    ("normalized_control_error_taught", "  ... at taught steps", "{:.4g}"),
    ("normalized_control_error_untaught", "  ... at steps without the teacher", "{:.4g}"),
    ("normalized_control_error_after_cut", "  ... after the cut", "{:.4g}"),
    ("normalized_control_error_applied_after_cut", "  ... after the cut, causal", "{:.4g}"),
    ("control_mse", "control MSE", "{:.3e}"),
    ("state_deviation_max", "max plant deviation from the cloud", "{:.4g}"),
    ("state_deviation_max_after_cut", "  ... after the cut", "{:.4g}"),
    ("state_deviation_max_after_handover", "  ... after the handover", "{:.4g}"),
    ("state_deviation_rel", "relative plant deviation", "{:.4g}"),
    ("final_position_error_m", "final position error (m)", "{:.4g}"),
    ("final_position_error_cloud_m", "  ... of the cloud's own loop (m)", "{:.4g}"),
    ("ready_at_s", "ready at (s)", "{:.2f}"),
    ("handover_at_s", "handed over at (s)", "{:.2f}"),
    ("spikes", "spikes", "{:d}"),
    ("spike_fraction", "spikes / (N x steps)", "{:.4%}"),
    ("spike_fraction_substeps", "spikes / (N x sub-steps)", "{:.4%}"),
    ("spikes_live", "  ... in the live run", "{:d}"),
    ("energy_pJ", "energy at 23.6 pJ/spike (pJ)", "{:.4g}"),
    ("energy_pJ_live", "  ... in the live run", "{:.4g}"),
    ("energy_loihi_ops_pJ", "energy, Loihi op level (pJ)", "{:.4g}"),
    ("energy_loihi_ops_pJ_live", "  ... in the live run", "{:.4g}"),
    ("energy_conventional_pJ", "energy, conventional fp32 (pJ)", "{:.4g}"),
    ("energy_conventional_pJ_live", "  ... in the live run", "{:.4g}"),
    ("energy_radio_pJ", "radio energy of the link's bytes (pJ)", "{:.4g}"),
    ("messages_down", "messages cloud -> edge", "{:d}"),
    ("messages_up", "messages edge -> cloud", "{:d}"),
    ("link_duty_cycle", "link duty cycle (live run)", "{:.1%}"),
    ("rehearsal_messages", "rehearsal messages cloud -> edge", "{:d}"),
    ("link_duty_cycle_total", "link duty cycle, rehearsal + live steps", "{:.1%}"),
    ("learning_windows", "learning windows", "{:d}"),
    ("weight_updates", "weight updates (sub-steps with learning, rehearsal included)",
     "{:d}"),
    ("weight_updates_live", "  ... in the live run", "{:d}"),
    ("u_wall_latency_p50_s", "u delivered after its step began, wall clock, p50 (s)",
     "{:.4g}"),
    ("u_wall_latency_p99_s", "  ... p99 (s)", "{:.4g}"),
    ("realtime_overruns", "real-time steps that overran their period", "{:d}"),
    ("realtime_unanswered_steps", "real-time steps without the cloud's answer in time",
     "{:d}"),
    ("wall_s", "wall time of the loop (s)", "{:.3f}"),
]


def print_summary(summary: dict, title: str) -> None:
    """The main metrics of a run's summary as a table on the console.

    Parameters
    ----------
    summary : dict
        The run's summary.
    title : str
    """
    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, label, fmt in SUMMARY_ROWS:
        if key in summary:
            v = summary[key]
            if v is None:  # e.g. never ready: say so, not "None"
                table.add_row(label, "never" if key == "ready_at_s" else "-")
                continue
            try:
                table.add_row(label, fmt.format(v))
            except (ValueError, TypeError):
                table.add_row(label, str(v))
    console.print(table)


@app.command("run")
def run_cmd(
    scenario: str | None = typer.Argument(None, metavar="SCENARIO", help=SCENARIO_HELP),
    N: int | None = typer.Option(None, "--N", min=1, help="number of neurons"),
    seed: int | None = typer.Option(None, "--seed", help="random seed of the network"),
    eta: float | None = typer.Option(
        None, "--eta", help="network.eta, the live run's learning rate (0: no learning in the "
        "live run; a rehearsal keeps teaching.rehearsal_eta, see --no-plasticity)"),
    no_plasticity: bool = typer.Option(
        False, "--no-plasticity", help="no learning anywhere: network.eta = 0 and "
        "teaching.rehearsal_eta = 0 (the slow weights stay at zero)"),
    link: str | None = typer.Option(None, "--link",
                                     help="schedule: seed, always, cut:T, teach:T or handover:T"),
    set_: list[str] = typer.Option([], "--set", help=SET_HELP),
    reading: Reading = typer.Option(Reading.text, "--reading", help=READING_HELP),
    scenario_file: Path | None = typer.Option(
        None, "--scenario", hidden=True, help="deprecated: give the file as SCENARIO"),
    out: Path | None = typer.Option(None, "--out", help="output folder (default results/NAME)"),
    figures: bool = typer.Option(True, "--figures/--no-figures", help=FIGURES_HELP[:-1] +
                                 "; `neuroedge plot` draws them later)"),
    compare_free: bool = typer.Option(
        False, "--compare-free/--no-compare-free", help="with obstacles: also run the "
        "obstacle-free twin (the same plan, its cloud the nominal LQR) for energy_pJ_free, "
        "spikes_free and energy_increase_vs_free; about doubles the run's time"),
    transport: Transport = typer.Option(
        Transport.inprocess, "--transport", help="inprocess, or zenoh: the cloud in a child "
        "process over loopback (lock-step)"),
    realtime: bool = typer.Option(False, "--realtime", help="with --transport zenoh: "
                                  "real-time pacing (one step per dt of wall clock) instead "
                                  "of lock-step"),
    fail_on: str = typer.Option("", "--fail-on", help=FAIL_ON_HELP),
) -> None:
    """Run one scenario; write result.nc and summary.json; print a summary and its verdict;
    then draw the figures. The exit code is the verdict's (after writing the results): 0 ok,
    3 diverged, 4 keepout-entered; with --fail-on also 5 not-ready, 6 degraded
    (docs/verdicts.md)."""
    from neuroedge.config.scenario import load_scenario, parse_set, set_spelling
    from neuroedge.sim.runner import run
    from neuroedge.sim.verdict import parse_fail_on

    parse_fail_on(fail_on)  # before the run
    sets = parse_set(set_)
    options = []  # (the option, the scenario key it sets, its value)
    if N is not None:
        options.append(("--N", "network.N", N))
    if seed is not None:
        options.append(("--seed", "network.seed", seed))
    if eta is not None:
        options.append(("--eta", "network.eta", eta))
    if no_plasticity:
        if eta not in (None, 0):
            raise NeuroedgeError(f"--no-plasticity contradicts --eta {eta}")
        options = [o for o in options if o[0] != "--eta"]
        options += [("--no-plasticity", "network.eta", 0.0),
                    ("--no-plasticity", "teaching.rehearsal_eta", 0.0)]
    if link is not None:
        options.append(("--link", "link.schedule", link))
    overrides = dict(sets)
    for flag, key, value in options:
        given = set_spelling(sets, key)
        if given is not None:
            raise NeuroedgeError(f"{flag} and --set {given} both set {key}: give one")
        overrides[key] = value
    if scenario is None and scenario_file is None:
        raise NeuroedgeError("give a SCENARIO: a built-in scenario name or a TOML file")
    if scenario is not None and scenario_file is not None:
        raise NeuroedgeError(f"give a SCENARIO name or --scenario FILE, not both (got "
                             f"{scenario!r} and {str(scenario_file)!r})")
    from neuroedge.config.readings import reading_overrides

    name = scenario_file if scenario_file is not None else scenario
    overrides = {**reading_overrides(str(reading), load_scenario(name)), **overrides}
    scn = load_scenario(name, overrides)
    if scenario_file is not None:  # once the file is read (bad input stays one line)
        warnings.warn(DeprecatedOption("--scenario FILE is deprecated and will be removed: "
                                       "give the file as SCENARIO (neuroedge run FILE)"),
                      stacklevel=2)
    flag = "--no-plasticity" if no_plasticity else ("--eta" if eta is not None else None)
    if flag and scn.network_config == "auto":  # the cloud's choice replaced it, bit for bit
        raise NeuroedgeError(f"{flag} sets network.eta, which the cloud chooses under "
                             "network.config = 'auto': add --set network.config=manual")
    out = check_output_dir(out or Path("results") / scn.name)
    if realtime and transport != "zenoh":
        raise NeuroedgeError("--realtime needs --transport zenoh (in-process runs are "
                             "lock-step)")
    said = []

    def started(done: int, total: int) -> None:  # once the run is checked and built
        if not said:
            said.append(True)
            console.print(f"running {scn.name}: {total} steps of {scn.dt:g} s (Ctrl-C stops "
                          f"it; nothing is written to {out} before it ends)")

    try:
        if transport == "zenoh":
            from neuroedge.cli.link_cmd import local_cloud

            with local_cloud(scenario_file or scenario, overrides,
                             realtime=realtime) as link_factory:
                res = run(scn, link=link_factory, progress=started,
                          compare_free=compare_free)
        else:
            res = run(scn, progress=started, compare_free=compare_free)
    except KeyboardInterrupt:
        old = sorted(f.name for f in (out.glob("*") if out.is_dir() else ())
                     if f.is_file() and not f.name.startswith("."))
        interrupted("nothing was written (the run had not finished)" + (
            f"; {out} still holds an earlier run's {', '.join(old[:4])}"
            f"{', ...' if len(old) > 4 else ''}" if old else ""))
    s = res.summary  # the network run (under network.config = 'auto', the cloud's choice)
    print_summary(s, f"{scn.name}: N={s.get('N', scn.network.N)}, seed={scn.network.seed}, "
                  f"link={scn.schedule}, eta={s.get('eta', scn.network.eta):.4g}")
    write_finished(lambda: res.write(out), out)  # result.nc, then summary.json
    console.print(f"wrote {out}/result.nc, {out}/summary.json")
    print_verdict(res.summary)
    if figures:  # after the summary: the run's results are complete and said already
        draw_figures(res.dataset, out)
    warn_stale_figures(out)
    exit_for([res.summary.get("verdict")], fail_on)


def draw_figures(ds, out: Path) -> None:
    """Draw a run's figures into ``out`` (:func:`neuroedge.report.run_figures`) as PNG,
    announcing the drawing and its end; on Ctrl-C, say which files are complete. (The SVG
    beside each PNG doubles the drawing time; the report of ``neuroedge reproduce`` writes
    them for the figures its pages show.)

    Parameters
    ----------
    ds : xarray.Dataset
        The run.
    out : Path
    """
    from neuroedge.io import vector_figures
    from neuroedge.report import run_figures

    console.print("drawing the figures ...")
    paths = []
    with vector_figures(False):
        write_finished(lambda: paths.extend(run_figures(ds, out)), out)
    console.print(f"wrote {len(paths)} figures to {out}: {', '.join(p.name for p in paths)}")


def warn_stale_figures(out: Path) -> None:
    """Warn about an earlier run's figures left beside this run's ``result.nc``.

    Parameters
    ----------
    out : Path
    """
    new = (out / "result.nc").stat().st_mtime
    stale = sorted(f.name for f in [*out.glob("fig*.png"), *out.glob("animation.*")]
                   if f.stat().st_mtime < new)
    if stale:
        console.print(f"[yellow]warning: {out} still holds an earlier run's "
                      f"{', '.join(stale)}[/yellow]", highlight=False)


@app.command("plot")
def plot_cmd(
    run_dir: Path = typer.Argument(..., help="folder written by `neuroedge run`"),
    out: Path | None = typer.Option(None, "--out", help="folder for the figures (default "
                                    "RUN_DIR)"),
) -> None:
    """Draw a written run's figures from its result.nc (what `neuroedge run` draws unless
    given --no-figures)."""
    nc = run_dir / "result.nc"
    if not nc.is_file():
        raise NeuroedgeError(f"{run_dir} holds no result.nc (a folder written by "
                             "`neuroedge run`)")
    out = check_output_dir(out or run_dir)
    import xarray as xr

    try:
        ds = xr.open_dataset(nc, engine="h5netcdf").load()
    except (OSError, ValueError) as exc:
        raise NeuroedgeError(f"{nc} cannot be read as a run's result: {exc}") from None
    missing = [v for v in ("x", "x_ref", "u", "u_hat", "taught") if v not in ds]
    if missing:
        raise NeuroedgeError(f"{nc} is not a run's result (no {', '.join(missing)})")
    if "spikes" not in ds or "omega_s_row0" not in ds:
        raise NeuroedgeError(f"{nc} was written without the per-neuron per-step arrays "
                             "(spikes, omega_s_row0) that the figures draw")
    draw_figures(ds, out)


def write_finished(write, out: Path) -> None:
    """``write()`` the results of a finished run into ``out``; on Ctrl-C, say which files are
    complete (:func:`interrupted`).

    Parameters
    ----------
    write : callable
    out : Path
    """
    try:
        write()
    except KeyboardInterrupt:
        interrupted(f"the run finished; the files already in {out} are complete (each is "
                    "written to a temporary file and renamed), the others were not written")


def interrupted(kept: str):
    """Ctrl-C: one line saying what was kept, exit code 130.

    Parameters
    ----------
    kept : str
        What is on disk now.
    """
    print(f"neuroedge: interrupted: {kept}", file=sys.stderr)
    raise typer.Exit(EXIT_INTERRUPTED)


def print_verdict(summary: dict) -> None:
    """The run's verdict, with what the monitor did (a warning unless ``ok``), then one line
    per reason for it (``verdict_reasons``).

    Parameters
    ----------
    summary : dict
        The run's summary (``verdict``, ``verdict_reasons``, ``monitor_events``,
        ``ended_at_s``).
    """
    v = summary.get("verdict", "?")
    events = summary.get("monitor_events") or []
    what = "; ".join(f"{e['reason']} at {e['t']:g} s -> {e.get('action', '-')}" for e in events)
    extra = f" (monitor: {what})" if what else ""
    if summary.get("ended_at_s") is not None and summary.get("verdict") == "diverged":
        extra += f"; the run ended at {summary['ended_at_s']:g} s"
    style = "green" if v == "ok" else ("yellow" if v in ("degraded", "not-ready") else "red")
    prefix = "verdict" if v == "ok" else "warning: verdict"
    console.print(f"[{style}]{prefix}: {v}[/{style}]{extra}")
    for why in summary.get("verdict_reasons") or []:
        console.print(f"[{style}]  because {why}[/{style}]", highlight=False)
    over = summary.get("realtime_overruns") or 0
    if over:
        late = summary.get("realtime_overrun_max_s") or 0.0
        console.print(f"[yellow]warning: real time: {over} of {summary.get('realtime_steps')} "
                      f"steps overran their period (at most {late * 1e3:.1f} ms late)[/yellow]")


@app.command("autonomy")
def autonomy_cmd(
    scenario: str = typer.Argument(
        ..., metavar="SCENARIO", help="a base scenario with a -autonomy companion: linear, "
        "rendezvous, rendezvous-static or rendezvous-moving"),
    cut: float = typer.Option(..., "--cut", help="time (s) at which the link is cut"),
    design: list[Design] = typer.Option([], "--design",
                                     help="live, rehearsal, probe (repeatable; default all)"),
    seeds: int = typer.Option(10, "--seeds", min=1, help=SEEDS_HELP),
    schedule: Schedule = typer.Option(Schedule.teach, "--schedule",
                                 help="before the cut: teach (every step) or cut (seed checks)"),
    nengo: bool = typer.Option(True, "--nengo/--no-nengo", help="include Nengo PES if installed"),
    shield: bool | None = typer.Option(
        None, "--shield/--no-shield",
        help="also run the state network with the edge shield (default: with obstacles)"),
    set_: list[str] = typer.Option(
        [], "--set", help="override a scenario key: the task's (plant, controller, obstacles, "
        "simulation, link faults) for every row, the others for the state network"),
    out: Path | None = typer.Option(None, "--out", help="output folder (default "
                                    "results/autonomy-NAME)"),
    figures: bool = typer.Option(True, "--figures/--no-figures", help=FIGURES_HELP),
) -> None:
    """Cut the link at T; compare a cloud-only plant, the seed's network, the state network
    with each teaching design (and with the edge shield when there are obstacles) and Nengo
    PES. Writes autonomy.json (the parameters, one record per run, the table) and
    autonomy.png."""
    from rich.progress import Progress

    from neuroedge.config.scenario import parse_set
    from neuroedge.studies import autonomy as au

    designs = tuple(str(d) for d in design) or ("live", "rehearsal", "probe")
    schedule = str(schedule)
    out = check_output_dir(out or Path("results") / f"autonomy-{scenario}")
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task("autonomy", total=None)
        records, examples = au.compare(
            scenario, cut, designs=designs, seeds=seeds, schedule=schedule, nengo=nengo,
            overrides=parse_set(set_), shield=shield,
            progress=lambda d, n, what: bar.update(task, completed=d, total=n,
                                                   description=what))
    out.mkdir(parents=True, exist_ok=True)
    if figures:
        from neuroedge.report.autonomy_figures import figure as autonomy_figure

        autonomy_figure(examples, cut, out / "autonomy.png")
    rows = au.table(records)
    table = Table(title=f"{scenario}: link cut at {cut:g} s, {seeds} seeds (median / worst)")
    cols = [("normalized_control_error_after_cut", "ctrl err after cut", "{:.3f}"),
            ("normalized_control_error_applied_after_cut", "causal", "{:.3f}"),
            ("state_deviation_max_after_cut", "max dev after cut", "{:.3g}"),
            ("state_deviation_rel_max_after_cut", "max dev / |x0|", "{:.2%}"),
            ("final_position_error_m", "final pos err (m)", "{:.3g}"),
            ("min_obstacle_distance_plant", "min obst dist (m)", "{:.3g}"),
            ("min_obstacle_clearance_plant", "min clearance (m)", "{:.3g}"),
            ("keepout_entered_plant", "seeds entered", "{:.0f}"),
            ("shield_interventions", "shield steps", "{:.0f}"),
            ("shield_energy_pJ", "shield pJ", "{:.2g}"),
            ("spikes", "spikes", "{:.0f}"), ("messages_down", "msgs down", "{:.0f}"),
            ("link_duty_cycle", "duty", "{:.0%}")]
    table.add_column("controller")
    table.add_column("design")
    for _, label, _ in cols:
        table.add_column(label, justify="right")
    for r in rows:
        cells = []
        for key, _, fmt in cols:
            a, b = r[f"{key}_median"], r[f"{key}_worst"]
            if key == "keepout_entered_plant" and a == a:  # a count, not median / worst
                cells.append(f"{r['keepout_entered_seeds']} of {r['seeds']}")
                continue
            cells.append("-" if a != a else f"{fmt.format(a)} / {fmt.format(b)}")
        table.add_row(r["controller"], r["design"], *cells)
    console.print(table)
    write_json(out / "autonomy.json", {
        "scenario": scenario, "cut_s": cut, "designs": list(designs), "seeds": seeds,
        "schedule": schedule, "nengo": nengo, "shield": shield, "overrides": parse_set(set_),
        "records": records, "table": rows})
    console.print(f"wrote {out}/autonomy.json" + (f" and {out}/autonomy.png" if figures
                                                   else " (no figure: --no-figures)"))


@app.command("reproduce")
def reproduce_cmd(
    out: Path = typer.Option(Path("results/reproduce"), "--out", help="output folder"),
    quick: bool = typer.Option(False, "--quick", help="fewer sizes and seeds (7 sizes x 5 seeds)"),
    jobs: int = typer.Option(2, "--jobs", help="worker processes for the rendezvous runs and the "
                            "video (1: everything in this process; -1: one per CPU)"),
) -> None:
    """Every experiment of the paper: report.html (the science page), engineering.html (verdicts,
    faults, safety, speed), their .md twins and claims.json.

    The full run: two N-sweeps of 20 sizes x 10 seeds under each of the two readings, the
    rendezvous runs and a 150-frame video; --quick runs fewer sizes and seeds.
    """
    from neuroedge.studies.reproduce import reproduce

    check_output_dir(out)
    console.print(f"neuroedge reproduce{' --quick' if quick else ''}: the paper's experiments "
                  "under both readings; progress below")
    res = reproduce(out, quick=quick, jobs=jobs, progress=console.print)
    table = Table(title="the seed's claims beside ours, under the text and the figures reading")
    for col in ("claim", "seed", "text", "verdict", "figures", "verdict"):
        table.add_column(col)
    from neuroedge.report.report import fmt

    for c in res["claims"]:
        table.add_row(c["claim"], fmt(c["seed_value"]), fmt(c["measured_value"]), c["verdict"],
                      fmt(c.get("figures_measured_value")), str(c.get("figures_verdict")))
    console.print(table)
    console.print(f"wrote {out}/report.html (the paper's claims), {out}/engineering.html "
                  f"(verdicts, faults, safety, speed), their .md twins and {out}/claims.json")


@app.command("readings")
def readings_cmd(
    out: Path = typer.Option(Path("results/readings"), "--out",
                             help="output folder; rerun to resume"),
    jobs: int = typer.Option(1, "--jobs", help=JOBS_HELP),
    seeds: int = typer.Option(5, "--seeds", min=5,
                              help="seeds of every claim about N: network.seed 0 .. SEEDS-1"),
    wide: bool = typer.Option(False, "--wide", help="after the 16 readings of the three axes "
                              "behind the figures and the decoder, score those one axis away "
                              "from the best (delta spikes, one spike per sub-step, the "
                              "seed's literal scheme, k / 10, the teacher always)"),
    rendezvous: bool = typer.Option(True, "--rendezvous/--no-rendezvous",
                                    help="also run the three rendezvous scenarios under 6 "
                                    "readings (spikes, energy increase with an obstacle)"),
) -> None:
    """The reading search: the seed's 16 workbench claims under every reading of the axes it
    leaves open; readings.json, readings.nc, best.json and rendezvous.json."""
    from neuroedge.report.report import fmt
    from neuroedge.studies.readings import GRID, N_WORKBENCH_CLAIMS, search

    res = search(out, GRID, seeds=seeds, jobs=jobs, rendezvous=rendezvous,
                 progress=console.print, wide=wide)
    table = Table(title=f"readings by workbench claims reproduced (of {N_WORKBENCH_CLAIMS})")
    for col in ("reading", "control", "applied", "mse", "state"):
        table.add_column(col)
    recs = sorted(res["workbench"], key=lambda r: -r["scores"]["control"]["reproduced"])
    for r in recs[:20]:
        table.add_row(r["label"], *(str(r["scores"][m]["reproduced"])
                                    for m in ("control", "applied", "mse", "state")))
    console.print(table)
    if res["rendezvous"]:
        rt = Table(title="rendezvous (seed 0): spikes and energy increase with an obstacle")
        cols = list(res["rendezvous"][0])
        for col in cols:
            rt.add_column(col)
        for row in res["rendezvous"]:
            rt.add_row(*(fmt(row[c]) for c in cols))
        console.print(rt)
    for m, b in res["best"].items():
        console.print(f"best for {m}: {b['label']} ({b['reproduced']}/{N_WORKBENCH_CLAIMS})")
    console.print(f"wrote {out}/readings.json, {out}/readings.nc, {out}/best.json")


@app.command("animate")
def animate_cmd(
    run_dir: Path = typer.Argument(..., help="folder written by `neuroedge run`"),
    out: Path | None = typer.Option(None, "--out", help="output file"),
    frames: int = typer.Option(120, "--frames", min=2, help="number of frames"),
    fps: int = typer.Option(15, "--fps", min=1, help="frames per second"),
    fmt: VideoFormat = typer.Option(VideoFormat.gif, "--format",
                            help="gif (Pillow) or mp4 (imageio-ffmpeg)"),
) -> None:
    """Render a run as the seed's supplementary video: 3-D motion, raster, energy."""
    from rich.progress import Progress

    from neuroedge.report.animation import animate

    with Progress(console=console, transient=True) as bar:
        task = bar.add_task("rendering", total=frames)
        path = animate(run_dir, out, frames=frames, fps=fps, fmt=str(fmt),
                       progress=lambda d, n: bar.update(task, completed=d, total=n))
    console.print(f"wrote {path}")


@app.command("warmup")
def warmup_cmd() -> None:
    """Compile every kernel variant into numba's caches (a few steps of every built-in
    scenario and option), so that later runs do not compile; `make venv` runs it."""
    from neuroedge.studies.warmup import warm_up

    runs = warm_up(progress=lambda name, ov, s: console.print(
        f"  {name}{''.join(f' --set {k}={v}' for k, v in ov.items())}: {s:.1f} s",
        highlight=False))
    console.print(f"warmed {len(runs)} runs' kernels in {sum(r[2] for r in runs):.1f} s")


@app.command("scenarios")
def scenarios_cmd(
    schema: bool = typer.Option(False, "--schema",
                                help="print every scenario key (type, bounds, default, doc)"),
    markdown: bool = typer.Option(False, "--markdown",
                                  help="with --schema: as Markdown (docs/scenario-schema.md)"),
) -> None:
    """List the built-in scenarios, or print the scenario schema generated from the
    declarations of its keys."""
    from neuroedge.config.scenario import builtin_names, load_scenario

    if schema:
        from neuroedge.config.schema import schema_markdown, schema_toml

        sys.stdout.write(schema_markdown() if markdown else schema_toml())
        return

    import textwrap

    width = max(len(n) for n in builtin_names())  # the descriptions in one column
    pad = " " * (width + 1)
    for name in builtin_names():
        # the whole description, re-wrapped beside its name (plain text: rich would take its
        # "[plant]" for markup)
        text = " ".join(load_scenario(name).description.split())
        lines = textwrap.wrap(text, width=max(40, 100 - len(pad)), break_on_hyphens=False,
                              break_long_words=False) or [""]
        typer.echo(f"{name:<{width}s} {lines[0]}")
        for line in lines[1:]:
            typer.echo(pad + line)


from neuroedge.cli.sweep_cmd import register as _register_sweep  # noqa: E402

_register_sweep(app)
from neuroedge.cli.zoo_cmd import register as _register_zoo  # noqa: E402

_register_zoo(app)
from neuroedge.cli.faults_cmd import register as _register_faults  # noqa: E402

_register_faults(app)
from neuroedge.cli.link_cmd import register as _register_link  # noqa: E402

_register_link(app)
from neuroedge.cli.compare_cmd import register as _register_compare  # noqa: E402

_register_compare(app)
for _info in [*app.registered_commands, *app.registered_groups]:  # the headings of --help
    _info.rich_help_panel = _Commands.panel_of.get(_info.name, _info.rich_help_panel)
tidy_help(app)  # plain text in --help and in the generated CLI reference


def main(argv: list[str] | None = None) -> int:
    """Entry point: bad input becomes one line on stderr and exit code 2.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0, 2 (bad input), 130 (interrupted), else the verdict's
        (:data:`neuroedge.sim.verdict.EXIT_CODES`).
    """
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            rc = app(args=argv, standalone_mode=False)  # click returns the code of typer.Exit
    except NeuroedgeError as exc:
        print(f"neuroedge: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except typer.Exit as exc:
        return exc.exit_code
    except typer.TyperException as exc:  # usage errors: unknown option, missing argument
        if type(exc).__name__ == "NoArgsIsHelpError":
            app(args=["--help"], standalone_mode=False)
            return EXIT_BAD_INPUT
        print(f"neuroedge: error: {exc.format_message()}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (typer.Abort, KeyboardInterrupt):
        print("neuroedge: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return rc if isinstance(rc, int) else 0


_PY_SHOWWARNING = warnings.showwarning


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """neuroedge's own warnings (a link setting with no effect, a key the run does not use, a
    plant not reset, stored runs redone) as one line, ``neuroedge: warning: ...``, on stderr;
    any other as Python shows it."""
    if category.__module__.startswith("neuroedge"):
        print(f"neuroedge: warning: {message}", file=sys.stderr)
    else:
        _PY_SHOWWARNING(message, category, filename, lineno, file, line)


def _terminated(signum, frame) -> None:
    """SIGTERM: handled as Ctrl-C, so the same cleanup runs (a run's zenoh cloud child is
    killed, a temporary file removed, what was kept said) instead of an exit that skips it."""
    raise KeyboardInterrupt


def entry() -> None:
    """The ``neuroedge`` console script: :func:`main`, its code as the exit status (SIGTERM
    as Ctrl-C: exit 130 after the same cleanup)."""
    import signal

    signal.signal(signal.SIGTERM, _terminated)
    sys.exit(main())
