"""The examples gallery (``examples/``) is executed, as a user would run it, and each script's
claim is checked."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_gallery_is_tested():
    tested = {"own_plant", "workbench", "gym_plant", "sweep_n", "read_result"}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested
    for p in EXAMPLES.glob("*.py"):  # each says what it shows and how to run it
        assert f"python examples/{p.name}" in p.read_text(), p.name


def test_own_plant_example_runs(tmp_path):
    mod = load("own_plant")
    res = mod.main(tmp_path / "pendulum")
    assert (tmp_path / "pendulum" / "summary.json").is_file()
    s = res.summary
    # a nonlinear plant stepped from Python: the edge stays near the cloud's linear model
    assert s["steps"] == 1000 and s["spikes"] > 0
    assert s["verdict"] == "ok" and s["ready_at_s"] is not None
    assert s["state_deviation_max_after_cut"] < 0.5


def test_own_plant_reset_starts_where_it_is_told():
    p = load("own_plant").Pendulum()
    np.testing.assert_array_equal(p.state, [0.5, 0.0])
    p.step([0.0])
    np.testing.assert_array_equal(p.reset([0.1, -0.2]), [0.1, -0.2])
    np.testing.assert_array_equal(p.state, [0.1, -0.2])
    p.step([1.0])
    np.testing.assert_array_equal(p.reset(), [0.5, 0.0])  # no x0: its own initial state
    assert p.reset() is p.state


def test_workbench_example_runs():
    rows = load("workbench").main()
    always, paper, cut = rows.values()
    # the teacher at every step tracks; the paper's schedule does not carry the network
    assert always["normalized_control_error"] < 0.01 < paper["normalized_control_error"]
    assert always["verdict"] == "ok" and paper["verdict"] == "degraded"
    # the state network keeps the plant near the cloud's path after the cut
    assert cut["normalized_control_error_after_cut"] < 0.2 and cut["verdict"] == "ok"


def test_gym_example_runs():
    pytest.importorskip("gymnasium")
    s = load("gym_plant").main()
    assert s["verdict"] == "ok" and s["state_deviation_rel_max_after_handover"] <= 0.05


def test_sweep_example_runs(tmp_path):
    ds = load("sweep_n").main(tmp_path / "sweep")
    assert ds.sizes == {"N": 4, "seed": 2}
    assert (tmp_path / "sweep" / "sweep.nc").is_file()
    assert np.isfinite(ds["normalized_control_error"].values).all()


def test_read_result_example_recomputes_the_summary(tmp_path):
    ours, summary = load("read_result").main(tmp_path / "run")
    assert ours == pytest.approx(summary["normalized_control_error"], rel=1e-9)
