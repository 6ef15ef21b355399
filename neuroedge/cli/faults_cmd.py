"""``neuroedge faults``: a scenario over a grid of link faults and seeds (issue 8).

:func:`register` adds the command to a typer app; ``cli/main.py`` wires it in.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from neuroedge.cli import SET_HELP, exit_for
from neuroedge.sim.verdict import FAIL_ON_HELP, parse_fail_on

console = Console()
if not console.is_terminal:  # files and pipes: room for the setting labels
    console = Console(width=160)


def _floats(text: str, what: str) -> list[float]:
    from neuroedge.errors import NeuroedgeError

    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise NeuroedgeError(f"{what} expects numbers separated by commas, got {text!r}") from None


def faults_cmd(
    scenario: str = typer.Argument(..., help="built-in scenario name or TOML file"),
    loss: str = typer.Option("0", "--loss", help="loss probabilities, e.g. 0,0.1,0.3,0.5"),
    latency: str = typer.Option("0", "--latency",
                                help="cloud -> edge latencies in control steps, e.g. 0,5,50"),
    outage: list[str] = typer.Option([], "--outage", help="an outage window T0:T1 (s); "
                                     "repeat for several settings; 'none' for none"),
    silence: str = typer.Option(
        "0", "--silence", help="fractions of the edge's neurons silenced (never to spike "
        "again) at time T: F1,F2,...[@T] (s; default mid-run), e.g. 0,0.1,0.3,0.5@5"),
    seeds: int = typer.Option(10, "--seeds", help="number of seeds (network.seed 0 .. K-1)"),
    set_: list[str] = typer.Option([], "--set", help=SET_HELP),
    jobs: int = typer.Option(1, "--jobs", help="parallel workers (-1: one per CPU)"),
    backend: str = typer.Option("loky", "--backend", help="loky, dask or ray"),
    out: Path | None = typer.Option(None, "--out", help="output folder (default "
                                    "results/faults-NAME); rerun to resume"),
    fail_on: str = typer.Option("", "--fail-on", help=FAIL_ON_HELP),
) -> None:
    """Run SCENARIO under every combination of the faults, over seeds; print medians; write
    faults.json, faults.nc and a figure of each metric against each fault. The exit code is
    that of the worst verdict among the runs (docs/verdicts.md)."""
    from neuroedge.config.scenario import load_scenario, parse_set
    from neuroedge.report.faults_figures import fault_figures
    from neuroedge.studies.faults import (
        faults,
        median_table,
        parse_outage,
        parse_silence,
        write_faults,
    )

    parse_fail_on(fail_on)
    overrides = parse_set(set_)
    base = load_scenario(scenario)
    scn = base.with_overrides(overrides) if overrides else base
    lat = _floats(latency, "--latency")
    if any(v != int(v) or v < 0 for v in lat):
        from neuroedge.errors import NeuroedgeError

        raise NeuroedgeError(f"--latency expects integers >= 0 (control steps), got {latency!r}")
    windows = [parse_outage(o) for o in outage] or [None]
    fractions, silence_at = parse_silence(silence)
    out = out or Path("results") / f"faults-{scn.name}"
    rows = faults(base, loss=_floats(loss, "--loss"), latency_steps=[int(v) for v in lat],
                  outage=windows, silence=fractions, silence_at=silence_at, seeds=seeds,
                  overrides=overrides, jobs=jobs, backend=backend, out=out)
    write_faults(rows, out, scn.name, parameters={
        "scenario_toml_json": json.dumps(scn.raw, default=float), "overrides": overrides,
        "loss": _floats(loss, "--loss"), "latency_steps": [int(v) for v in lat],
        "outage": ["none" if w is None else list(w) for w in windows], "silence": fractions,
        "silence_at": silence_at, "seeds": seeds})
    figs = fault_figures(rows, out, scn.name)
    metric = ("normalized_control_error_after_cut"
              if any("normalized_control_error_after_cut" in r for r in rows)
              else "normalized_control_error")
    table = Table(title=f"{scn.name}: {len(rows)} runs", header_style="bold")
    table.add_column("setting", no_wrap=True)
    for col in (f"median {metric}", "worst", "median final pos. err. (m)", "median lost",
                "runs not ok"):
        table.add_column(col, justify="right")
    fpe = {lab: med for lab, med, _, _ in median_table(rows, "final_position_error_m")}
    lost = {lab: med for lab, med, _, _ in median_table(rows, "messages_lost")}
    for lab, med, worst, bad in median_table(rows, metric):
        f = fpe.get(lab, math.nan)
        table.add_row(lab, f"{med:.4f}", f"{worst:.4f}", "-" if math.isnan(f) else f"{f:.3f}",
                      f"{lost.get(lab, math.nan):.0f}", str(bad))
    console.print(table)
    errors: dict[tuple, list] = {}  # runs that could not run: once per setting and message
    for r in rows:
        if r.get("error"):
            errors.setdefault((r["label"], r["error"]), []).append(r.get("seed"))
    for (lab, msg), seeds_hit in errors.items():
        console.print(f"[yellow]warning: {lab}: {len(seeds_hit)} run(s) did not run (seeds "
                      f"{', '.join(str(s) for s in seeds_hit)}): {msg}[/yellow]",
                      highlight=False)
    console.print(f"wrote {out / 'faults.json'}, {out / 'faults.nc'} and {len(figs)} figures")
    exit_for([r.get("verdict", "") for r in rows], fail_on)


def register(app: typer.Typer) -> None:
    """Add ``faults`` to ``app``.

    Parameters
    ----------
    app : typer.Typer
    """
    app.command("faults")(faults_cmd)
