"""Bad input, as a user meets it: each case with the one line it is rejected with
(a front-page section, computed live in about a second).

Each case calls the function the command line calls (the CLI prints the same message after
``neuroedge: error:`` and exits with code 2; ``tests/test_bad_input.py`` checks that through the
CLI). Every case fails before any simulation starts, so the section costs no run.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from neuroedge.config.scenario import load_scenario
from neuroedge.errors import NeuroedgeError
from neuroedge.io import check_output_dir
from neuroedge.studies.frontpage import Section, register

__all__ = ["CASES", "check_cases"]


def _load(**overrides):
    return lambda tmp: load_scenario("linear", overrides)


def _run_big(tmp):
    from neuroedge.sim import run
    return run("linear", overrides={"network.N": 1_000_000})


def _sweep_typo(tmp):
    from neuroedge.studies.sweep import sweep
    return sweep("linear", [5], 1, overrides={"controller.QQ": 1.0})


def _unstabilizable(tmp):
    from neuroedge.sim import assemble
    return assemble(load_scenario("linear", {"plant.A": [[1.0, 0.0], [0.0, 1.0]],
                                             "plant.B": [[0.0], [1.0]]}))


def _indefinite_weight(tmp):
    from neuroedge.sim import assemble
    return assemble(load_scenario("linear", {"controller.Q": [[-1.0, 0.0], [0.0, 1.0]]}))


def _lqr_too_fast(tmp):
    from neuroedge.sim import assemble
    return assemble(load_scenario("linear", {"plant.A": [[0.0]], "plant.B": [[1.0]],
                                             "plant.x0": [1.0], "controller.Q": [[40401.0]],
                                             "controller.R": [[1.0]], "link.e_th": [0.1]}))


def _key_not_hex(tmp):
    from neuroedge.link.wire import load_key
    (Path(tmp) / "afile").chmod(0o600)  # its owner's only: the text is what is wrong
    return load_key(Path(tmp) / "afile")


def _autonomy_no_seed(tmp):
    from neuroedge.studies.autonomy import compare
    return compare("linear", 3.0, seeds=0, nengo=False)


#: ``(what, the command line that meets it, callable(tmp) that must raise NeuroedgeError)``;
#: ``tmp`` is a scratch folder holding a file ``afile``.
CASES = [
    ("negative seed", "neuroedge run linear --seed -1", _load(**{"network.seed": -1})),
    ("fractional seed", "neuroedge run linear --set network.seed=1.5",
     _load(**{"network.seed": 1.5})),
    ("boolean as a number", "--set network.k=true", _load(**{"network.k": True})),
    ("boolean as an integer", "--set link.latency_steps=true",
     _load(**{"link.latency_steps": True})),
    ("latency longer than the run", "--set link.latency_steps=1000000000",
     _load(**{"link.latency_steps": 1_000_000_000})),
    ("outage before t = 0", "--set 'link.outages=[[-5, -1]]'",
     _load(**{"link.outages": [[-5, -1]]})),
    ("outage after the run", "--set 'link.outages=[[100, 200]]'",
     _load(**{"link.outages": [[100, 200]]})),
    ("misspelt controller key", "--set controller.alphaa1=0.3",
     _load(**{"controller.alphaa1": 0.3})),
    ("misspelt key in a sweep", "neuroedge sweep linear --N 5 --seeds 1 --set controller.QQ=1",
     _sweep_typo),
    ("--out is a file", "neuroedge run linear --out afile",
     lambda tmp: check_output_dir(Path(tmp) / "afile")),
    ("--out under a file", "neuroedge run linear --out afile/sub",
     lambda tmp: check_output_dir(Path(tmp) / "afile" / "sub")),
    ("a million neurons", "neuroedge run linear --N 1000000", _run_big),
    ("a plant no controller can stabilise",
     "--set 'plant.A=[[1,0],[0,1]]' --set 'plant.B=[[0],[1]]'", _unstabilizable),
    ("autonomy over no seed", "neuroedge autonomy linear --cut 3 --seeds 0",
     _autonomy_no_seed),
    ("misspelt key in a table", "--set 'network={NN=10}'", _load(network={"NN": 10})),
    ("a name that leaves results/", "neuroedge run linear --set name=../../etc/x",
     _load(name="../../etc/x")),
    ("an indefinite LQR weight", "--set 'controller.Q=[[-1, 0], [0, 1]]'", _indefinite_weight),
    ("a link key file that is not hex", "--set link.key_file=afile", _key_not_hex),
    ("an LQR too fast for the control step", "x' = u with --set 'controller.Q=[[40401]]' "
     "(K = 201 at dt = 0.01)", _lqr_too_fast),
    ("scenario /dev/null", "neuroedge run --scenario /dev/null",
     lambda tmp: load_scenario("/dev/null")),
    ("scenario is a folder", "neuroedge run --scenario DIR", lambda tmp: load_scenario(tmp)),
]


def check_cases() -> list[dict]:
    """Run every case of :data:`CASES`.

    Returns
    -------
    list of dict
        ``case``, ``command`` and ``message``: the one line of the
        :class:`~neuroedge.errors.NeuroedgeError` it raised, or ``NOT REJECTED`` when it raised
        none.
    """
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "afile").write_text("not a folder\n")
        for what, command, fn in CASES:
            try:
                fn(tmp)
                msg = "NOT REJECTED"
            except NeuroedgeError as exc:
                msg = str(exc).replace(tmp, "DIR")
            rows.append({"case": what, "command": command, "message": msg})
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
    ok = sum(r["message"] != "NOT REJECTED" and "\n" not in r["message"] for r in rows)
    return Section(
        title="Bad input: one line naming what is wrong, before anything runs",
        text=(f"{ok} of {len(rows)} cases are rejected with one line (the command line prints "
              "it after `neuroedge: error:` and exits with code 2). Every scenario key is "
              "declared once (type, bounds, doc) and the whole scenario is validated when it "
              "loads; the schema is `neuroedge scenarios --schema`."),
        columns=["case", "command", "message"],
        rows=rows,
        command="python -c 'from neuroedge.studies.badinput import check_cases; "
                "print(check_cases())'")
