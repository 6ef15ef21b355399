"""``neuroedge zoo``: the ``auto`` scenario on every zoo plant, one table.

:func:`register` adds the command to a typer app; ``cli/main.py`` wires it in.
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from neuroedge.cli import Command, exit_for
from neuroedge.io import check_output_dir, write_json
from neuroedge.sim.verdict import FAIL_ON_HELP, parse_fail_on

console = Console()
if not console.is_terminal:
    console = Console(width=200)


def _f(v, fmt):
    return "-" if v is None else fmt.format(v)


def print_zoo_table(rows: list[dict], title: str) -> None:
    """The zoo table: one row per plant (verdict counts over seeds, medians, worst).

    Parameters
    ----------
    rows : list of dict
        From :func:`neuroedge.studies.zoo.zoo_table`.
    title : str
    """
    table = Table(title=title, show_header=True, header_style="bold")
    for col in ("plant", "verdict", "ready", "ready_at_s", "handover_at_s",
                "err after cut", "err after cut (causal)", "max dev after handover / |x0| (worst)",
                "max dev after cut / |x0| (worst)", "spikes", "msgs down", "msgs up",
                "duty", "teaching", "cloud", "conventional edge"):
        table.add_column(col, justify="left" if col in ("plant", "verdict") else "right")
    for r in rows:
        verdicts = ", ".join(f"{k} {v}/{r['seeds']}" for k, v in r["verdicts"].items())
        table.add_row(
            r["plant"], verdicts, f"{r['ready']}/{r['seeds']}",
            _f(r["ready_at_s_median"], "{:.2f}"), _f(r["handover_at_s_median"], "{:.2f}"),
            _f(r["error_after_cut_median"], "{:.3f}"),
            _f(r["error_after_cut_causal_median"], "{:.3f}"),
            _f(r["deviation_rel_after_handover_max"], "{:.2%}"),
            _f(r["deviation_rel_after_cut_max"], "{:.2%}"),
            _f(r["spikes_median"], "{:,.0f}"), _f(r["messages_down_median"], "{:,.0f}"),
            _f(r["messages_up_median"], "{:,.0f}"), _f(r["duty_median"], "{:.1%}"),
            r["teaching_design"], r["cloud"],
            ", ".join(f"{k} {v}/{r['seeds']}" for k, v in r.get("conventional", {}).items()))
    console.print(table)


def register(app: typer.Typer) -> None:
    """Add ``neuroedge zoo`` to ``app``.

    Parameters
    ----------
    app : typer.Typer
    """

    @app.command("zoo", cls=Command)
    def zoo_cmd(
        seeds: int = typer.Option(3, "--seeds", min=1, help="number of seeds per plant: "
                                  "network.seed 0 .. SEEDS-1"),
        plant: list[str] = typer.Option([], "--plant", help="only these zoo plants"),
        out: Path = typer.Option(Path("results/zoo"), "--out", help="output folder"),
        set_: list[str] = typer.Option(
            [], "--set", help="override a key of the auto scenario on every plant: KEY=VALUE "
            "(e.g. link.loss=0.3)"),
        fail_on: str = typer.Option("", "--fail-on", help=FAIL_ON_HELP),
    ) -> None:
        """The auto scenario (network.config = auto, handover:T) on every zoo plant: verdict,
        readiness, error and deviation after the cut, spikes, messages, duty cycle. The exit
        code is that of the worst verdict among the runs (docs/verdicts.md)."""
        from rich.progress import Progress

        from neuroedge.config.scenario import parse_set
        from neuroedge.studies.zoo import zoo_study, zoo_table

        parse_fail_on(fail_on)
        out = check_output_dir(out)  # before anything runs
        overrides = parse_set(set_)
        with Progress(console=console, transient=True) as bar:
            task = bar.add_task("zoo", total=None)
            records = zoo_study(seeds, plant or None, progress=lambda d, n, what: bar.update(
                task, completed=d, total=n, description=what), overrides=overrides)
        rows = zoo_table(records)
        with_set = f", {' '.join(set_)}" if set_ else ""
        print_zoo_table(rows, f"the auto scenario on the plant zoo{with_set}, {seeds} seeds "
                              "(verdict counts; medians; worst deviation over seeds)")
        for r in rows:
            if not r["all_ok"]:
                console.print(f"[yellow]warning: {r['plant']} is not ok in every seed: "
                              f"{r['verdicts']}[/yellow]")
        write_json(out / "zoo.json", {"overrides": overrides, "records": records, "table": rows})
        console.print(f"wrote {out}/zoo.json")
        exit_for([r["verdict"] for r in records], fail_on)
