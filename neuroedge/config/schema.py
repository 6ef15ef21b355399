"""The scenario schema, generated from the declarations (``neuroedge scenarios --schema``).

Every key, its type, bounds, default and doc come from the one declaration of the field
(:func:`neuroedge._checks.param`); nothing here is written by hand but the order of the tables.
"""

from __future__ import annotations

import textwrap

from neuroedge._checks import declared
from neuroedge.config.scenario import KIND_TABLES, TABLES, toml_value
from neuroedge.config.specs import ObstacleSpec

__all__ = ["schema_markdown", "schema_toml", "tables"]

#: Order of the tables in the schema.
ORDER = ("plant", "controller", "obstacles", "simulation", "network", "link", "teaching",
         "safety", "sensor", "shield", "energy")


def tables() -> list[tuple[str, str, list[dict]]]:
    """Every scenario table with its declared fields.

    Returns
    -------
    list of (header, summary, fields)
        ``header`` as written in TOML (``[plant]  kind = "lti"``, ``[[obstacles]]``),
        the first line of the declaring class's docstring and
        :func:`~neuroedge._checks.declared` rows.
    """
    out = []
    for sec in ORDER:
        if sec in KIND_TABLES:
            for kind, cls in KIND_TABLES[sec].items():
                out.append((f'[{sec}] kind = "{kind}"', _summary(cls), declared(cls)))
        elif sec == "obstacles":
            out.append(("[[obstacles]]", _summary(ObstacleSpec), declared(ObstacleSpec)))
        else:
            rows = [r for cls in TABLES[sec] for r in declared(cls)]
            out.append((f"[{sec}]", _summary(TABLES[sec][0]), rows))
    return out


def _summary(cls) -> str:
    return " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())


def _what(row: dict) -> str:
    return row["type"] + (f", {row['bounds']}" if row["bounds"] else "")


def schema_toml() -> str:
    """The schema as a commented TOML file: every key with its default (or ``required``).

    Returns
    -------
    str
    """
    lines = ["# neuroedge scenario schema: every key, generated from its declaration.",
             "# Keys commented out have no default value in TOML (None) or are required.",
             'name = "my-scenario"  # str, required', 'description = ""  # str', ""]
    for header, summary, rows in tables():
        lines += [f"# {summary}", header.split(" kind")[0] if " kind" in header else header]
        if " kind" in header:
            lines[-1] += f"  # {header.split('] ', 1)[1]}"
        for row in rows:
            lines += ["# " + ln for ln in textwrap.wrap(f"{row['doc']} ({_what(row)})", 96)]
            if row["required"]:
                lines.append(f"# {row['name']} = ...  (required)")
            elif row["default"] is None:
                lines.append(f"# {row['name']} = ...  (default: none)")
            else:
                lines.append(f"{row['name']} = {toml_value(row['default'])}")
        lines.append("")
    return "\n".join(lines)


def schema_markdown() -> str:
    """The schema as a Markdown page (docs/scenario-schema.md is this text).

    Returns
    -------
    str
    """
    out = ["# Scenario schema", "",
           "Generated from the declarations by `neuroedge scenarios --schema --markdown`; "
           "`tests/test_config.py` fails when this page differs from them. A scenario is a "
           "TOML file with `name`, `description` and the tables below; every key is "
           "validated when the scenario loads, and an error names the key.", ""]
    for header, summary, rows in tables():
        out += [f"## `{header}`", "", summary, "", "| key | type | default | meaning |",
                "|---|---|---|---|"]
        for row in rows:
            default = "required" if row["required"] else (
                "none" if row["default"] is None else f"`{toml_value(row['default'])}`")
            doc = row["doc"].replace("|", "\\|").replace("\n", " ")
            out.append(f"| `{row['name']}` | {_what(row).replace('|', '/')} | {default} | "
                       f"{doc} |")
        out.append("")
    return "\n".join(out)
