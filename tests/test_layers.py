"""Imports run downward only: every import in the package, lazy ones (inside functions) and
``importlib.import_module("neuroedge...")`` strings included, goes to a layer at or below the
importing module's, and the packages' import graph has no cycle."""

import ast
from pathlib import Path

import neuroedge

ROOT = Path(neuroedge.__file__).parent
#: layer of each top-level module or package of neuroedge (higher may import lower)
LAYERS = {
    "errors": 0, "io": 0, "_checks": 0,
    "plants": 1, "control": 1, "snn": 1, "link": 1, "energy": 1,
    "config": 2,
    "sim": 3,
    "peers": 4, "report": 4,
    "studies": 5,
    "cli": 6,
    "__init__": 7,
}


def _part(module: str) -> str:
    """Top-level part of a dotted neuroedge module name (``neuroedge.sim.loop`` -> ``sim``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _imports(path: Path, root: Path = ROOT):
    """Every neuroedge module ``path`` imports, with the line."""
    rel = path.relative_to(root.parent).with_suffix("")
    pkg = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("neuroedge"):
                    yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative import
                base = pkg[: len(pkg) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("neuroedge"):
                if mod == "neuroedge":
                    for a in node.names:
                        yield f"neuroedge.{a.name}", node.lineno
                else:
                    yield mod, node.lineno
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(
                node.func, "id", None)) == "import_module" and node.args
              and isinstance(node.args[0], ast.Constant)
              and str(node.args[0].value).startswith("neuroedge")):
            yield node.args[0].value, node.lineno


def _modules():
    return [p for p in ROOT.rglob("*.py") if "__pycache__" not in p.parts]


def test_every_part_has_a_layer():
    parts = {p.relative_to(ROOT).parts[0].removesuffix(".py") for p in _modules()}
    assert parts <= set(LAYERS), f"no layer for {sorted(parts - set(LAYERS))}"


def test_imports_run_downward():
    bad = []
    for path in _modules():
        rel = path.relative_to(ROOT)
        me = rel.parts[0].removesuffix(".py")
        for mod, line in _imports(path):
            other = _part(mod)
            if other not in LAYERS:
                continue
            if LAYERS[other] > LAYERS[me]:
                bad.append(f"{rel}:{line} ({me}, layer {LAYERS[me]}) imports {mod} "
                           f"(layer {LAYERS[other]})")
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_no_cycle_between_packages():
    graph: dict[str, set[str]] = {}
    for path in _modules():
        me = path.relative_to(ROOT).parts[0].removesuffix(".py")
        for mod, _ in _imports(path):
            other = _part(mod)
            if other != me and other != "__init__":
                graph.setdefault(me, set()).add(other)
    seen, stack = set(), []

    def visit(n):
        if n in stack:
            raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(n):] + [n]))
        if n in seen:
            return
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            visit(m)
        stack.pop()
        seen.add(n)

    for n in sorted(graph):
        visit(n)


def test_the_checker_sees_a_lazy_upward_import(tmp_path):
    """The walker itself: a lazy import inside a function is found."""
    f = tmp_path / "neuroedge" / "sim" / "m.py"
    f.parent.mkdir(parents=True)
    f.write_text("def f():\n    from neuroedge.studies import autonomy\n"
                 "    from ..report import figures\n"
                 "    importlib.import_module('neuroedge.cli.main')\n")
    found = sorted(_part(m) for m, _ in _imports(f, tmp_path / "neuroedge"))
    assert found == ["cli", "report", "studies"]
