"""mkdocs hooks: pages built from the repository's own files at build time (one file, not a copy
in docs/): the changelog from CHANGELOG.md, the examples gallery from examples/*.py; and a check
that no raw Sphinx role is left in the site."""

import ast
import re
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parent.parent


#: the gallery's order: from the paper's experiment to your own data
EXAMPLES = ["workbench", "own_plant", "gym_plant", "sweep_n", "read_result"]


def examples_page() -> str:
    """The gallery: each script's docstring as its text, the rest as its code."""
    out = ["# Examples", "",
           "Short scripts, each run by the test suite (`tests/test_examples.py`). Run one from "
           "the repository's root: `python examples/NAME.py`.", ""]
    paths = sorted((ROOT / "examples").glob("*.py"),
                   key=lambda p: (EXAMPLES.index(p.stem) if p.stem in EXAMPLES else 99, p.stem))
    for path in paths:
        src = path.read_text()
        tree = ast.parse(src)
        doc = ast.get_docstring(tree) or path.stem
        first, _, rest = doc.partition("\n\n")  # the first paragraph names the example
        first = " ".join(first.split())
        title, colon, more = first.partition(": ")
        rest = (more[0].upper() + more[1:] + "\n\n" if colon else "") + rest
        body = src.split('"""', 2)[2].lstrip("\n") if src.lstrip().startswith('"""') else src
        out += [f"## {title.rstrip('.')}", "", f"`examples/{path.name}`", "", rest.strip(), "",
                "```python", body.rstrip(), "```", ""]
    return "\n".join(out)


def on_files(files, config):
    """Add ``changelog.md`` from ``CHANGELOG.md`` and ``examples.md`` from ``examples/``."""
    text = (ROOT / "CHANGELOG.md").read_text()
    files.append(File.generated(config, "changelog.md", content=text))
    files.append(File.generated(config, "examples.md", content=examples_page()))
    return files


ROLE = re.compile(r":(?:py:)?(func|class|meth|mod|data|attr|exc|obj|const|math):`([^`]+)`")


def _code(m: re.Match) -> str:
    role, text = m.group(1), m.group(2).strip()
    label, _, target = text.partition("<")
    shown = label.strip() if target else text.lstrip("~").split(".")[-1] if text.startswith(
        "~") else text
    if role in ("func", "meth") and not shown.endswith(")"):
        shown += "()"
    return f"`{shown}`"


BENCH = "<!-- the last benchmark results -->"


def bench_table() -> str:
    """The last ``make bench`` results, as the report's speed section states them (from
    ``benchmarks/results/*.json``, each with when and at which commit it measured)."""
    from neuroedge.studies.speed import bench_rows

    rows = ["| what | measured value | when, commit |", "|---|---|---|"]
    rows += [f"| {r['what']} | {r['value']} | {r.get('measured', '')} |" for r in bench_rows()]
    return "\n".join(rows)


def on_page_markdown(markdown, page, config, files):
    """A Sphinx role in a page's own text (the scenario schema is generated from the keys'
    docs, which use them) becomes inline code; the API pages' docstrings are handled by
    ``docs/griffe_roles.py``, which links them. The speed page gets the last benchmark
    results in place of its marker."""
    if BENCH in markdown:
        markdown = markdown.replace(BENCH, bench_table())
    return ROLE.sub(_code, markdown)


RAW = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj|math):(?:`|<code>)")


def on_post_build(config):
    """Fail the build when a raw Sphinx role is left on a page (each should be a link or code)."""
    site = Path(config["site_dir"])
    raw = [f"{p.relative_to(site)}: {m.group()}" for p in site.rglob("*.html")
           for m in RAW.finditer(p.read_text())]
    if raw:
        from mkdocs.exceptions import Abort

        raise Abort(f"{len(raw)} raw Sphinx role(s) in the site, e.g. " + "; ".join(raw[:5]))
