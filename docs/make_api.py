"""Write the generated pages of the documentation. ``make docs`` runs it before ``mkdocs build``.

    python docs/make_api.py            # write the pages
    python docs/make_api.py --check    # exit 1 if a committed generated page is out of date

It writes:

* ``docs/api/``: the curated Python API (``neuroedge.__all__``, grouped) and one page per
  package with its modules' docstrings (through mkdocstrings). Not committed: a new module is in
  the reference at once.
* ``docs/cli.md``: the command-line reference, from the command tree the ``neuroedge`` command
  runs (every command, argument and option, with its type, choices, default and help).
* ``docs/summary-keys.md``: every key of a run's ``summary.json`` with its meaning, from
  ``docs/summary_keys.toml``.

The last two are committed (so that they read on the repository's own pages too) and
``tests/test_docs.py`` checks that they are what this script writes.
"""

from __future__ import annotations

import pkgutil
import re
import shutil
import sys
import tomllib
from pathlib import Path

import neuroedge

DOCS = Path(__file__).resolve().parent
API = DOCS / "api"
SKIP = ("neuroedge.cli",)  # the command line has its own reference, cli.md

#: the public API's groups, in the order a user meets them; every name of ``neuroedge.__all__``
#: is in one of them (tests/test_docs.py)
GROUPS = [
    ("Running a scenario", ["run", "RunResult", "sweep"]),
    ("Scenarios", ["load_scenario", "builtin_names", "Scenario"]),
    ("Building a system yourself", ["assemble", "System"]),
    ("Plants and the cloud's controller", ["LTIPlant", "lqr", "LQRController"]),
    ("The edge network", ["NetworkParams", "EdgeNetwork"]),
    ("The link", ["Schedule", "LinkFaults", "InProcessLink"]),
    ("Errors", ["NeuroedgeError"]),
]
ERRORS_MODULE = "neuroedge.errors"


def canonical(name: str) -> str:
    """The dotted path where a public name of ``neuroedge`` is defined.

    Parameters
    ----------
    name : str
        A name of ``neuroedge.__all__``.

    Returns
    -------
    str
        E.g. ``"neuroedge.sim.runner.run"`` for ``"run"``.
    """
    obj = getattr(neuroedge, name)
    return f"{obj.__module__}.{obj.__qualname__}"


def public_page() -> str:
    """The curated API page: each group's names, each documented in full.

    Returns
    -------
    str
        Markdown for mkdocstrings.
    """
    out = ["# Python API", "",
           "Everything below is importable from the package itself (`import neuroedge as ne`, "
           "then `ne.run`, `ne.Scenario`, ...); it is the API the command line calls and the one "
           "kept stable. The [modules](base.md) document the rest of the package.", ""]
    for title, names in GROUPS:
        out += [f"## {title}", ""]
        for n in names:
            out += [f"::: {canonical(n)}", "    options:", "      heading_level: 3",
                    "      show_root_full_path: false", ""]
        if title == "Errors":
            out += ["Its subclasses, which a caller may catch one by one:", "",
                    f"::: {ERRORS_MODULE}", "    options:", "      heading_level: 3",
                    "      show_root_heading: false", "      members_order: source",
                    "      filters: [\"!^_\", \"!^NeuroedgeError$\"]", ""]
    return "\n".join(out)


def module_groups() -> dict[str, list[tuple[str, bool]]]:
    """The package's modules grouped by top-level package (``base``: the loose modules).

    Returns
    -------
    dict
        ``group -> [(module, is_package), ...]``.
    """
    groups: dict[str, list[tuple[str, bool]]] = {}
    for info in sorted(pkgutil.walk_packages(neuroedge.__path__, "neuroedge."),
                       key=lambda i: i.name):
        parts = info.name.split(".")
        if info.name.startswith(SKIP) or any(p.startswith("_") for p in parts[2:]):
            continue
        top = "base" if parts[1].startswith("_") or parts[1] in ("errors", "io") else parts[1]
        groups.setdefault(top, []).append((info.name, info.ispkg))
    return groups


def module_page(top: str, mods: list[tuple[str, bool]]) -> str:
    """One package's page: each module's docstring and members, the public API left out
    (it has its own page, and one object has one place).

    Parameters
    ----------
    top : str
        The group's name.
    mods : list of (str, bool)
        Its modules and whether each is a package.

    Returns
    -------
    str
    """
    where = {canonical(n).rsplit(".", 1)[0]: [] for n in neuroedge.__all__}
    for n in neuroedge.__all__:
        mod, qual = canonical(n).rsplit(".", 1)
        where[mod].append(qual)
    title = "errors, io, _checks" if top == "base" else f"neuroedge.{top}"
    body = [f"# {title}", ""]
    if top == "base":
        body += ["The modules every layer uses. The Python API is on [its own page](index.md).",
                 ""]
    for m, ispkg in mods:
        if m == ERRORS_MODULE:  # on the public page, whole
            body += [f"`{m}`: the errors, on [the Python API page](index.md#errors).", ""]
            continue
        # a package's page shows its docstring; its members are on its modules' entries
        opts = ["      members: false"] if ispkg else ["      show_submodules: false"]
        skip = where.get(m)
        if skip and not ispkg:
            names = "|".join(skip)
            opts.append(f'      filters: ["!^_", "!^({names})$"]')
        body += [f"::: {m}", "    options:", *opts, ""]
    return "\n".join(body)


# ---------------------------------------------------------------------------- the CLI reference

def _cell(text: str) -> str:
    return " ".join((text or "").split()).replace("|", "\\|")


def _commands(cmd, path: str):
    """(path, command) of every command under ``cmd``, in the order help lists them."""
    yield path, cmd
    if hasattr(cmd, "list_commands"):  # a group
        ctx = cmd.context_class(cmd, info_name=path.split()[-1])
        for name in cmd.list_commands(ctx):
            yield from _commands(cmd.get_command(ctx, name), f"{path} {name}")


def command_tree():
    """The ``neuroedge`` command as click sees it (typer builds it from ``neuroedge.cli``).

    Returns
    -------
    click.Command
    """
    import typer

    from neuroedge.cli.main import app

    return typer.main.get_command(app)


def cli_page() -> str:
    """The command-line reference.

    Returns
    -------
    str
        Markdown.
    """
    out = ["# Command-line reference", "",
           "Generated from the `neuroedge` command itself (`python docs/make_api.py`); "
           "`neuroedge COMMAND --help` prints the same. Bad input is a one-line error and exit "
           "code 2; a run whose verdict is `diverged` exits 3; Ctrl-C exits 130.", ""]
    root = command_tree()
    parents = {}
    for path, cmd in _commands(root, "neuroedge"):
        level = "#" * min(1 + len(path.split()), 4)
        out += [f"{level} `{path}`", ""]
        parent = parents.get(path.rsplit(" ", 1)[0]) if " " in path else None
        ctx = cmd.context_class(cmd, info_name=path.split()[-1], parent=parent)
        parents[path] = ctx
        pieces = " ".join(cmd.collect_usage_pieces(ctx))
        out += ["```", f"{path} {pieces}".rstrip(), "```", ""]
        if cmd.help:  # a numpydoc "Parameters" section is for the code: the table says it
            text = re.split(r"\n\s*Parameters\s*\n\s*-{3,}", cmd.help)[0]
            out += [" ".join(para.split()) + "\n" for para in text.split("\n\n")]
        rows = [(p.param_type_name, p.get_help_record(ctx)) for p in cmd.params]
        rows = [(kind, rec) for kind, rec in rows if rec]  # hidden ones have none
        args = [rec for kind, rec in rows if kind == "argument"]
        opts = [rec for kind, rec in rows if kind == "option"]
        for title, recs in (("argument", args), ("option", opts)):
            if recs:
                out += [f"| {title} | meaning |", "|---|---|"]
                out += [f"| `{_cell(name)}` | {_cell(text)} |" for name, text in recs]
                out.append("")
        if hasattr(cmd, "list_commands"):
            panels: dict[str, list[str]] = {}  # the headings of `--help`, in its order
            for s in cmd.list_commands(ctx):
                panel = getattr(cmd.get_command(ctx, s), "rich_help_panel", None) or "Commands"
                panels.setdefault(panel, []).append(s)
            for panel, subs in panels.items():
                out += [f"{panel}: " + ", ".join(f"`{path} {s}`" for s in subs) + ".", ""]
    return "\n".join(out).rstrip() + "\n"


# --------------------------------------------------------------------- the summary keys

def summary_keys() -> list[tuple[str, dict[str, str]]]:
    """The documented summary keys, by group.

    Returns
    -------
    list of (str, dict)
        ``(title, {key: meaning})``, from ``docs/summary_keys.toml``.
    """
    data = tomllib.loads((DOCS / "summary_keys.toml").read_text())
    return [(g["title"], g["keys"]) for g in data["group"]]


def summary_page() -> str:
    """The reference of the summary keys.

    Returns
    -------
    str
        Markdown.
    """
    out = ["# The summary keys", "",
           "Every run writes `summary.json` (and `ne.run(...).summary` holds the same): one "
           "value per key below. A key is present only when its part of the run exists (an "
           "obstacle, a cut, a rehearsal, a shield, real-time pacing). An undefined number is "
           "`null` and named in `nonfinite_metrics`. Generated from `docs/summary_keys.toml`; a "
           "test checks that every key of real runs is here.", ""]
    for title, keys in summary_keys():
        out += [f"## {title}", "", "| key | meaning |", "|---|---|"]
        out += [f"| `{k}` | {_cell(v)} |" for k, v in keys.items()]
        out.append("")
    return "\n".join(out).rstrip() + "\n"


COMMITTED = {"cli.md": cli_page, "summary-keys.md": summary_page}


def main(argv: list[str] | None = None) -> int:
    """Write the pages, or with ``--check`` compare the committed ones.

    Parameters
    ----------
    argv : list of str, optional
        ``["--check"]`` or nothing.

    Returns
    -------
    int
        The exit code.
    """
    argv = sys.argv[1:] if argv is None else argv
    if "--check" in argv:
        stale = [n for n, make in COMMITTED.items() if (DOCS / n).read_text() != make()]
        for n in stale:
            print(f"docs/{n} is out of date: run python docs/make_api.py", file=sys.stderr)
        return 1 if stale else 0
    for n, make in COMMITTED.items():
        (DOCS / n).write_text(make())
    shutil.rmtree(API, ignore_errors=True)
    API.mkdir()
    (API / "index.md").write_text(public_page())
    for top, mods in sorted(module_groups().items()):
        (API / f"{top}.md").write_text(module_page(top, mods))
    return 0


if __name__ == "__main__":
    sys.exit(main())
