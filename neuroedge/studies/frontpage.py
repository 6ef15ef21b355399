"""The front page's capability sections: one registered function per capability.

``make run`` (``neuroedge reproduce --quick``) writes the report that is the product's front
page: the seed's claims first, then one section per capability beyond the seed (autonomy,
faults, the plant zoo, edge safety, speed...). A capability registers a function that computes
its section quickly (a few seconds: ``make run`` must stay short) and returns a
:class:`Section`::

    from neuroedge.studies.frontpage import Section, register

    @register("faults", order=20)
    def faults_section(out, quick):
        ...
        return Section(title="A link that fails", text="...", columns=[...], rows=[...],
                       figures={"caption": out / "faults.png"}, command="neuroedge faults ...")

The report layer renders sections as given; it never imports a study.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from neuroedge.report.report import Section

__all__ = ["SECTIONS", "Section", "build_sections", "register"]

#: ``name -> (order, function(out: Path, quick: bool) -> Section)``
SECTIONS: dict[str, tuple[int, Callable[[Path, bool], Section]]] = {}


def register(name: str, order: int = 50):
    """Decorator: register ``fn(out, quick) -> Section`` as the front page's section ``name``.

    Parameters
    ----------
    name : str
        Unique section name (also its sub-folder of the report's output folder).
    order : int
        Sections appear by increasing ``order``.

    Returns
    -------
    callable
        The decorator.
    """

    def deco(fn):
        SECTIONS[name] = (order, fn)
        return fn

    return deco


def build_sections(out: Path, quick: bool = True, progress=print) -> list[Section]:
    """Compute every registered section, in order, each into ``out / name``.

    Parameters
    ----------
    out : Path
        The report's folder.
    quick : bool
        The quick variant (``make run``).
    progress : callable
        Receives one line per section.

    Returns
    -------
    list of Section
        A section whose function raised becomes a section that says so (the report never
        silently drops a capability).
    """
    _load_builtin_sections()
    sections = []
    for name, (_, fn) in sorted(SECTIONS.items(), key=lambda kv: (kv[1][0], kv[0])):
        t0 = time.perf_counter()
        d = Path(out) / name
        d.mkdir(parents=True, exist_ok=True)
        try:
            sec = fn(d, quick)
        except Exception as exc:  # noqa: BLE001 - shown in the report, and on the terminal
            sec = Section(title=name, text=f"FAILED to compute this section: {exc}",
                          failed=True)
        sec.seconds = time.perf_counter() - t0
        progress(f"  section {name}: {sec.seconds:.1f} s" + (" FAILED" if sec.failed else ""))
        sections.append(sec)
    return sections


def _load_builtin_sections() -> None:
    """Import the studies that register sections (each registers itself on import)."""
    import importlib

    for mod in BUILTIN_SECTION_MODULES:
        importlib.import_module(mod)


#: studies whose import registers a front-page section (add yours here)
BUILTIN_SECTION_MODULES: list[str] = ["neuroedge.studies.keepout", "neuroedge.studies.attack",
                                      "neuroedge.studies.zoo",
                                      "neuroedge.studies.compare",
                                      "neuroedge.studies.suite",
                                      "neuroedge.studies.integrators",
                                      "neuroedge.studies.badinput",
                                      "neuroedge.studies.verdicts",
                                      "neuroedge.studies.faults",
                                      "neuroedge.studies.speed"]
