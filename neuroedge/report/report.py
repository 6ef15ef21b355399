"""The reproduction report: one table of the seed's claims beside ours, and every figure."""

from __future__ import annotations

import html
import os
from dataclasses import dataclass, field
from pathlib import Path

from neuroedge.io import write_text


@dataclass
class Section:
    """One capability section of the front-page report.

    Attributes
    ----------
    title : str
    text : str
        A paragraph: what was run and what it shows (honestly: say where it fails).
    columns : list of str
        Table columns (keys of ``rows``).
    rows : list of dict
        Table rows.
    figures : dict
        ``caption -> path`` of PNG figures.
    command : str
        The command that reproduces the section in full.
    failed : bool
        The section could not be computed (the text says why).
    seconds : float
        Time it took.
    """

    title: str
    text: str = ""
    columns: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    figures: dict = field(default_factory=dict)
    command: str = ""
    failed: bool = False
    seconds: float = 0.0

VERDICT_COLOR = {"reproduced": "#d8f0d8", "differs": "#f8e0c0",
                 "not reproducible as stated": "#f4c8c8"}


def fmt(v) -> str:
    """A number or flag for a table: thousands separators for ints, 4 significant digits.

    Parameters
    ----------
    v : object

    Returns
    -------
    str
    """
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, int):
        return f"{v:,}"
    if isinstance(v, float):
        if v != v:
            return "nan"
        return f"{v:.4g}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(fmt(x) for x in v) + "]"
    return str(v)


COLS = ("claim", "seed_value", "measured_value", "tolerance", "verdict", "link_duty_cycle",
        "normalized_control_error", "normalized_control_error_applied",
        "normalized_control_error_eta0", "cause")
HEAD = ("claim", "seed", "ours", "tolerance", "verdict", "link duty cycle",
        "norm. error (end of step)", "norm. error (causal: the u the plant held)",
        "norm. error, eta = 0", "how measured; cause of the difference")


def _section_md(sec: Section, out: Path) -> list[str]:
    md = [f"## {sec.title}", "", sec.text, ""]
    if sec.columns:
        md += ["| " + " | ".join(sec.columns) + " |", "|" + "---|" * len(sec.columns)]
        md += ["| " + " | ".join(fmt(r.get(c, "")).replace("|", "\\|") for c in sec.columns)
               + " |" for r in sec.rows]
        md.append("")
    for cap, p in sec.figures.items():
        md += [f"![{cap}]({os.path.relpath(Path(p), out)})", "", f"*{cap}*", ""]
    if sec.command:
        md += [f"Reproduce: `{sec.command}`", ""]
    return md


def _section_html(sec: Section, out: Path) -> str:
    parts = [f"<h2>{html.escape(sec.title)}</h2>", f"<p>{html.escape(sec.text)}</p>"]
    if sec.columns:
        head = "".join(f"<th>{html.escape(c)}</th>" for c in sec.columns)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(fmt(r.get(c, '')))}</td>"
                                         for c in sec.columns) + "</tr>" for r in sec.rows)
        parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
    for cap, p in sec.figures.items():
        rel = html.escape(os.path.relpath(Path(p), out))
        parts.append(f'<figure><img src="{rel}" alt="{html.escape(cap)}">'
                     f"<figcaption>{html.escape(cap)}</figcaption></figure>")
    if sec.command:
        parts.append(f"<p>Reproduce: <code>{html.escape(sec.command)}</code></p>")
    return "\n".join(parts)


def write_report(out: Path, claims: list[dict], figures: dict, meta: dict,
                 sections: list[Section] | None = None) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` into ``out`` (figures linked relatively).

    Parameters
    ----------
    out : Path
        The report's folder.
    claims : list of dict
        The seed's claims beside our measurements.
    figures : dict
        ``caption -> path`` of the seed's figures.
    meta : dict
        ``quick``, ``sweep_grid``, ``sweep_seeds``, ``timings_s``.
    sections : list of Section, optional
        The capability sections, after the claims.

    Returns
    -------
    (Path, Path)
        ``report.md`` and ``report.html``.
    """
    sections = sections or []
    out = Path(out)
    rel = {k: os.path.relpath(Path(v), out) for k, v in figures.items()}
    counts = {v: sum(c["verdict"] == v for c in claims) for v in VERDICT_COLOR}
    mode = "quick" if meta.get("quick") else "full"
    intro = (
        f"Reproduction of Ahmadvand, Sharif & Banad ({mode} run: N-sweep over "
        f"{len(meta['sweep_grid'])} sizes x {meta['sweep_seeds']} seeds; total "
        f"{meta['timings_s']['total']:.0f} s). Verdicts: "
        + ", ".join(f"{n} {v}" for v, n in counts.items())
        + ". The runs use the seed's schedule with its literal periodic check (link.check = "
        "'seed'). A claim is reproduced only within the tolerance shown in its row. Every row also "
        "shows the link duty cycle (fraction of control steps at which the edge needed the "
        "cloud's u), both errors (u_hat at the end of each step, after its feedback sub-steps "
        "toward that step's u, and the causal one: the u the plant held over the step) and "
        "the same run with the plasticity off (eta = 0), so that what the learning "
        "contributes is visible."
    )
    prov = meta.get("provenance") or {}
    if prov:  # a front page says when and from which code it was made
        intro += (f" Written {prov.get('measured_utc', '?')} by neuroedge "
                  f"{prov.get('neuroedge_version', '?')}"
                  + (f" at commit {prov['commit']}" if prov.get("commit") else "")
                  + f" on {prov.get('machine', '?')} with {prov.get('cpus', '?')} CPUs.")
    # markdown
    md = ["# neuroedge: the seed's claims beside our measurements", "", intro, "",
          "| " + " | ".join(HEAD) + " |", "|" + "---|" * len(HEAD)]
    for c in claims:
        md.append("| " + " | ".join(fmt(c.get(k, "")).replace("|", "\\|") for k in COLS) + " |")
    for sec in sections:
        md += [""] + _section_md(sec, out)
    md += ["", "## Figures", ""]
    for title, path in rel.items():
        if path.endswith((".png", ".gif")):
            md += [f"### {title}", "", f"![{title}]({path})", ""]
    md += ["Reproduce: `neuroedge reproduce" + (" --quick" if meta.get("quick") else "") +
           "`.", ""]
    write_text(out / "report.md", "\n".join(md))
    # html
    rows = []
    for c in claims:
        tds = "".join(f"<td>{html.escape(fmt(c.get(k, '')))}</td>" for k in COLS)
        color = VERDICT_COLOR.get(c["verdict"], "#fff")
        rows.append(f'<tr style="background:{color}">{tds}</tr>')
    figs = "".join(
        f"<figure><img src=\"{html.escape(p)}\" alt=\"{html.escape(t)}\">"
        f"<figcaption>{html.escape(t)}</figcaption></figure>"
        for t, p in rel.items() if p.endswith((".png", ".gif")))
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>neuroedge reproduction report</title>
<style>
body {{ font-family: sans-serif; margin: 2em; max-width: 1400px; }}
table {{ border-collapse: collapse; font-size: 13px; }}
td, th {{ border: 1px solid #bbb; padding: 4px 6px; vertical-align: top; }}
th {{ background: #eee; }}
figure {{ display: inline-block; margin: 1em; max-width: 1000px; vertical-align: top; }}
img {{ max-width: 100%; }}
</style></head><body>
<h1>neuroedge: the seed's claims beside our measurements</h1>
<p>{html.escape(intro)}</p>
<table><thead><tr>{''.join(f'<th>{html.escape(h)}</th>' for h in HEAD)}</tr></thead>
<tbody>{''.join(rows)}</tbody></table>
{''.join(_section_html(sec, out) for sec in sections)}
<h2>Figures of the seed</h2>
{figs}
<p>Reproduce: <code>neuroedge reproduce{' --quick' if meta.get('quick') else ''}</code></p>
</body></html>
"""
    write_text(out / "report.html", page)
    return out / "report.md", out / "report.html"
