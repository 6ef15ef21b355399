"""A griffe extension: the docstrings' Sphinx roles become cross-reference links.

The package's docstrings are numpydoc, written for Sphinx: ``:func:`run```, ``:class:`~a.b.C```,
``:meth:`RunResult.write```, ``:math:`k h```. mkdocstrings renders Markdown, where a role is
raw text. Before rendering, this extension rewrites each role of every docstring of the
package: a name that resolves (in the docstring's own scope, as Sphinx resolves it) to an
object the reference renders becomes an autorefs link ``[`text`][full.path]``; any other name,
and ``:math:``, becomes inline code. ``~`` shows the last component only, as in Sphinx.
mkdocs.yml loads it; ``tests/test_docs.py`` counts the roles left in the built site (none).
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(func|class|meth|mod|data|attr|exc|obj|const|math):`([^`]+)`")
SKIP = ("neuroedge.cli",)  # not in the reference


def _rendered(obj) -> bool:
    """Whether the reference renders ``obj`` (so that it has an anchor to link to): a module
    of ``docs/make_api.py``'s pages, or a documented public member of one."""
    try:
        target = obj.final_target if obj.is_alias else obj
    except Exception:  # an alias that does not resolve (an outside package)
        return False
    parts = target.path.split(".")
    if parts[0] != "neuroedge" or target.path.startswith(SKIP):
        return False
    if target.is_module:  # the pages skip private modules below the first level
        return not any(p.startswith("_") for p in parts[2:])
    if parts[-1].startswith("_") or not target.docstring:
        return False
    parent = target.parent
    if parent.is_module and parent.is_init_module:  # a package's page shows its docstring only
        return False
    return _rendered(parent)


def _lookup(obj, name: str):
    """The object ``name`` refers to from ``obj``'s docstring, or None."""
    name = name.strip().lstrip(".")
    modules = obj.modules_collection
    head, _, rest = name.partition(".")
    # a full path first, then the name in the docstring's scope (its object, then up)
    candidates = [name]
    scope = obj
    while scope is not None:
        try:
            candidates.append(scope.resolve(head) + ("." + rest if rest else ""))
        except Exception:  # noqa: S112 - not in this scope
            pass
        if head in scope.members:
            candidates.append(f"{scope.path}.{name}")
        scope = scope.parent
    for path in candidates:
        try:
            found = modules[path]
        except Exception:  # noqa: S112 - not this one
            continue
        return found
    return None


class SphinxRoles(griffe.Extension):
    """Turn Sphinx roles into autorefs links once the package is loaded."""

    def on_package(self, *, pkg, **kwargs) -> None:  # griffe >= 1.14
        self._walk(pkg)

    def on_package_loaded(self, *, pkg, **kwargs) -> None:  # older griffe
        self._walk(pkg)

    def _walk(self, obj, seen=None) -> None:
        seen = set() if seen is None else seen
        if obj.path in seen:
            return
        seen.add(obj.path)
        if obj.docstring is not None:
            obj.docstring.value = ROLE.sub(lambda m: self._link(obj, m), obj.docstring.value)
        for member in obj.members.values():
            if not member.is_alias:
                self._walk(member, seen)

    @staticmethod
    def _link(obj, m: re.Match) -> str:
        role, text = m.group(1), m.group(2).strip()
        if role == "math":
            return f"`{text}`"
        label, _, target = text.partition("<")  # :func:`label <target>`
        if target:
            text, shown = target.rstrip(">").strip(), label.strip()
        else:
            shown = text.split(".")[-1] if text.startswith("~") else text
        text = text.lstrip("~")
        shown = shown.lstrip("~")
        if role in ("func", "meth") and not shown.endswith(")"):
            shown += "()"
        found = _lookup(obj, text)
        if found is None or not _rendered(found):
            return f"`{shown}`"
        try:
            path = (found.final_target if found.is_alias else found).path
        except Exception:
            return f"`{shown}`"
        return f"[`{shown}`][{path}]"
