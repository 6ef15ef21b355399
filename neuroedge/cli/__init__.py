"""The command line: the options' shared help, choices and bounds, and the help layer."""

import enum
import re

import typer
from typer.core import TyperCommand, TyperGroup

#: every command's ``--set`` help
SET_HELP = "override a scenario key: KEY=VALUE (VALUE none: the key's default)"
#: every scenario-running command's ``--reading`` help
READING_HELP = ("text (the seed as written; default) or figures (the reading that reproduces "
                "the seed's figures: the teacher every step, the plant holding the end-of-step "
                "u_hat; see docs/readings.md); --set wins over it")
#: every scenario-running command's SCENARIO help
SCENARIO_HELP = "a built-in scenario's name (neuroedge scenarios lists them) or a TOML file"
#: every scenario-running command's ``--seeds`` help (the network seeds 0 .. K-1)
SEEDS_HELP = "number of seeds: network.seed 0 .. SEEDS-1"
#: every scenario-running command's ``--jobs`` help
JOBS_HELP = "parallel worker processes (1: everything in this process; -1: one per CPU)"
#: every figure-drawing command's ``--figures/--no-figures`` help
FIGURES_HELP = "draw the figures (--no-figures: the results only)"


class Reading(enum.StrEnum):
    """How the paper's text is read (``--reading``)."""

    text = "text"
    figures = "figures"


class Transport(enum.StrEnum):
    """Where the cloud runs (``run --transport``)."""

    inprocess = "inprocess"
    zenoh = "zenoh"


class Backend(enum.StrEnum):
    """The parallel backend of a grid of runs (``--backend``)."""

    loky = "loky"
    dask = "dask"
    ray = "ray"


class Schedule(enum.StrEnum):
    """The link before the cut (``autonomy --schedule``)."""

    teach = "teach"
    cut = "cut"


class Design(enum.StrEnum):
    """A teaching design of the state network (``autonomy --design``)."""

    live = "live"
    rehearsal = "rehearsal"
    probe = "probe"


class VideoFormat(enum.StrEnum):
    """The animation's file format (``animate --format``)."""

    gif = "gif"
    mp4 = "mp4"


class DeprecatedOption(FutureWarning):
    """An option spelling that still works but will be removed (shown as one line,
    ``neuroedge: warning: ...``)."""


def _values(args: list[str], opts) -> list[str]:
    """The values given to the option ``opts`` (its spellings) in ``args``."""
    out = []
    for i, a in enumerate(args):
        for o in opts:
            if a == o and i + 1 < len(args):
                out.append(args[i + 1])
            elif a.startswith(o + "="):
                out.append(a[len(o) + 1:])
    return out


def _bad_value(exc, args: list[str]):
    """A one-line :class:`neuroedge.errors.NeuroedgeError` for a value outside an option's
    choices or below its bound (typer's usage error ``exc``), or None for any other."""
    from neuroedge.errors import NeuroedgeError

    param = getattr(exc, "param", None)
    desc = getattr(param, "type_descriptor", None)
    if param is None or desc is None:
        return None
    opts = [*param.opts, *param.secondary_opts]
    name = next((o for o in opts if o.startswith("--")), param.name)
    given = _values(args, opts)
    choices = [str(getattr(c, "value", c)) for c in (desc.choices or ())]
    if choices:
        value = next((v for v in given if v not in choices), given[0] if given else "")
        return NeuroedgeError(f"unknown {name.lstrip('-')} {value!r} for {name}; choose one "
                              f"of {', '.join(choices)}")
    low = desc.parameter_info.min
    if low is not None:
        for v in given:
            try:
                if int(v) < low:
                    return NeuroedgeError(f"{name} must be >= {low}, got {v}")
            except ValueError:
                return NeuroedgeError(f"{name} expects an integer >= {low}, got {v!r}")
    return None


class Command(TyperCommand):
    """A command whose bad choice (an option of an :class:`enum.StrEnum`) or value below an
    option's ``min=`` is a one-line :class:`neuroedge.errors.NeuroedgeError` naming the
    option, the value and what it may be (exit code 2, as every bad input)."""

    def parse_args(self, ctx, args):
        """Parse the command line as click does, turning a bad value into one line.

        Parameters
        ----------
        ctx : click.Context
        args : list of str
            The command's arguments.

        Returns
        -------
        list of str
            What click leaves unparsed.
        """
        given = list(args)
        try:
            return super().parse_args(ctx, args)
        except typer.BadParameter as exc:
            err = _bad_value(exc, given)
            if err is None:
                raise
            raise err from None


_ROLE = re.compile(r":(?:func|class|meth|data|mod|attr|obj|exc):`(~?)([^`]+)`")


def plain(text: str | None) -> str | None:
    """Help text without reStructuredText markup: a double-backquoted literal loses its
    backquotes; a cross-reference role (``:func:``, ``:data:``, ...) becomes the name it
    names, its last part only when the name starts with ``~``.

    Parameters
    ----------
    text : str or None

    Returns
    -------
    str or None
    """
    if not text:
        return text
    text = _ROLE.sub(lambda m: m.group(2).rsplit(".", 1)[-1] if m.group(1) else m.group(2),
                     text)
    return re.sub(r"``([^`]+)``", r"\1", text)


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


def tidy_help(app) -> None:
    """Strip reStructuredText markup (:func:`plain`) from the help of every command, group,
    argument and option of the typer ``app`` (its sub-apps too), in place, before typer builds
    the click commands: ``--help`` and the generated CLI reference show plain text.

    Parameters
    ----------
    app : typer.Typer
    """
    import inspect

    from typer.models import ParameterInfo

    for info in app.registered_commands:
        if info.cls in (None, TyperCommand):
            info.cls = Command
        if info.help is None and info.callback is not None:
            info.help = inspect.getdoc(info.callback)
        info.help = plain(info.help)
        if info.callback is not None:
            for p in inspect.signature(info.callback).parameters.values():
                if isinstance(p.default, ParameterInfo):
                    p.default.help = plain(p.default.help)
    for group in app.registered_groups:
        group.help = plain(group.help)
        sub = group.typer_instance
        sub.info.help = plain(sub.info.help)
        tidy_help(sub)


class GroupedCommands(TyperGroup):
    """A command group whose ``--help`` lists its commands under headings (each command's
    ``rich_help_panel``), in the order of :attr:`panels`, each heading's commands in
    :attr:`order`; commands of no known heading come last, as registered."""

    #: the headings, in order
    panels: tuple[str, ...] = ()
    #: the commands, in the order they are listed (within their heading)
    order: tuple[str, ...] = ()

    def _panel(self, cmd) -> str:
        return getattr(cmd, "rich_help_panel", None) or "Commands"

    def list_commands(self, ctx):
        """The commands' names, by heading, then in :attr:`order`.

        Parameters
        ----------
        ctx : click.Context

        Returns
        -------
        list of str
        """
        names = list(super().list_commands(ctx))
        rank = {p: i for i, p in enumerate(self.panels)}
        pos = {n: i for i, n in enumerate(self.order)}
        return sorted(names, key=lambda n: (rank.get(self._panel(self.commands[n]), len(rank)),
                                            pos.get(n, len(pos))))

    def format_commands(self, ctx, formatter) -> None:
        """Write the commands under their headings into the help.

        Parameters
        ----------
        ctx : click.Context
        formatter : click.HelpFormatter
        """
        groups: dict[str, list] = {}
        for name in self.list_commands(ctx):
            cmd = self.get_command(ctx, name)
            if cmd is None or cmd.hidden:
                continue
            groups.setdefault(self._panel(cmd), []).append((name, cmd))
        if not groups:
            return
        width = formatter.width - 6 - max(len(n) for g in groups.values() for n, _ in g)
        for panel, cmds in groups.items():
            with formatter.section(panel):
                formatter.write_dl([(n, c.get_short_help_str(width)) for n, c in cmds])
