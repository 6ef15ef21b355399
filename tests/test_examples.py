"""The examples are executed, as a user would run them."""

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_own_plant_example_runs(tmp_path):
    spec = importlib.util.spec_from_file_location("own_plant", EXAMPLES / "own_plant.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.main(tmp_path / "pendulum")
    assert (tmp_path / "pendulum" / "summary.json").is_file()
    s = res.summary
    # a nonlinear plant stepped from Python: the edge stays near the cloud's linear model
    assert s["steps"] == 1000 and s["spikes"] > 0
    assert s["state_deviation_max_after_cut"] < 0.5
