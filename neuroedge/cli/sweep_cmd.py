"""``neuroedge sweep``: a scenario over a grid of network sizes and seeds (seed Fig. 5b-c).

:func:`register` adds the command to a typer app; ``cli/main.py`` wires it in.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from neuroedge.cli import (
    FIGURES_HELP,
    JOBS_HELP,
    READING_HELP,
    SCENARIO_HELP,
    SET_HELP,
    Backend,
    Command,
    Reading,
    exit_for,
)
from neuroedge.errors import NeuroedgeError
from neuroedge.sim.verdict import FAIL_ON_HELP, parse_fail_on

console = Console()

TABLE_COLUMNS = [
    ("normalized_control_error", "norm. control error", "{:.4f}"),
    ("spikes", "spikes", "{:,.0f}"),
    ("energy_pJ", "energy (pJ)", "{:.4g}"),
    ("link_duty_cycle", "link duty cycle", "{:.1%}"),
]
FIG_ERROR = "fig5b_error_vs_N.png"
FIG_ENERGY = "fig5c_energy_vs_N.png"


def print_sweep_table(ds, title: str) -> None:
    """Median over seeds per N of the main metrics, as a rich table.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep (dimensions ``N``, ``seed``).
    title : str
    """

    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("N", justify="right")
    cols = [(k, label, fmt) for k, label, fmt in TABLE_COLUMNS if k in ds.data_vars]
    for _, label, _ in cols:
        table.add_column(label, justify="right")
    meds = {k: ds[k].median("seed").values for k, _, _ in cols}
    for i, n in enumerate(ds.N.values):
        row = [str(int(n))]
        for k, _, fmt in cols:
            v = float(meds[k][i])
            row.append(fmt.format(v) if math.isfinite(v) else "-")
        table.add_row(*row)
    console.print(table)


def sweep_cmd(
    scenario: str = typer.Argument(..., metavar="SCENARIO", help=SCENARIO_HELP),
    N: str = typer.Option(..., "--N", help="network sizes: START:STOP:STEP, a list 5,10,30 "
                                          "or one integer"),
    seeds: int = typer.Option(10, "--seeds", help="number of seeds: network.seed 0 .. "
                              "SEEDS-1 (at least 1)"),
    set_: list[str] = typer.Option([], "--set", help=SET_HELP),
    reading: Reading = typer.Option(Reading.text, "--reading", help=READING_HELP),
    jobs: int = typer.Option(1, "--jobs", help=JOBS_HELP),
    backend: Backend = typer.Option(Backend.loky, "--backend", help="where the runs go: "
                                    "loky (local processes), dask or ray"),
    out: Path | None = typer.Option(
        None, "--out", help="output folder (default results/sweep-NAME); rerun to resume"),
    figures: bool = typer.Option(True, "--figures/--no-figures",
                                 help=FIGURES_HELP[:-1] + "; figures 5b and 5c)"),
    fail_on: str = typer.Option("", "--fail-on", help=FAIL_ON_HELP),
) -> None:
    """Run SCENARIO for every N and seed; print medians; write sweep.nc and figures 5b, 5c.
    The exit code is that of the worst verdict among the runs (docs/verdicts.md)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from neuroedge.config.scenario import load_scenario, parse_set
    from neuroedge.io import check_output_dir
    from neuroedge.studies.sweep import parse_grid, parse_seeds, sweep
    from neuroedge.studies.sweep.backends import check_backend

    overrides = parse_set(set_)
    grid = parse_grid(N)
    parse_fail_on(fail_on)
    parse_seeds(seeds)
    backend = check_backend(str(backend))
    from neuroedge.config.readings import reading_overrides

    scn = load_scenario(scenario)
    overrides = {**reading_overrides(str(reading), scn), **overrides}
    out = check_output_dir(out or Path("results") / f"sweep-{scn.name}")
    # redrawn as runs finish, not by a refresh thread: a process with no other thread can fork
    # its sweep workers (studies.sweep.backends.can_fork), which then need not import again
    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                  transient=True, auto_refresh=False) as bar:
        task = bar.add_task(f"sweep {scn.name}", total=len(grid) * seeds)

        shown = [0.0]

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)
            if time.monotonic() - shown[0] > 0.1 or done == total:  # at most 10 redraws a second
                bar.refresh()
                shown[0] = time.monotonic()

        try:
            ds = sweep(scn, grid, seeds, overrides=overrides, jobs=jobs, backend=backend,
                       out=out, progress=progress, log=lambda msg: bar.console.print(msg))
        except KeyboardInterrupt:
            # finished runs only: a Ctrl-C inside a run's atomic write can leave its hidden
            # temporary (".N5_seed3.xxxx.json"), which pathlib's "*" also matches
            kept = sum(1 for f in (out / "runs").glob("*.json") if not f.name.startswith(".")
                       ) if (out / "runs").is_dir() else 0
            print(f"neuroedge: interrupted: {kept} finished run(s) kept in {out}/runs (no "
                  "sweep.nc); run the same command again to resume", file=sys.stderr)
            raise typer.Exit(130) from None
    from neuroedge.report.sweep_figures import (
        ERROR,
        MSE,
        fig_energy_vs_N,
        fig_error_vs_N,
        nearest_N,
        reduction,
        region_boundary,
    )

    print_sweep_table(ds, f"{scn.name}: median over {ds.sizes['seed']} seeds per N")
    verdicts = verdict_counts(ds)
    n_runs = int(ds.sizes["N"] * ds.sizes["seed"])
    console.print("verdicts: " + ", ".join(f"{v} {c}" for v, c in verdicts.items()),
                  style=None if set(verdicts) <= {"ok"} else "yellow", highlight=False)
    by_error: dict[str, list] = {}
    for f in json.loads(ds.attrs.get("failed_runs", "[]")):
        by_error.setdefault(f["error"], []).append(f"N={f['N']} seed {f['seed']}")
    for msg, which in by_error.items():
        console.print(f"[yellow]warning: {len(which)} run(s) failed (NaN in the dataset; "
                      f"{', '.join(which[:6])}{' ...' if len(which) > 6 else ''}): {msg}"
                      "[/yellow]", highlight=False)
    if verdicts.get("error", 0) == n_runs:
        raise NeuroedgeError(f"every run of the sweep failed: {next(iter(by_error))}")
    if verdicts.get("diverged"):
        console.print(f"[yellow]warning: {verdicts['diverged']} of {n_runs} runs diverged: "
                      "their metrics are of the steps before they were stopped, and they enter "
                      "the medians, the boundary and the reductions below (sweep.nc's verdict "
                      "says which)[/yellow]", highlight=False)
    if ERROR in ds.data_vars and bool(ds[ERROR].notnull().any()):
        n0, n30 = int(ds.N.values.min()), nearest_N(ds, 30)
        parts = [f"region boundary N = {region_boundary(ds)}"]
        for metric in (ERROR, MSE):  # the seed's Fig. 5b change, from the smallest N to 30
            if metric in ds.data_vars and n30 > n0:
                parts.append(f"{metric} N={n0} -> N={n30}: {reduction(ds, metric, n0, n30):+.2%}")
        console.print("; ".join(parts))
    if not figures:
        figs = " (no figures: --no-figures)"
    elif ERROR in ds.data_vars and bool(ds[ERROR].notnull().any()):
        fig_error_vs_N(ds, out / FIG_ERROR)
        fig_energy_vs_N(ds, out / FIG_ENERGY)
        figs = f", {out / FIG_ERROR}, {out / FIG_ENERGY}"
    else:
        figs = " (no figures: no finite control error)"
    console.print(f"{ds.attrs['runs_computed']} runs computed, {ds.attrs['runs_resumed']} "
                  f"reused, {ds.attrs['wall_time_s']:.1f} s; wrote {out / 'sweep.nc'}{figs}")
    exit_for(verdicts, fail_on)  # the worst verdict's code, as `run` for its one run


def verdict_counts(ds) -> dict[str, int]:
    """How many runs of a sweep have each verdict (``error``: the run raised).

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep with its ``verdict`` variable.

    Returns
    -------
    dict
        ``verdict -> count``, most frequent first.
    """
    if "verdict" not in ds.variables:
        return {}
    vals, counts = np.unique(ds["verdict"].values.astype(str), return_counts=True)
    order = np.argsort(-counts, kind="stable")
    return {str(vals[i]) or "none": int(counts[i]) for i in order}


def register(app: typer.Typer) -> typer.Typer:
    """Add the ``sweep`` command to ``app``.

    Parameters
    ----------
    app : typer.Typer

    Returns
    -------
    typer.Typer
        The same app.
    """
    app.command("sweep", cls=Command)(sweep_cmd)
    return app
