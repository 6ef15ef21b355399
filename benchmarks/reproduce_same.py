"""Whether two ``neuroedge reproduce`` outputs report the same numbers.

Usage::

    neuroedge reproduce --quick --jobs 1 --out /tmp/before   # on the old commit
    neuroedge reproduce --quick --out /tmp/after             # on the new one
    .venv/bin/python benchmarks/reproduce_same.py /tmp/before /tmp/after

Compares, with ``==``, ``claims.json`` and every other JSON file (each run's ``summary.json``,
the sweeps' and sections' run files) after dropping the keys that are timings or clocks
(:data:`TIMING`), checks that both folders hold the same files and that every PNG and GIF is
byte for byte the same, and lists the lines of ``report.md`` that differ (its wall-time
columns do). Exit 0 when everything but those lines is the same, 1 otherwise.
"""

from __future__ import annotations

import difflib
import json
import sys
from pathlib import Path

#: keys whose values are wall times or clock readings, not results
TIMING = {"wall_s", "wall_s_total", "qp_mean_solve_time_s", "timings_s", "run_time_s",
          "finished_utc"}


def strip(obj):
    """``obj`` without the :data:`TIMING` keys (or any key containing ``wall``), recursively.

    Parameters
    ----------
    obj : object
        Parsed JSON.

    Returns
    -------
    object
    """
    if isinstance(obj, dict):
        return {k: strip(v) for k, v in obj.items() if k not in TIMING and "wall" not in k}
    if isinstance(obj, list):
        return [strip(v) for v in obj]
    return obj


def compare(a: Path, b: Path) -> list[str]:
    """What differs between two reproduce folders (report.md's lines aside).

    Parameters
    ----------
    a, b : Path
        Output folders of ``neuroedge reproduce``.

    Returns
    -------
    list of str
        One line per difference; empty when they report the same.
    """
    bad = []
    files_a = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    files_b = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    if files_a != files_b:
        bad.append(f"file sets differ: {sorted(set(files_a) ^ set(files_b))[:10]}")
    for rel in sorted(set(files_a) & set(files_b)):
        pa, pb = a / rel, b / rel
        if rel.suffix == ".json":
            ja, jb = json.loads(pa.read_text()), json.loads(pb.read_text())
            if strip(ja) != strip(jb):
                keys = ([k for k in strip(ja) if strip(ja.get(k)) != strip(jb.get(k))]
                        if isinstance(ja, dict) else [])
                bad.append(f"{rel}: {keys[:10]}")
        elif rel.suffix in (".png", ".gif") and pa.read_bytes() != pb.read_bytes():
            bad.append(f"{rel}: not byte for byte the same")
    return bad


def main(argv: list[str]) -> int:
    """Compare the two folders in ``argv`` and print the result.

    Parameters
    ----------
    argv : list of str
        ``[before, after]``.

    Returns
    -------
    int
        0: the same numbers; 1: something differs; 2: bad arguments.
    """
    if len(argv) != 2 or not all(Path(p, "claims.json").is_file() for p in argv):
        print("usage: reproduce_same.py BEFORE AFTER (two reproduce output folders)",
              file=sys.stderr)
        return 2
    a, b = (Path(p) for p in argv)
    bad = compare(a, b)
    n_json = sum(1 for _ in a.rglob("*.json"))
    claims = "!=" if any(x.startswith("claims.json") for x in bad) else "=="
    print(f"{n_json} JSON files, claims.json {claims}; timing keys ignored: {sorted(TIMING)}")
    ra, rb = ((p / "report.md").read_text().splitlines() for p in (a, b))
    diff = [ln for ln in difflib.unified_diff(ra, rb, lineterm="", n=0)
            if ln[:1] in "+-" and ln[:3] not in ("+++", "---")]
    print(f"report.md: {len(diff) // 2} changed lines (wall-time columns, the total time)")
    for ln in bad:
        print("DIFFERS", ln)
    print("same numbers" if not bad else f"{len(bad)} differences")
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
