"""Re-measure two README figures of issue 11 and compare them with the README's text.

- The Fig. 5b plateau: the N at which ``neuroedge sweep linear --N 5,10,15,20,30,40,50,70,100
  --seeds 5 --set link.schedule=always`` says region 2 starts (README: "the plateau ... starts
  at N = ...").
- The per-seed energy increase with the obstacles (``energy_increase_vs_free``, seeds 0-9, the
  seed's literal check and the predictive one, static and moving obstacle): median, lowest and
  highest, as the README quotes them.

Not a unit test (about 90 runs, several minutes): ``.venv/bin/python
benchmarks/check_readme_numbers.py [README ...]`` measures once and compares with each README
given (default: the repository's). Exit code 1 when a README figure differs from the
measurement by more than its last printed digit.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np

import neuroedge as ne
from neuroedge.report.sweep_figures import ERROR, region_boundary
from neuroedge.studies.sweep import sweep

README = Path(__file__).parents[1] / "README.md"
GRID = [5, 10, 15, 20, 30, 40, 50, 70, 100]
#: (scenario, check) in the order the README's sentence quotes them
ENERGY_CASES = [("rendezvous-static", "seed"), ("rendezvous-moving", "seed"),
                ("rendezvous-static", "predictive"), ("rendezvous-moving", "predictive")]


def readme_text(path: Path) -> str:
    """A README with its line breaks folded into spaces and the minus signs made ASCII.

    Parameters
    ----------
    path : Path

    Returns
    -------
    str
    """
    return re.sub(r"\s+", " ", Path(path).read_text()).replace("\u2212", "-")


def measure() -> dict:
    """Run the sweep and the rendezvous runs.

    Returns
    -------
    dict
        ``boundary`` (int) and ``energy`` (per :data:`ENERGY_CASES`: median, lowest, highest
        ``energy_increase_vs_free`` over seeds 0-9, in %).
    """
    ds = sweep("linear", GRID, 5, overrides={"link.schedule": "always"}, jobs=1)
    energy = []
    for name, check in ENERGY_CASES:
        inc = 100 * np.array([
            ne.run(name, overrides={"network.seed": k, "link.check": check}).summary[
                "energy_increase_vs_free"] for k in range(10)])
        energy.append((float(np.median(inc)), float(inc.min()), float(inc.max())))
    return {"boundary": region_boundary(ds, ERROR), "energy": energy}


def compare(path: Path, got: dict) -> bool:
    """Print, figure by figure, what the README at ``path`` says and what was measured.

    Parameters
    ----------
    path : Path
        The README.
    got : dict
        What :func:`measure` returned.

    Returns
    -------
    bool
        Whether every figure matches (to the last digit the README prints).
    """
    text, ok = readme_text(path), True
    print(f"{path}:")
    m = re.search(r"the plateau \(every median within 10 % of the median over the largest "
                  r"third of N\) starts at N = (\d+)", text)
    said = int(m.group(1)) if m else None
    ok &= said == got["boundary"]
    print(f"  Fig. 5b plateau: README N = {said}, measured N = {got['boundary']}")
    para = re.search(r"over the obstacle-free run of the same seed \(`energy_increase_vs_free`\)"
                     r" is, (.*?)\. Our spike count", text)
    quoted = re.findall(r"median ([+-]?\d+\.\d) %, from ([+-]?\d+\.\d) % to ([+-]?\d+\.\d) %",
                        para.group(1)) if para else []
    if len(quoted) != len(ENERGY_CASES):
        print(f"  energy increase: the README quotes {len(quoted)} per-seed distributions, "
              f"expected {len(ENERGY_CASES)}")
        ok = False
    for i, (name, check) in enumerate(ENERGY_CASES):
        g = got["energy"][i]
        said_i = tuple(float(v) for v in quoted[i]) if len(quoted) == len(ENERGY_CASES) else None
        match = said_i is not None and all(
            abs(a - b) <= 0.051 for a, b in zip(g, said_i, strict=True))
        ok &= match
        print(f"  energy increase, {name}, {check} check: README {said_i}, measured median "
              f"{g[0]:+.1f} %, from {g[1]:+.1f} % to {g[2]:+.1f} %"
              + ("" if match else "  <- differs"))
    print("  all README figures match" if ok else "  README differs from the measurement")
    return ok


def main(argv: list[str]) -> int:
    """Measure once, compare with each README given (default: the repository's).

    Parameters
    ----------
    argv : list of str
        README paths.

    Returns
    -------
    int
        0 when every README matches, else 1.
    """
    got = measure()
    results = [compare(Path(p), got) for p in (argv or [README])]
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
