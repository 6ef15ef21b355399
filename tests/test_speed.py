"""The speed section's measurements (:mod:`neuroedge.studies.speed`): what they time is the
same computation as the references they are compared with, and the section is whole."""

from __future__ import annotations

import math

import numpy as np

from neuroedge.snn.reference import reference_steps
from neuroedge.studies import speed


def test_the_timed_network_is_the_dense_numpy_reference_spike_for_spike():
    """cpu_per_step times the compiled kernel; with the NumPy stepper it times the dense
    reference on the same inputs: both must compute the same network (same spikes)."""
    scn, plant, U = speed.teacher_path(0.5)
    case = speed.CASES["state basis, substep (10)"]
    t_k, spikes_k = speed.cpu_per_step(scn, plant, U, 12, case, len(U), 1)
    t_n, spikes_n = speed.cpu_per_step(scn, plant, U, 12, case, len(U), 1, reference_steps)
    assert spikes_k > 0 and spikes_k == spikes_n
    assert t_k > 0 and t_n > 0


def test_growth_rows_and_slopes():
    g = speed.growth([8, 16, 32], ops=4e3, seconds=1.0, repeats=1)
    assert set(g["N"]) == set(speed.CASES) == set(g["slopes"])
    for label, rows in g["N"].items():
        assert [r["N"] for r in rows] == [8, 16, 32]
        assert all(r["s_per_step"] > 0 and r["steps"] >= 100 for r in rows)
        assert math.isfinite(g["slopes"][label])


def test_front_page_section_of_speed(tmp_path):
    sec = speed.speed_section(tmp_path, quick=True)
    assert not sec.failed and sec.title == "Speed"
    (fig,) = sec.figures.values()
    assert fig.exists() and fig.stat().st_size > 10_000
    by_what = {r["what"]: r["value"] for r in sec.rows}
    kernel_row = next(v for k, v in by_what.items() if "against the NumPy reference" in k)
    a, b = (int(s) for s in kernel_row.split("(")[1].split(" spikes")[0].split(" and "))
    assert a == b > 0  # the kernel and the reference it is timed against spike alike
    split = next(v for k, v in by_what.items() if "live loop's network" in k)
    assert "36000 steps" in split and np.isfinite(float(split.split(" s CPU")[0]))
