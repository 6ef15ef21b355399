"""mkdocs hooks: the changelog page is the repository's CHANGELOG.md, read at build time (one
file, not a copy in docs/)."""

import re
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parent.parent


def on_files(files, config):
    """Add ``changelog.md`` from ``CHANGELOG.md``."""
    text = (ROOT / "CHANGELOG.md").read_text()
    files.append(File.generated(config, "changelog.md", content=text))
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


def on_page_markdown(markdown, page, config, files):
    """A Sphinx role in a page's own text (the scenario schema is generated from the keys'
    docs, which use them) becomes inline code; the API pages' docstrings are handled by
    ``docs/griffe_roles.py``, which links them."""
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
