"""``neuroedge faults``: a scenario over a grid of link faults and seeds.

:func:`register` adds the command to a typer app; ``cli/main.py`` wires it in.
"""

from __future__ import annotations

import json
import math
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
    Backend,
    Command,
    Reading,
    exit_for,
)
from neuroedge.sim.verdict import FAIL_ON_HELP, parse_fail_on

console = Console(emoji=False)  # a burst 0.6:100:1 is not an emoji
if not console.is_terminal:  # files and pipes: room for the setting labels
    console = Console(width=160, emoji=False)


def _floats(text: str, what: str) -> list[float]:
    from neuroedge.errors import NeuroedgeError

    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise NeuroedgeError(f"{what} expects numbers separated by commas, got {text!r}") from None


def faults_cmd(
    scenario: str = typer.Argument(..., metavar="SCENARIO", help=SCENARIO_HELP),
    loss: str = typer.Option("0", "--loss", help="loss probabilities, e.g. 0,0.1,0.3,0.5"),
    latency: str = typer.Option("0", "--latency",
                                help="cloud -> edge latencies in control steps, e.g. 0,5,50"),
    outage: list[str] = typer.Option([], "--outage", help="an outage window T0:T1 (s); "
                                     "repeat for several settings; 'none' for none"),
    silence: str = typer.Option(
        "0", "--silence", help="fractions of the edge's neurons silenced (never to spike "
        "again) at time T: F1,F2,...[@T] (s; default mid-run), e.g. 0,0.1,0.3,0.5@5"),
    burst: list[str] = typer.Option(
        [], "--burst", help="burst loss F:L[:H] (Gilbert-Elliott: share F of the time in "
        "bursts, mean length L in steps, loss H inside one, default 1; --loss is then the loss "
        "outside); repeat for several settings; 'none' for none"),
    duplicate: str = typer.Option("0", "--duplicate",
                                  help="probabilities that a message arrives twice, e.g. 0,0.1"),
    reorder: str = typer.Option(
        "0", "--reorder", help="probabilities that a message is held back link.reorder_steps "
        "steps (default 3; --set link.reorder_steps=N) and overtaken, e.g. 0,0.1"),
    zip_: bool = typer.Option(False, "--zip", help="setting i takes the i-th value of every "
                              "option of several values (instead of every combination)"),
    seeds: int = typer.Option(10, "--seeds", min=1, help=SEEDS_HELP),
    set_: list[str] = typer.Option([], "--set", help=SET_HELP),
    reading: Reading = typer.Option(Reading.text, "--reading", help=READING_HELP),
    jobs: int = typer.Option(1, "--jobs", help=JOBS_HELP),
    backend: Backend = typer.Option(Backend.loky, "--backend", help="where the runs go: "
                                    "loky (local processes), dask or ray"),
    out: Path | None = typer.Option(None, "--out", help="output folder (default "
                                    "results/faults-NAME); rerun to resume"),
    figures: bool = typer.Option(True, "--figures/--no-figures", help=FIGURES_HELP),
    fail_on: str = typer.Option("", "--fail-on", help=FAIL_ON_HELP),
) -> None:
    """Run SCENARIO under every combination of the faults (with --zip: the settings side by
    side), over seeds; print medians and each setting against the fault-free one; write
    faults.json, faults.nc and a figure of each metric against each fault. The exit code is
    that of the worst verdict among the runs (docs/verdicts.md)."""
    from neuroedge.config.readings import reading_overrides
    from neuroedge.config.scenario import load_scenario, parse_set
    from neuroedge.studies.faults import (
        against_clean,
        faults,
        parse_burst,
        parse_outage,
        parse_silence,
        write_faults,
    )

    parse_fail_on(fail_on)
    base = load_scenario(scenario)
    overrides = {**reading_overrides(str(reading), base), **parse_set(set_)}
    scn = base.with_overrides(overrides) if overrides else base
    lat = _floats(latency, "--latency")
    if any(v != int(v) or v < 0 for v in lat):
        from neuroedge.errors import NeuroedgeError

        raise NeuroedgeError(f"--latency expects integers >= 0 (control steps), got {latency!r}")
    windows = [parse_outage(o) for o in outage] or [None]
    bursts = [parse_burst(b) for b in burst] or [None]
    dup, reo = _floats(duplicate, "--duplicate"), _floats(reorder, "--reorder")
    fractions, silence_at = parse_silence(silence)
    out = out or Path("results") / f"faults-{scn.name}"
    rows = faults(base, loss=_floats(loss, "--loss"), latency_steps=[int(v) for v in lat],
                  outage=windows, silence=fractions, silence_at=silence_at, burst=bursts,
                  duplicate=dup, reorder=reo, combine="zip" if zip_ else "product",
                  seeds=seeds, overrides=overrides, jobs=jobs, backend=str(backend), out=out)
    write_faults(rows, out, scn.name, parameters={
        "scenario_toml_json": json.dumps(scn.raw, default=float), "overrides": overrides,
        "loss": _floats(loss, "--loss"), "latency_steps": [int(v) for v in lat],
        "outage": ["none" if w is None else list(w) for w in windows], "silence": fractions,
        "silence_at": silence_at, "burst": ["none" if b is None else list(b) for b in bursts],
        "duplicate": dup, "reorder": reo, "combine": "zip" if zip_ else "product",
        "seeds": seeds})
    figs = []
    if figures:
        from neuroedge.report.faults_figures import fault_figures

        figs = fault_figures(rows, out, scn.name)
    metric = ("normalized_control_error_after_cut"
              if any("normalized_control_error_after_cut" in r for r in rows)
              else "normalized_control_error")
    console.print(_settings_table(rows, metric, scn.name))
    versus = against_clean(rows, metric)
    if versus:
        console.print(_versus_table(versus))
    errors: dict[tuple, list] = {}  # runs that could not run: once per setting and message
    for r in rows:
        if r.get("error"):
            errors.setdefault((r["label"], r["error"]), []).append(r.get("seed"))
    for (lab, msg), seeds_hit in errors.items():
        console.print(f"[yellow]warning: {lab}: {len(seeds_hit)} run(s) did not run (seeds "
                      f"{', '.join(str(s) for s in seeds_hit)}): {msg}[/yellow]",
                      highlight=False)
    console.print(f"wrote {out / 'faults.json'}, {out / 'faults.nc'} and "
                  + (f"{len(figs)} figures" if figures else "no figures (--no-figures)"))
    exit_for([r.get("verdict", "") for r in rows], fail_on)


def _settings_table(rows: list[dict], metric: str, name: str) -> Table:
    """Per setting: the medians and worst values over seeds, the runs not ok, the runs taught
    at under half the window and, on an obstacle scenario, the least keep-out clearance."""
    from neuroedge.studies.faults import median_table

    table = Table(title=f"{name}: {len(rows)} runs", header_style="bold")
    table.add_column("setting", no_wrap=True)
    clear = any("min_obstacle_clearance_plant" in r for r in rows)  # an obstacle scenario
    for col in (f"median {metric}", "worst", "median final pos. err. (m)", "median lost",
                "runs not ok", "runs taught < 1/2 window",
                *(["least keep-out clearance (m)"] if clear else [])):
        table.add_column(col, justify="right")
    short: dict[str, int] = {}  # runs taught at fewer than half the steps before the cut
    least: dict[str, float] = {}
    for r in rows:
        short[r["label"]] = short.get(r["label"], 0) + (r.get("taught_share_of_window", 1) < 0.5)
        if "min_obstacle_clearance_plant" in r:
            least[r["label"]] = min(least.get(r["label"], math.inf),
                                    r["min_obstacle_clearance_plant"])
    fpe = {lab: med for lab, med, _, _ in median_table(rows, "final_position_error_m")}
    lost = {lab: med for lab, med, _, _ in median_table(rows, "messages_lost")}
    for lab, med, worst, bad in median_table(rows, metric):
        f = fpe.get(lab, math.nan)
        table.add_row(lab, f"{med:.4f}", f"{worst:.4f}", "-" if math.isnan(f) else f"{f:.3f}",
                      f"{lost.get(lab, math.nan):.0f}", str(bad), str(short.get(lab, 0)),
                      *([f"{least.get(lab, math.nan):.3f}"] if clear else []))
    return table


def _versus_table(versus: list[dict]) -> Table:
    """The rows of :func:`neuroedge.studies.faults.against_clean` as a table."""
    t = Table(title="against the fault-free setting, seed by seed", header_style="bold")
    for col in ("setting", "runs taught >= 1/2 window", "their median", "fault-free median",
                "within 2x of fault-free", "runs taught < 1/2", "of which not ok"):
        t.add_column(col, justify="left" if col == "setting" else "right",
                     no_wrap=col == "setting")
    for v in versus:
        t.add_row(v["label"], f"{v['up']} / {v['runs']}", f"{v['median_up']:.4f}",
                  f"{v['median_clean']:.4f}", f"{v['within']} / {v['up']}", str(v["short"]),
                  str(v["short_not_ok"]))
    return t


def register(app: typer.Typer) -> None:
    """Add ``faults`` to ``app``.

    Parameters
    ----------
    app : typer.Typer
    """
    app.command("faults", cls=Command)(faults_cmd)
