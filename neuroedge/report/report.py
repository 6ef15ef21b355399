"""The reproduction report: one table of the seed's claims beside ours, and every figure."""

from __future__ import annotations

import html
import os
import re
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


def fmt(v, digits: int = 4) -> str:
    """A number or flag for a table, in one format: ``digits`` significant digits, thousands
    separators, no exponent between 0.001 and 10^15 (``34,080`` beside ``-0.05082``).

    Parameters
    ----------
    v : object
    digits : int
        Significant digits of a float.

    Returns
    -------
    str
    """
    import math
    import numbers

    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, numbers.Integral):
        return f"{int(v):,}"
    if isinstance(v, numbers.Real):
        v = float(v)
        if not math.isfinite(v):
            return str(v)
        if v == 0:
            return "0"
        r = float(f"{v:.{digits}g}")  # rounded to its significant digits
        a = abs(r)
        if a < 1e-3 or a >= 1e15:
            m, e = f"{r:.{digits - 1}e}".split("e")
            return f"{m.rstrip('0').rstrip('.')}e{int(e)}"
        decimals = max(0, digits - 1 - math.floor(math.log10(a)))
        t = f"{r:,.{decimals}f}"
        return t.rstrip("0").rstrip(".") if "." in t else t
    if isinstance(v, list | tuple):
        return "[" + ", ".join(fmt(x, digits) for x in v) + "]"
    return str(v)


#: table headers for the identifiers the studies' tables use, where the rule of
#: :func:`label` does not read well
LABELS = {"N": "N", "dt": "time step (s)", "pct": "%", "pJ": "pJ", "rmse": "RMSE",
          "mse": "MSE", "u": "u", "x0": "x0"}
#: unit suffixes of identifiers
_UNITS = {"s": "s", "ms": "ms", "us": "µs", "pct": "%", "pJ": "pJ", "uJ": "µJ", "m": "m",
          "x": "x", "bytes": "bytes", "frac": "fraction"}
#: words of identifiers spelled out
_WORDS = {"diff": "difference", "med": "median", "max": "max.", "min": "min.", "n": "number of",
          "eta0": "with eta = 0", "norm": "normalized", "err": "error", "ref": "reference"}


def label(col: str) -> str:
    """A human column label for a table column: ``handover_at_s_median`` becomes
    ``handover at, median (s)``; a label that already has a space is kept.

    Parameters
    ----------
    col : str

    Returns
    -------
    str
    """
    if " " in col:
        return col
    if col in LABELS:
        return LABELS[col]
    words = col.split("_")
    unit, stat = None, None
    if len(words) > 1 and words[-1] in ("median", "mean", "max", "min", "p50", "p99"):
        stat = words.pop()
    if len(words) > 1 and words[-1] in _UNITS:
        unit = _UNITS[words.pop()]
    text = " ".join(_WORDS.get(w, w) for w in words)
    if stat:
        text += f", {stat}"
    return text + (f" ({unit})" if unit else "")


#: the claims tables' columns (keys of a row) and their headers: both readings side by side
COLS = ("claim", "seed_value", "tolerance", "measured_value", "verdict", "spread_text",
        "figures_measured_value", "figures_verdict", "figures_spread_text", "cause_class",
        "cause")
HEAD = ("claim", "the paper", "tolerance", "ours, text reading", "verdict, text",
        "seeds: median [range], text", "ours, figures reading", "verdict, figures",
        "seeds: median [range], figures", "class of the cause (differs under both)",
        "how measured; cause of the difference")
#: what every claim's run also measures; one value per run, so shown once per run in the
#: header of its figure's section
CONTEXT = (("link_duty_cycle", "link duty cycle (text)"),
           ("normalized_control_error", "norm. error (end of step)"),
           ("normalized_control_error_applied", "norm. error (causal: the u the plant held)"),
           ("normalized_control_error_eta0", "norm. error, eta = 0"))
#: the claims' groups, in the page's order: ``key -> title``
GROUPS = {
    "fig3": "Fig. 3: the workbench's states for N = 5, 15, 30",
    "fig4": "Fig. 4: the workbench's control signal for N = 5, 15, 30",
    "fig5": "Fig. 5: spikes, error and energy against N",
    "fig6": "Fig. 6: the slow weights for N = 10 and 50",
    "fig8": "Figs. 8-11: rendezvous without an obstacle",
    "fig12": "Figs. 12-15: rendezvous with a static obstacle",
    "fig16": "Figs. 16-19: rendezvous with a moving obstacle",
    "text": "Energy and the text's other numbers",
}


def group_of(name: str) -> str:
    """The key of :data:`GROUPS` a claim or a figure caption belongs to.

    Parameters
    ----------
    name : str
        A claim (``Fig. 5b: ...``, ``rendezvous-static: ...``) or a figure's caption.

    Returns
    -------
    str
    """
    if "energy increase" in name or "% of conventional" in name or "K_c" in name:
        return "text"
    for prefix, key in (("rendezvous-static", "fig12"), ("rendezvous-moving", "fig16"),
                        ("Video: moving", "fig16"), ("rendezvous", "fig8")):
        if name.startswith(prefix):
            return key
    m = re.match(r"Fig\. (\d+)", name)
    if m and f"fig{m.group(1)}" in GROUPS:
        return f"fig{m.group(1)}"
    if name.startswith("workbench N = 30"):  # the N = 30 run of Fig. 5a
        return "fig5"
    return "text"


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


def _run_of(c: dict) -> str | None:
    """The run a claim names (``rendezvous-static``, ``workbench``), or None."""
    name = c["claim"].split(":")[0]
    return (name if name.startswith("rendezvous") else
            "workbench" if name.startswith(("workbench", "Fig.")) else None)


def _ctx_text(h: str, v) -> str:
    return f"{h} {100 * v:.1f} %" if h.startswith("link duty") else f"{h} {fmt(v)}"


def context_lines(claims: list[dict]) -> list[str]:
    """The context values of a group's claims, once per run (:data:`CONTEXT`): one line per
    run, or per distinct set of values of a run, naming the claims when a run has several.
    A claim that names no run takes the name of the run with its values.

    Parameters
    ----------
    claims : list of dict

    Returns
    -------
    list of str
    """
    seen: dict = {}
    for c in claims:
        vals = tuple(c.get(k) for k, _ in CONTEXT)
        if all(v is None for v in vals):
            continue
        seen.setdefault(vals, []).append(c)
    lines = []
    named = [(vals, _run_of(cs[0])) for vals, cs in seen.items()]
    for vals, cs in seen.items():
        run = _run_of(cs[0]) or "the run of the claims below"
        what = "; ".join(_ctx_text(h, v) for (_, h), v in zip(CONTEXT, vals, strict=True)
                         if v is not None)
        who = ""
        if sum(r == run for _, r in named) > 1 or _run_of(cs[0]) is None:
            who = f" (for: {'; '.join(c['claim'] for c in cs)})"
        lines.append(f"{run}{who}: {what}")
    return lines


def _figure_md(cap: str, path: str, out: Path) -> list[str]:
    svg = Path(path).with_suffix(".svg")
    vec = path.endswith(".png") and (out / svg).is_file()
    return [f"![{cap}]({path})", "", f"*{cap}*" + (f" ([SVG]({svg.as_posix()}))" if vec else ""),
            ""]


def _figure_html(cap: str, path: str, out: Path) -> str:
    vec = ""
    if path.endswith(".png") and (out / path).with_suffix(".svg").is_file():
        vec = f' <a href="{html.escape(Path(path).with_suffix(".svg").as_posix())}">SVG</a>'
    return (f'<figure><img src="{html.escape(path)}" alt="{html.escape(cap)}">'
            f"<figcaption>{html.escape(cap)}{vec}</figcaption></figure>")


#: a raw settings string, ``key=value,key=value``
_SETTINGS = re.compile(r"^[\w.]+=[^,=]*(,[\w.]+=[^,=]*)+$")


def cell(v) -> str:
    """A table cell: :func:`fmt`, and a raw settings string ``loss=0,latency_steps=0`` spaced
    as ``loss = 0, latency_steps = 0``.

    Parameters
    ----------
    v : object

    Returns
    -------
    str
    """
    t = fmt(v)
    if isinstance(v, str) and _SETTINGS.match(v):
        t = ", ".join(" = ".join(kv.split("=", 1)) for kv in v.split(","))
    return t


def _table_md(columns, heads, rows) -> list[str]:
    md = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    md += ["| " + " | ".join(cell(r.get(c, "")).replace("|", "\\|").replace("\n", " ")
                             for c in columns) + " |" for r in rows]
    return md + [""]


def _table_html(columns, heads, rows, cls: str = "", color=None) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in heads)
    body = []
    for r in rows:
        style = f' style="background:{color(r)}"' if color else ""
        body.append(f"<tr{style}>" + "".join(f"<td>{html.escape(cell(r.get(c, '')))}</td>"
                                             for c in columns) + "</tr>")
    c = f' class="{cls}"' if cls else ""
    return f"<table{c}><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _section_md(sec: Section, out: Path) -> list[str]:
    md = [f"## {sec.title}", "", sec.text, ""]
    if sec.columns:
        md += _table_md(sec.columns, [label(c) for c in sec.columns], sec.rows)
    for cap, p in sec.figures.items():
        md += _figure_md(cap, os.path.relpath(Path(p), out), out)
    if sec.command:
        md += [f"Reproduce: `{sec.command}`", ""]
    return md


def _section_html(sec: Section, out: Path) -> str:
    parts = [f"<h2>{html.escape(sec.title)}</h2>", f"<p>{html.escape(sec.text)}</p>"]
    if sec.columns:
        parts.append(_table_html(sec.columns, [label(c) for c in sec.columns], sec.rows))
    figs = [_figure_html(cap, os.path.relpath(Path(p), out), out)
            for cap, p in sec.figures.items()]
    if figs:
        parts.append(f'<div class="figs">{"".join(figs)}</div>')
    if sec.command:
        parts.append(f"<p>Reproduce: <code>{html.escape(sec.command)}</code></p>")
    return "\n".join(parts)


STYLE = """<style>
body { font-family: sans-serif; margin: 2em; max-width: 1500px; }
table { border-collapse: collapse; font-size: 13px; margin: 0.5em 0 1.5em; }
td, th { border: 1px solid #bbb; padding: 4px 6px; vertical-align: top; }
th { background: #eee; }
.figs { display: flex; flex-wrap: wrap; gap: 1em; }
figure { margin: 0.5em 0; flex: 1 1 640px; max-width: 900px; }
img { max-width: 100%; }
.context { font-size: 13px; color: #333; }
nav { margin: 0.5em 0 1.5em; }
</style>"""


def _page(title: str, nav: str, body: str) -> str:
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">\n'
            f"<title>{html.escape(title)}</title>\n{STYLE}</head><body>\n"
            f"<h1>{html.escape(title)}</h1>\n<nav>{nav}</nav>\n{body}\n</body></html>\n")


def write_report(out: Path, claims: list[dict], figures: dict, meta: dict,
                 sections: list[Section] | None = None) -> tuple[Path, Path]:
    """Write the science page (``report.md``, ``report.html``: the summary, the paper's claims
    grouped by figure, each group's table below its figures, the paper's inconsistencies) and
    the engineering page (``engineering.md``, ``engineering.html``: the capability
    sections), linked from each other, into ``out`` (figures linked relatively).

    Parameters
    ----------
    out : Path
        The report's folder.
    claims : list of dict
        The paper's claims beside our measurements.
    figures : dict
        ``caption -> path`` of the paper's figures.
    meta : dict
        ``quick``, ``sweep_grid``, ``sweep_seeds``, ``timings_s``.
    sections : list of Section, optional
        The capability sections: the engineering page.

    Returns
    -------
    (Path, Path)
        ``report.md`` and ``report.html``.
    """
    sections = sections or []
    out = Path(out)
    rel = {k: os.path.relpath(Path(v), out) for k, v in figures.items()
           if str(v).endswith((".png", ".gif"))}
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
        + ". The runs use the paper's schedule with its literal periodic check (link.check = "
        "'seed'). "
        + (f"The figures reading is the overlay {readings.get('figures')} on every scenario "
           "(neuroedge run SCENARIO --reading figures). " if readings else "")
        + "A claim is reproduced only within the tolerance shown in its row; a claim about N "
        "is the median over the seeds, with its range. Each section's header gives, once per "
        "run, the link duty cycle (fraction of control steps at which the edge needed the "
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
    command = "neuroedge reproduce" + (" --quick" if meta.get("quick") else "")
    rows = [_row(c) for c in claims]
    groups = {k: ([r for r in rows if group_of(r["claim"]) == k],
                  {t: p for t, p in rel.items() if group_of(t) == k}) for k in GROUPS}
    title = "neuroedge: the paper's claims beside our measurements"
    etitle = "neuroedge: engineering beyond the paper"

    # -- science page, markdown
    md = [f"# {title}", ""]
    if lead:
        md += [lead, ""]
    md += [intro, "", "Engineering (verdicts, faults, safety, speed, bad input, attacks, "
           "comparison): [engineering.md](engineering.md)", ""]
    for k, (rs, figs) in groups.items():
        if not rs and not figs:
            continue
        md += [f"## {GROUPS[k]}", ""]
        md += [f"- {ln}" for ln in context_lines(rs)] + ([""] if context_lines(rs) else [])
        for cap, p in figs.items():
            md += _figure_md(cap, p, out)
        if rs:
            md += _table_md(COLS, HEAD, rs)
    md += ["## The paper's internal inconsistencies", ""]
    md += [f"- {x}" for x in INCONSISTENCIES]
    md += ["", f"Reproduce: `{command}`.", ""]
    write_text(out / "report.md", "\n".join(md))

    # -- science page, html
    body = [f"<p><b>{html.escape(lead)}</b></p>" if lead else "",
            f"<p>{html.escape(intro)}</p>"]
    for k, (rs, figs) in groups.items():
        if not rs and not figs:
            continue
        body.append(f'<h2 id="{k}">{html.escape(GROUPS[k])}</h2>')
        ctx = context_lines(rs)
        if ctx:
            body.append('<ul class="context">' + "".join(f"<li>{html.escape(x)}</li>"
                                                          for x in ctx) + "</ul>")
        if figs:
            body.append('<div class="figs">' + "".join(_figure_html(c, p, out)
                                                      for c, p in figs.items()) + "</div>")
        if rs:
            body.append(_table_html(COLS, HEAD, rs, cls="claims",
                                    color=lambda r: VERDICT_COLOR.get(r["verdict"], "#fff")))
    body += ["<h2>The paper's internal inconsistencies</h2>",
             f"<ul>{''.join(f'<li>{html.escape(x)}</li>' for x in INCONSISTENCIES)}</ul>",
             f"<p>Reproduce: <code>{html.escape(command)}</code></p>"]
    toc = " · ".join(f'<a href="#{k}">{html.escape(GROUPS[k].split(":")[0])}</a>'
                     for k, (rs, figs) in groups.items() if rs or figs)
    nav = ('<a href="engineering.html">Engineering page</a> (verdicts, faults, safety, speed, '
           f"bad input, attacks, comparison) · {toc}")
    write_text(out / "report.html", _page(title, nav, "\n".join(body)))

    # -- engineering page
    emd = [f"# {etitle}", "", "The paper's claims, by figure: [report.md](report.md)", ""]
    for sec in sections:
        emd += _section_md(sec, out) + [""]
    emd += [f"Reproduce: `{command}`.", ""]
    write_text(out / "engineering.md", "\n".join(emd))
    enav = '<a href="report.html">Science page</a> (the paper\'s claims, by figure)'
    write_text(out / "engineering.html",
               _page(etitle, enav, "\n".join(_section_html(s, out) for s in sections)
                     + f"\n<p>Reproduce: <code>{html.escape(command)}</code></p>"))
    return out / "report.md", out / "report.html"
