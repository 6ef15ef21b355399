"""Write docs/api/: one page per package of neuroedge, each module's docstrings through
mkdocstrings. Run by ``make docs`` before ``mkdocs build`` (the pages are not committed, so a
new module is in the reference at once).

    .venv/bin/python docs/make_api.py
"""

import pkgutil
import shutil
from pathlib import Path

import neuroedge

OUT = Path(__file__).parent / "api"
SKIP = ("neuroedge.cli",)  # the command line is documented by `neuroedge --help`


def main() -> None:
    """Write the pages."""
    shutil.rmtree(OUT, ignore_errors=True)
    OUT.mkdir()
    groups: dict[str, list[tuple[str, bool]]] = {}
    for info in sorted(pkgutil.walk_packages(neuroedge.__path__, "neuroedge."),
                       key=lambda i: i.name):
        parts = info.name.split(".")
        if info.name.startswith(SKIP) or any(p.startswith("_") for p in parts[2:]):
            continue
        top = parts[1] if not info.ispkg or len(parts) > 2 else parts[1]
        top = "base" if top.startswith("_") or top in ("errors", "io") else top
        groups.setdefault(top, []).append((info.name, info.ispkg))
    (OUT / "index.md").write_text("# neuroedge\n\n::: neuroedge\n    options:\n"
                                  "      members: false\n")
    for top, mods in sorted(groups.items()):
        title = "errors, io, _checks" if top == "base" else f"neuroedge.{top}"
        body = [f"# {title}", ""]
        for m, ispkg in mods:
            # a package's page shows its docstring; its members are on its modules' entries
            opts = ["      members: false"] if ispkg else ["      show_submodules: false"]
            body += [f"::: {m}", "    options:", *opts, ""]
        (OUT / f"{top}.md").write_text("\n".join(body))


if __name__ == "__main__":
    main()
