"""``neuroedge compare`` (the alternatives side by side) and ``neuroedge suite`` (the plant
suite): :func:`register` adds them to a typer app; ``cli/main.py`` wires it in."""

from __future__ import annotations

import math
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from neuroedge.cli import Command
from neuroedge.errors import NeuroedgeError
from neuroedge.io import check_output_dir, write_json

console = Console()
if not console.is_terminal:
    console = Console(width=220)


def _f(v, fmt="{:.3g}"):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return fmt.format(v)


def print_compare_table(rows: list[dict], title: str) -> None:
    """The comparison table: one row per scenario and alternative.

    Parameters
    ----------
    rows : list of dict
        From :func:`neuroedge.studies.compare.compare_table`.
    title : str
    """
    table = Table(title=title, show_header=True, header_style="bold")
    for col in ("scenario", "alternative", "verdict", "compute pJ (spiking: Loihi ops)",
                "spikes only pJ", "radio pJ", "messages", "err after cut", "final",
                "min clearance m"):
        table.add_column(col, justify="left" if col in ("scenario", "alternative", "verdict")
                         else "right")
    for r in rows:
        table.add_row(r["scenario"], r["alternative"], r["verdict"],
                      _f(r["energy_compute_pJ"]), _f(r["energy_spikes_pJ"]),
                      _f(r["energy_radio_pJ"]), f"{r['messages']:,}", _f(r["error_after_cut"]),
                      _f(r["final"]), _f(r["min_clearance_m"]))
    console.print(table)


def register(app: typer.Typer) -> None:
    """Add ``neuroedge compare`` to ``app``.

    Parameters
    ----------
    app : typer.Typer
    """

    @app.command("compare", cls=Command)
    def compare_cmd(
        scenario: list[str] = typer.Argument(
            None, help="built-in scenario names or TOML files (default: linear, "
                       "linear-autonomy, rendezvous, rendezvous-autonomy, "
                       "rendezvous-static-autonomy, rendezvous-moving-autonomy)"),
        seed: int = typer.Option(0, "--seed", help="the spiking edge's network seed"),
        out: Path = typer.Option(Path("results/compare"), "--out", help="output folder"),
        set_: list[str] = typer.Option(
            [], "--set", help="override a scenario key for every alternative: KEY=VALUE "
            "(e.g. link.schedule=teach:20)"),
    ) -> None:
        """The cloud alone, a conventional edge (the cloud sends K or the CBF policy's
        parameters once; the edge computes it in fp32) and the spiking edge, side by side:
        energy (compute and radio), messages, error after the cut, final distance, keep-out
        clearance, verdict."""
        from rich.progress import Progress

        from neuroedge.config.scenario import parse_set
        from neuroedge.studies.compare import DEFAULT_SCENARIOS, compare, compare_table

        out = check_output_dir(out)  # before anything runs
        overrides = parse_set(set_)
        names = list(scenario) if scenario else list(DEFAULT_SCENARIOS)
        with Progress(console=console, transient=True) as bar:
            task = bar.add_task("compare", total=None)
            res = compare(names, seed, overrides, progress=lambda d, n, what: bar.update(
                task, completed=d, total=n, description=what))
        print_compare_table(compare_table(res), "cloud alone / conventional edge / spiking "
                                                f"edge (seed {seed})")
        for sc in res["scenarios"]:
            console.print(f"[bold]{sc['scenario']}[/bold]: " + " ".join(sc["findings"]))
        write_json(out / "compare.json", res)
        console.print(f"wrote {out}/compare.json")

    @app.command("suite", cls=Command)
    def suite_cmd(
        seeds: int = typer.Option(3, "--seeds", min=1, help="number of seeds per cell: "
                                  "network.seed 0 .. SEEDS-1"),
        plant: list[str] = typer.Option([], "--plant", help="only these suite plants"),
        condition: list[str] = typer.Option([], "--condition", help="only these conditions"),
        out: Path = typer.Option(Path("results/suite"), "--out", help="output folder"),
    ) -> None:
        """The plant suite: every suite plant (quadrotor, cart-pole, flexible structure,
        maglev, ball and beam, Van der Pol) under every condition (noise, input delay, model
        mismatch, a mid-run actuator change, tracking, a constant disturbance), the spiking
        edge (network.config = auto, handover:T) and the conventional edge side by side."""
        from rich.progress import Progress

        from neuroedge.studies.suite import share_ok, suite_study, suite_table

        out = check_output_dir(out)  # before anything runs
        with Progress(console=console, transient=True) as bar:
            task = bar.add_task("suite", total=None)
            records = suite_study(seeds, plant or None, condition or None,
                                  progress=lambda d, n, what: bar.update(
                                      task, completed=d, total=n, description=what))
        rows = suite_table(records)
        print_suite_table(rows, f"the plant suite, {seeds} seed(s) per cell (verdict counts "
                                "over seeds; medians)")
        tally = share_ok(rows)
        console.print(f"cells ok in >= 90 % of seeds: spiking edge {tally['spiking_ok_cells']} "
                      f"of {tally['cells']}, conventional edge "
                      f"{tally['conventional_ok_cells']} of {tally['cells']}")
        write_json(out / "suite.json", {"seeds": seeds, "records": records, "table": rows,
                                        "tally": tally})
        console.print(f"wrote {out}/suite.json")


def _verdicts(counts: dict, seeds: int) -> str:
    return ", ".join(f"{k} {v}/{seeds}" for k, v in counts.items())


def print_suite_table(rows: list[dict], title: str) -> None:
    """The suite table: one row per (plant, condition).

    Parameters
    ----------
    rows : list of dict
        From :func:`neuroedge.studies.suite.suite_table`.
    title : str
    """
    table = Table(title=title, show_header=True, header_style="bold")
    for col in ("plant", "condition", "spiking edge", "conventional edge", "ready",
                "max dev / |x0| (median)", "final |x| / |x0| spiking", "conventional", "cloud",
                "cloud holds",
                "reason (spiking, most common)"):
        table.add_column(col, justify="left" if col in ("plant", "condition", "spiking edge",
                                                        "conventional edge",
                                                        "reason (spiking, most common)")
                         else "right")
    for r in rows:
        table.add_row(r["plant"], r["condition"], _verdicts(r["spiking"], r["seeds"]),
                      _verdicts(r["conventional"], r["seeds"]), f"{r['ready']}/{r['seeds']}",
                      _f(r["deviation_rel_median"]), _f(r["final_rel_median"]),
                      _f(r["conv_final_rel_median"]), _f(r["cloud_final_rel"]),
                      "yes" if r["cloud_holds"] else "no", r["reason"][:90])
    console.print(table)


__all__ = ["NeuroedgeError", "print_compare_table", "print_suite_table", "register"]
