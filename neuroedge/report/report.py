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


COLS = ("claim", "seed_value", "tolerance", "measured_value", "verdict", "spread_text",
        "figures_measured_value", "figures_verdict", "figures_spread_text", "link_duty_cycle",
        "normalized_control_error", "normalized_control_error_applied",
        "normalized_control_error_eta0", "cause_class", "cause")
HEAD = ("claim", "seed", "tolerance", "ours, text reading", "verdict, text",
        "seeds: median [range], text", "ours, figures reading", "verdict, figures",
        "seeds: median [range], figures", "link duty cycle (text)",
        "norm. error (end of step)", "norm. error (causal: the u the plant held)",
        "norm. error, eta = 0", "class of the cause (differs under both)",
        "how measured; cause of the difference")


def spread_text(sp) -> str:
    """A claim's seed spread as ``median [min, max] (n seeds)``, or ``-``.

    Parameters
    ----------
    sp : dict or None
        ``median``, ``min``, ``max``, ``n_seeds``.

    Returns
    -------
    str
    """
    if not sp:
        return "-"
    return f"{fmt(sp['median'])} [{fmt(sp['min'])}, {fmt(sp['max'])}] ({sp['n_seeds']} seeds)"


def _row(c: dict) -> dict:
    """A claim with its spreads as text and the figures reading's cause after its own."""
    r = {**c, "spread_text": spread_text(c.get("spread")),
         "figures_spread_text": spread_text(c.get("figures_spread"))}
    if c.get("cause_class"):
        r["cause_class"] = f"{c['cause_class']}: {c.get('cause_class_reason', '')}"
    if c.get("figures_cause") and c.get("figures_cause") != c.get("cause"):
        r["cause"] = f"{c['cause']} Figures reading: {c['figures_cause']}"
    return r


#: the seed's internal inconsistencies, each with its arithmetic
INCONSISTENCIES = (
    "Fig. 15c: 4,382 spikes x 23.6 pJ = 1.03e5 pJ, but the text and Fig. 15c give 8.1e4 pJ "
    "(the obstacle-free total of Fig. 11c).",
    "Abstract: +27.2 % energy with the static obstacle, but 4,382 / 3,434 - 1 = 27.6 % (and "
    "8.1e4 / 8.1e4 - 1 = 0 % from the printed energies).",
    "Fig. 4: the fluctuation at N = 5 is 10.5 x that at N = 15 and about 3 x that at N = 30: "
    "then N = 15 fluctuates 3.5 x less than N = 30, against the claim that accuracy grows "
    "with N.",
    "Fig. 6: the weights of N = 10 are 'updated again near t = 1.8 s', but a check falls every "
    "50 steps of 0.01 s (0.5, 1.0, 1.5, 2.0 s): no update can start at 1.8 s.",
    "Section 4.1: 'a 0.1-second timestep' against '1,000 time steps' in 10 s and 30,000 "
    "potential spikes for 30 neurons: the step is 0.01 s.",
    "Table 1: Q = 1e-6 I6 and R = I3 cannot belong to a 2-state, 1-input plant; its K_c is the "
    "LQR of Q = I2, R = 1.",
)


def summary_paragraph(claims: list[dict]) -> str:
    """The report's first paragraph: what reproduces, under which reading, and what that
    implies for the seed's communication claim.

    Parameters
    ----------
    claims : list of dict
        Side-by-side rows (``verdict``, ``figures_verdict``, ``figures_link_duty_cycle``).

    Returns
    -------
    str
    """
    n = len(claims)
    t = sum(c["verdict"] == "reproduced" for c in claims)
    f = sum(c.get("figures_verdict") == "reproduced" for c in claims)
    wb = [c for c in claims if c.get("group") == "workbench"]
    tw = sum(c["verdict"] == "reproduced" for c in wb)
    fw = sum(c.get("figures_verdict") == "reproduced" for c in wb)
    only_fig = [c["claim"] for c in wb if c.get("figures_verdict") == "reproduced"
                and c["verdict"] != "reproduced"]
    duty = next((c.get("figures_link_duty_cycle") for c in wb
                 if c.get("figures_link_duty_cycle") is not None), None)
    duty_t = next((c.get("link_duty_cycle") for c in wb), None)
    red = next((c for c in wb if c["claim"].startswith("Fig. 5b: normalized tracking")), None)
    return (
        f"Of the seed's {n} claims with a number, {t} reproduce under the text reading (the "
        f"seed as written: no u between checks) and {f} under the figures reading; of its "
        f"{len(wb)} workbench claims, {tw} and {fw}. The N-dependence of Figs. 3-6 and the "
        "headline -96 % appear only under the figures reading"
        + (f" ({'; '.join(only_fig)})" if only_fig else "") + ". That reading streams the "
        "cloud's u and the feedback at every step and lets the threshold check gate the "
        "learning only"
        + (f" (link duty cycle {100 * duty:.0f} %, against {100 * duty_t:.0f} % under the "
           "text reading)" if duty is not None and duty_t is not None else "")
        + ", and its plant holds the end-of-step u_hat, which a real edge cannot (it would "
        "need the cloud's u of a step before acting on it). So the seed's figures are those "
        "of a network taught at every step: they do not support its claim that the edge "
        "reduces the communication with the cloud."
        + (f" Fig. 5b's change from N = 5 to 30: {fmt(red['measured_value'])} % under the text "
           f"reading, {fmt(red.get('figures_measured_value'))} % under the figures reading "
           "(the seed: -96 %)." if red else ""))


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
    fcounts = {v: sum(c.get("figures_verdict") == v for c in claims) for v in VERDICT_COLOR}
    mode = "quick" if meta.get("quick") else "full"
    readings = meta.get("readings") or {}
    lead = summary_paragraph(claims) if any("figures_verdict" in c for c in claims) else ""
    intro = (
        f"Reproduction of Ahmadvand, Sharif & Banad ({mode} run: N-sweep over "
        f"{len(meta['sweep_grid'])} sizes x {meta['sweep_seeds']} seeds; total "
        f"{meta['timings_s']['total']:.0f} s). Verdicts, text reading: "
        + ", ".join(f"{n} {v}" for v, n in counts.items())
        + (("; figures reading: " + ", ".join(f"{n} {v}" for v, n in fcounts.items()))
           if lead else "")
        + ". The runs use the seed's schedule with its literal periodic check (link.check = "
        "'seed'). "
        + (f"The figures reading is the overlay {readings.get('figures')} on every scenario "
           "(neuroedge run SCENARIO --reading figures). " if readings else "")
        + "A claim is reproduced only within the tolerance shown in its row; a claim about N "
        "is the median over the seeds, with its range. Every row also "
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
    rows_ = [_row(c) for c in claims]
    md = ["# neuroedge: the seed's claims beside our measurements", ""]
    if lead:
        md += [lead, ""]
    md += [intro, "", "| " + " | ".join(HEAD) + " |", "|" + "---|" * len(HEAD)]
    for c in rows_:
        md.append("| " + " | ".join(fmt(c.get(k, "")).replace("|", "\\|") for k in COLS) + " |")
    md += ["", "## The seed's internal inconsistencies", ""]
    md += [f"- {x}" for x in INCONSISTENCIES]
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
    for c in rows_:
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
{f"<p><b>{html.escape(lead)}</b></p>" if lead else ""}
<p>{html.escape(intro)}</p>
<table><thead><tr>{''.join(f'<th>{html.escape(h)}</th>' for h in HEAD)}</tr></thead>
<tbody>{''.join(rows)}</tbody></table>
<h2>The seed's internal inconsistencies</h2>
<ul>{''.join(f"<li>{html.escape(x)}</li>" for x in INCONSISTENCIES)}</ul>
{''.join(_section_html(sec, out) for sec in sections)}
<h2>Figures of the seed</h2>
{figs}
<p>Reproduce: <code>neuroedge reproduce{' --quick' if meta.get('quick') else ''}</code></p>
</body></html>
"""
    write_text(out / "report.html", page)
    return out / "report.md", out / "report.html"
