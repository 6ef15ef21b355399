"""Bad input, as a user meets it: each case of issue 11 run through the command line, with the
exit code and the one line it prints (a front-page section, computed live in about a second).

Every case fails before any simulation starts, so the section costs no run.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
from pathlib import Path

from neuroedge.studies.frontpage import Section, register

__all__ = ["CASES", "check_cases"]

#: ``(what, arguments of neuroedge)``; ``{tmp}`` is a scratch folder holding a file ``afile``.
CASES = [
    ("negative seed", ["run", "linear", "--seed", "-1"]),
    ("fractional seed", ["run", "linear", "--set", "network.seed=1.5"]),
    ("boolean as a number", ["run", "linear", "--set", "network.k=true"]),
    ("boolean as an integer", ["run", "linear", "--set", "link.latency_steps=true"]),
    ("latency longer than the run", ["run", "linear", "--set",
                                     "link.latency_steps=1000000000"]),
    ("outage before t = 0", ["run", "linear", "--set", "link.outages=[[-5, -1]]"]),
    ("outage after the run", ["run", "linear", "--set", "link.outages=[[100, 200]]"]),
    ("misspelt controller key", ["run", "linear", "--set", "controller.alphaa1=0.3"]),
    ("misspelt key in a sweep", ["sweep", "linear", "--N", "5", "--seeds", "1", "--set",
                                 "controller.QQ=1", "--out", "{tmp}/sweep"]),
    ("--out is a file", ["run", "linear", "--out", "{tmp}/afile"]),
    ("--out under a file", ["run", "linear", "--out", "{tmp}/afile/sub"]),
    ("a million neurons", ["run", "linear", "--N", "1000000", "--out", "{tmp}/big"]),
    ("autonomy over no seed", ["autonomy", "linear", "--cut", "3", "--seeds", "0"]),
    ("scenario /dev/null", ["run", "--scenario", "/dev/null"]),
    ("scenario is a folder", ["run", "--scenario", "{tmp}"]),
]


def check_cases() -> list[dict]:
    """Run every case of :data:`CASES` through :func:`neuroedge.cli.main.main`.

    Returns
    -------
    list of dict
        ``case``, ``command``, ``exit`` (the exit code) and ``message`` (what it printed on
        stderr, one line when the input is rejected as it should be).
    """
    from neuroedge.cli.main import main

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "afile").write_text("not a folder\n")
        for what, args in CASES:
            argv = [a.replace("{tmp}", tmp) for a in args]
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                rc = main(argv)
            msg = err.getvalue().strip().replace(tmp, "TMP")
            shown = " ".join(a.replace("{tmp}", "TMP") for a in args)
            rows.append({"case": what, "command": f"neuroedge {shown}", "exit": rc,
                         "message": msg})
    return rows


@register("bad-input", order=90)
def bad_input_section(out: Path, quick: bool) -> Section:
    """The front page's bad-input table.

    Parameters
    ----------
    out : Path
        The section's folder (unused: no file is written).
    quick : bool
        Unused: the section is quick either way.

    Returns
    -------
    Section
    """
    rows = check_cases()
    ok = sum(r["exit"] == 2 and r["message"].count("\n") == 0 for r in rows)
    return Section(
        title="Bad input: one line naming what is wrong, before anything runs",
        text=(f"{ok} of {len(rows)} cases end with exit code 2 and one line on stderr. Every "
              "scenario key is declared once (type, bounds, doc) and the whole scenario is "
              "validated when it loads; the schema is `neuroedge scenarios --schema`."),
        columns=["case", "command", "exit", "message"],
        rows=rows,
        command="python -c 'from neuroedge.studies.badinput import check_cases; "
                "print(check_cases())'")
