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


def test_the_last_bench_rows_say_what_and_when(tmp_path):
    """The front page's peers rows come from make bench's JSON files, each with when and at
    which commit it was measured; none without the files (an installed package)."""
    import json

    from neuroedge.studies.speed import last_bench, provenance

    assert last_bench(tmp_path) == []
    from neuroedge.studies.speed import bench_rows

    (none,) = bench_rows(tmp_path)  # the front page says why the rows are missing
    assert none["value"].startswith(f"not shown: no results in {tmp_path}")
    p = provenance()
    assert set(p) >= {"measured_utc", "commit", "neuroedge_version", "cpus"}
    ratios = {"wall_nengo_over_ours": 48.0, "spikes_nengo_over_ours": 230.0,
              "error_ours_over_nengo": 0.82}
    (tmp_path / "bench_peers.json").write_text(json.dumps({
        "ratios": {"neuroedge_state_substep": ratios},
        "steps_per_s_ratios": {"neuroedge_state_substep": {"brian2_cython_closed": 211.2},
                               "neuroedge_open_substep_over_brian2_cpp_standalone": 11.6},
        "provenance": {**p, "measured_utc": "2026-12-21T16:40:00+00:00", "commit": "abc1234"}}))
    (tmp_path / "bench_rehearsal.json").write_text(json.dumps(
        {"total_cpu_s": 0.35, "target_cpu_s": 0.3, "target_met": False}))
    (tmp_path / "bench_integrators.json").write_text(json.dumps({"rendezvous-autonomy": {
        "substep, h = 1 ms": {"cpu_live_network_s": 0.038}, "event": {"cpu_live_network_s": 0.04},
        "bound_any_integrator_x": 2.15}}))
    rows = last_bench(tmp_path)
    values = [r["value"] for r in rows]
    assert values[0] == "48.0x less wall, 230x fewer spikes, error ours / Nengo's 0.82"
    assert values[1:3] == ["211x the steps per second", "11.6x the steps per second"]
    assert values[3] == ("0.95x as fast (network CPU; not met); no integrator could reach "
                         "more than 2.15x "
                         "(an autonomous step at the cost of one sub-step, taught steps free)")
    assert values[4] == "0.350 s CPU (not met)"
    assert [r["measured"] for r in rows] == ["2026-12-21T16:40:00+00:00, abc1234"] * 3 + [
        "not recorded"] * 2
