"""Docs that cannot rot: every public function, method and class of the package has a numpydoc
docstring that documents every argument (``Parameters``) and, when it returns a value, what it
returns (``Returns`` or ``Yields``).

The idea follows python-control's ``control/tests/docstrings_test.py`` (walk the package,
compare each signature with its docstring); the code is ours. "Public" means a name without a
leading underscore, defined in a module of neuroedge (not re-exported from elsewhere). The
command-line commands (``*_cmd`` in ``neuroedge.cli``) are documented by their options' help,
which :func:`test_every_cli_option_has_help` checks.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import textwrap
from pathlib import Path

import pytest

import neuroedge

SECTIONS = ("Parameters", "Returns", "Yields", "Raises", "Attributes", "Examples", "Notes",
            "See Also", "Other Parameters", "Warns", "References", "Methods")


def _modules():
    out = [neuroedge]
    for info in pkgutil.walk_packages(neuroedge.__path__, "neuroedge."):
        try:
            out.append(importlib.import_module(info.name))
        except ImportError:  # an optional extra (peers) that is not installed
            continue
    return out


def sections(doc: str) -> dict[str, list[str]]:
    """The numpydoc sections of a docstring: title -> its lines."""
    lines = textwrap.dedent(inspect.cleandoc(doc or "")).splitlines()
    out: dict[str, list[str]] = {}
    current = None
    for i, line in enumerate(lines):
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if line.strip() in SECTIONS and re.fullmatch(r"\s*-{3,}\s*", nxt):
            current = line.strip()
            out[current] = []
            continue
        if current is not None and not re.fullmatch(r"\s*-{3,}\s*", line):
            out[current].append(line)
    return out


def documented_names(lines: list[str]) -> set[str]:
    """Names of a Parameters-like section: ``a : int``, ``a, b : float``, ``*args``, ``a``."""
    names = set()
    for line in lines:
        if not line or line[0].isspace():
            continue
        head = line.split(" : ")[0]
        for name in head.split(","):
            names.add(name.strip().lstrip("*"))
    return names


def _returns_value(fn) -> bool:
    try:
        src = textwrap.dedent(inspect.getsource(fn))
    except (OSError, TypeError):
        return False
    tree = ast.parse(src)
    body = tree.body[0]

    class Finder(ast.NodeVisitor):
        found = False
        yields = False

        def visit_FunctionDef(self, node):
            if node is body:
                self.generic_visit(node)

        visit_AsyncFunctionDef = visit_FunctionDef

        def visit_Lambda(self, node):
            pass

        def visit_ClassDef(self, node):
            pass

        def visit_Return(self, node):
            if node.value is not None and not (isinstance(node.value, ast.Constant)
                                               and node.value.value is None):
                self.found = True

        def visit_Yield(self, node):
            self.yields = True

    f = Finder()
    f.visit(body)
    return f.found or f.yields


def _public_objects():
    seen = set()
    for mod in _modules():
        for name, obj in vars(mod).items():
            if name.startswith("_") or id(obj) in seen:
                continue
            target = getattr(obj, "py_func", obj)  # numba dispatchers: their Python function
            if getattr(target, "__module__", None) != mod.__name__:
                continue
            if inspect.isclass(obj):
                seen.add(id(obj))
                yield f"{mod.__name__}.{name}", obj, "class"
                for mname, meth in vars(obj).items():
                    if mname.startswith("_"):
                        continue
                    if isinstance(meth, staticmethod | classmethod):
                        meth = meth.__func__
                    if inspect.isfunction(meth) and meth.__qualname__.startswith(obj.__name__):
                        yield f"{mod.__name__}.{name}.{mname}", meth, "method"
            elif inspect.isfunction(target):
                seen.add(id(obj))
                if mod.__name__.startswith("neuroedge.cli") and name.endswith("_cmd"):
                    continue
                yield f"{mod.__name__}.{name}", target, "function"


PUBLIC = sorted(_public_objects(), key=lambda t: t[0])


def _params(fn, skip_first: bool) -> list[str]:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return []
    names = [p.name for p in sig.parameters.values()]
    return names[1:] if skip_first and names else names


def problems(qualname: str, obj, kind: str) -> list[str]:
    """What the docstring of ``obj`` lacks."""
    doc = obj.__doc__ if kind != "class" else obj.__dict__.get("__doc__")
    if not doc or not doc.strip():
        return [f"{qualname}: no docstring"]
    sec = sections(doc)
    out = []
    if kind == "class":
        init = obj.__dict__.get("__init__")
        if not getattr(init, "__module__", "").startswith("neuroedge") and not hasattr(
                obj, "__dataclass_fields__"):
            return out  # no constructor of its own (a Protocol, a NamedTuple, an Enum)
        if hasattr(obj, "__dataclass_fields__"):
            params = list(obj.__dataclass_fields__)
        else:
            params = _params(init, skip_first=True)
        given = documented_names(sec.get("Parameters", []) + sec.get("Attributes", []))
    else:
        params = _params(obj, skip_first=kind == "method" and not isinstance(
            inspect.getattr_static(_owner(obj), obj.__name__, None), staticmethod))
        given = documented_names(sec.get("Parameters", []) + sec.get("Other Parameters", []))
        if _returns_value(obj) and not ({"Returns", "Yields"} & set(sec)):
            out.append(f"{qualname}: returns a value but has no Returns section")
    missing = [p for p in params if p not in given]
    if missing:
        out.append(f"{qualname}: arguments not documented: {', '.join(missing)}")
    return out


def _owner(fn):
    mod = inspect.getmodule(fn)
    cls_name = fn.__qualname__.split(".")[0]
    return getattr(mod, cls_name, None)


def test_the_meta_test_finds_what_is_missing():
    def f(a, b):
        """Do.

        Parameters
        ----------
        a : int
        """
        return a

    assert problems("f", f, "function") == [
        "f: returns a value but has no Returns section", "f: arguments not documented: b"]

    def g(a, *, c=1):
        """Do.

        Parameters
        ----------
        a, c : int

        Returns
        -------
        int
        """
        return a

    assert problems("g", g, "function") == []


def test_the_package_has_public_objects():
    assert len(PUBLIC) > 150


#: Definitions not documented yet (a ratchet: each is an expected failure, strict, so that a
#: definition documented later must leave the list; the list only shrinks).
PENDING_FILE = Path(__file__).parent / "data" / "docstrings_pending.txt"
PENDING = set(PENDING_FILE.read_text().split()) if PENDING_FILE.exists() else set()


@pytest.mark.parametrize("qualname, obj, kind", [
    pytest.param(*p, marks=pytest.mark.xfail(strict=True, reason="not documented yet"))
    if p[0] in PENDING else p for p in PUBLIC], ids=[p[0] for p in PUBLIC])
def test_docstring_documents_every_argument(qualname, obj, kind):
    assert problems(qualname, obj, kind) == []


def test_pending_names_exist():
    names = {p[0] for p in PUBLIC}
    assert PENDING <= names, sorted(PENDING - names)


def test_every_cli_option_has_help():
    import typer.main

    from neuroedge.cli.main import app
    group = typer.main.get_command(app)
    assert group.commands
    for name, cmd in group.commands.items():
        assert cmd.help, name
        for p in cmd.params:
            if p.param_type_name == "option":
                assert p.help, f"neuroedge {name} {p.opts[0]}: no help"
