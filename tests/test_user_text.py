"""User-facing text speaks to users: no history, no machine paths.

The README, the documentation pages, the package's docstrings (modules, classes, functions,
methods), the command line's help and the built-in scenarios' descriptions are read by users,
who have none of the project's own past:
no dates or times of day of our work, no numbered sessions or issues, no before/after stories,
no paths of the machine the project was built on, no pointers to files users do not have.
History goes to CHANGELOG.md; dated benchmark figures live in ``benchmarks/results/*.json``.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
import typer

ROOT = Path(__file__).resolve().parent.parent

#: (pattern, what it is): each is history or a machine's detail, never a user's concern.
FORBIDDEN = [
    (re.compile(r"\b20\d\d-\d\d-\d\d\b"), "a date"),
    (re.compile(r"\b\d{1,2}:\d\d(?::\d\d)?(?: ?UTC)\b"), "a time of day"),
    (re.compile(r"\bsessions? \d+\b", re.I), "a session number"),
    (re.compile(r"\b(?:last|previous|this) session's\b", re.I), "a session"),
    (re.compile(r"\bissues? #?\d+\b", re.I), "an issue number"),
    (re.compile(r"/work/|/root/"), "a machine path"),
    (re.compile(r"\bbefore (?:and|/) after\b", re.I), "a before/after story"),
    (re.compile(r"\bSPEC(?:\.md)?\b"), "a pointer to SPEC.md"),
    (re.compile(r"\bload (?:average )?(?:about )?\d", re.I), "a machine's load"),
]


def offences(text: str) -> list[str]:
    """Each forbidden match in ``text``, as ``'what: match'``."""
    return [f"{what}: {m.group()!r}" for pat, what in FORBIDDEN for m in pat.finditer(text)]


@pytest.mark.parametrize("text, n", [
    ("measured on 2026-12-21 at 11:04 UTC", 2), ("session 7 and issue 13", 2),
    ("git clone /work/main X", 1), ("the same figures before and after the fix", 1),
    ("see SPEC.md", 1), ("(load 5 to 7)", 1),
    ("the spec decorator, a link session, 10 issues of a journal", 0),
])
def test_the_patterns_find_what_they_are_for(text, n):
    assert len(offences(text)) == n, offences(text)


def _pages():
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_pages_tell_no_history(page):
    bad = [f"{page.name}:{i}: {o}" for i, line in enumerate(page.read_text().splitlines(), 1)
           for o in offences(line)]
    assert not bad, "\n".join(bad)


def _docstrings():
    """(where, docstring) of every module, class, function and method of the package."""
    for path in sorted((ROOT / "neuroedge").rglob("*.py")):
        tree = ast.parse(path.read_text())
        rel = path.relative_to(ROOT).as_posix()
        for node in ast.walk(tree):
            if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef |
                          ast.AsyncFunctionDef):
                doc = ast.get_docstring(node, clean=False)
                if doc:
                    yield f"{rel}:{getattr(node, 'name', '<module>')}", doc


def test_docstrings_tell_no_history():
    docs = list(_docstrings())
    assert len(docs) > 300  # the walk found the package
    bad = [f"{where}: {o}" for where, doc in docs for o in offences(doc)]
    assert not bad, "\n".join(bad)


def _help_texts(cmd, path: str):
    yield path, cmd.help or ""
    for p in cmd.params:
        yield f"{path} {p.name}", getattr(p, "help", None) or ""
    if hasattr(cmd, "list_commands"):  # a group (typer's own click)
        ctx = cmd.context_class(cmd)
        for name in cmd.list_commands(ctx):
            yield from _help_texts(cmd.get_command(ctx, name), f"{path} {name}")


def test_cli_help_tells_no_history():
    from neuroedge.cli.main import app

    texts = list(_help_texts(typer.main.get_command(app), "neuroedge"))
    assert len(texts) > 50
    bad = [f"{where}: {o}" for where, text in texts for o in offences(text)]
    assert not bad, "\n".join(bad)


def test_scenario_descriptions_tell_no_history():
    import neuroedge as ne

    bad = [f"{name}: {o}" for name in ne.builtin_names()
           for o in offences(ne.load_scenario(name).description)]
    assert not bad, "\n".join(bad)
