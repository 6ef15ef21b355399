"""Every built-in scenario at seed 0 gives the summary recorded in tests/data (to rounding).

The file was written before the package was restructured (issue 12) by
``tests/data/make_summaries.py``; a refactor must not change a number. A deliberate change of
what a run computes regenerates the file and says why in its commit.
"""

import json
import math
from pathlib import Path

import pytest

import neuroedge as ne

GOLDEN = json.loads((Path(__file__).parent / "data" / "summaries_seed0.json").read_text())
#: keys that measure time or machine speed, not what the run computed
TIMING = {"wall_s", "wall_s_total", "rehearsal_wall_s", "qp_mean_solve_time_s", "shield_wall_s"}


def _same(a, b) -> bool:
    if isinstance(a, int | float) and isinstance(b, int | float) and not isinstance(a, bool):
        if isinstance(a, float) and math.isnan(a):
            return isinstance(b, float) and math.isnan(b)
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    if isinstance(a, dict) and isinstance(b, dict):  # nested records (readiness): key by key
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_summary_unchanged(name):
    assert name in ne.builtin_names()
    got = json.loads(json.dumps(ne.run(name).summary, default=float))
    want = GOLDEN[name]
    missing = sorted(set(want) - set(got))
    assert not missing, f"{name}: keys gone from the summary: {missing}"
    changed = {k: (want[k], got[k]) for k in want
               if k not in TIMING and not _same(want[k], got[k])}
    assert not changed, f"{name}: changed (golden, now): {changed}"
