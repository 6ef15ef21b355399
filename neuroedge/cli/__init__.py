"""The command line."""

#: every command's ``--set`` help
SET_HELP = "override a scenario key: KEY=VALUE (VALUE none: the key's default)"
#: every scenario-running command's ``--reading`` help
READING_HELP = ("text (the seed as written; default) or figures (the reading that reproduces "
                "the seed's figures: the teacher every step, the plant holding the end-of-step "
                "u_hat; see docs/readings.md); --set wins over it")


def exit_for(verdicts, fail_on: str | None) -> None:
    """End a command that ran scenarios with the exit code of its runs' verdicts (one table
    for every command: :func:`neuroedge.sim.verdict.exit_code`, ``docs/verdicts.md``); return
    when it is 0.

    Parameters
    ----------
    verdicts : iterable of str
        The verdicts of the runs made.
    fail_on : str or None
        ``--fail-on``: the verdicts beyond ``diverged`` and ``keepout-entered`` that fail.
    """
    import typer

    from neuroedge.sim.verdict import exit_code, parse_fail_on

    code = exit_code(verdicts, parse_fail_on(fail_on))
    if code:
        raise typer.Exit(code)
