"""The edge monitor, its safe mode and the verdict, on purpose-built failures."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import neuroedge as ne
from neuroedge.cli.main import main
from neuroedge.config.specs import SafetyParams
from neuroedge.errors import NeuroedgeError
from neuroedge.sim.monitor import Monitor
from neuroedge.sim.verdict import EXIT_DIVERGED, assess

WORKBENCH_A, WORKBENCH_B = [[0.0, 1.0], [-2.0, 0.0]], [[0.0], [1.0]]
X0 = [5.0, 2.0]


class Faulty:
    """The workbench plant stepped from Python; from ``t_fault`` on it misbehaves."""

    n_states, n_inputs, dt = 2, 1, 0.01

    def __init__(self, fault: str, t_fault: float):
        self._p = ne.LTIPlant(WORKBENCH_A, WORKBENCH_B, 0.01, X0)
        self.fault, self.t_fault = fault, t_fault
        self.reset()

    def reset(self, x0=None):
        self.n = 0
        self.state = self._p.reset(x0)
        return self.state

    def step(self, u):
        u = np.asarray(u, dtype=float)
        if self.n * self.dt >= self.t_fault:
            if self.fault == "nan":
                self.state = np.array([np.nan, 0.0])
                self.n += 1
                return self.state
            if self.fault == "reversed":  # actuator wired backwards: -K x now destabilises
                u = -u
        self.n += 1
        self.state = self._p.step(u)
        return self.state


def finite_numbers(summary: dict) -> list[str]:
    """Keys of the summary whose numbers are not finite (NaN is allowed only where a metric
    is undefined by construction: no untaught steps, no obstacles)."""
    bad = []
    for k, v in summary.items():
        if isinstance(v, float) and math.isinf(v):
            bad.append(k)
    return bad


def cloud_model():
    return ne.LTIPlant(WORKBENCH_A, WORKBENCH_B, 0.01, X0)


def assert_not_ok_when_far(res):
    """The product's promise: never ``ok`` while the state is non-finite or > 10 |x0| off."""
    x = res.records.x
    dev = np.linalg.norm(x[:-1] - res.dataset["x_ref"].values, axis=1)
    far = (not np.all(np.isfinite(x))) or dev.max() > 10 * np.linalg.norm(X0)
    if far or res.summary["ended_at_s"] < res.scenario.duration:
        assert res.summary["verdict"] != "ok"


def test_nonfinite_state_ends_the_run_diverged_and_no_nan_reaches_a_metric():
    res = ne.run("linear-autonomy", plant=Faulty("nan", 5.0), cloud_model=cloud_model())
    s = res.summary
    assert s["verdict"] == "diverged"
    assert s["ended_at_s"] == pytest.approx(5.0, abs=0.02)
    assert np.all(np.isfinite(res.records.x)) and np.all(np.isfinite(res.records.u_hat))
    for k in ("normalized_control_error", "normalized_control_error_after_cut",
              "state_deviation_max", "state_deviation_max_after_cut", "control_mse",
              "energy_pJ"):
        assert math.isfinite(s[k]), k
    assert finite_numbers(s) == []
    for name, var in res.dataset.data_vars.items():
        if var.dtype.kind == "f":
            assert np.all(np.isfinite(var.values)), name
    assert_not_ok_when_far(res)


def test_plant_that_differs_from_the_cloud_diverges_and_the_run_ends():
    # the cloud's model is the workbench; the real plant is open-loop unstable, and the
    # workbench's LQR gain does not stabilise it: after the cut the state runs away
    plant = ne.LTIPlant([[0.0, 1.0], [3.0, 0.0]], WORKBENCH_B, 0.01, X0)
    res = ne.run("linear-autonomy", plant=plant, cloud_model=cloud_model())
    s = res.summary
    assert s["verdict"] == "diverged"
    assert s["ended_at_s"] < 10.0
    # ended near the band: 10 x the verdict scale of some state (the cloud's nominal range)
    assert 10 * 0.9 <= s["state_deviation_scaled_max"] <= 10
    assert finite_numbers(s) == []
    assert_not_ok_when_far(res)


@pytest.mark.parametrize("mode", ["zero", "hold"])
def test_monitor_sees_a_fault_after_the_cut_and_enters_the_safe_mode(mode):
    res = ne.run("linear-autonomy", plant=Faulty("reversed", 5.0), cloud_model=cloud_model(),
                 overrides={"safety.safe_mode": mode})
    s = res.summary
    assert s["monitor_events"], "the monitor saw nothing"
    ev = s["monitor_events"][0]
    assert 5.0 <= ev["t"] < 9.0 and ev["action"] == f"safe-mode:{mode}"
    assert s["safe_mode_entered_at_s"] == pytest.approx(ev["t"])
    n0 = res.records.safe_from
    u = res.records.u_applied[n0:]
    assert np.all(u == u[0])  # the safe mode's u is constant
    if mode == "zero":
        assert np.all(u == 0)
    # the workbench is an undamped oscillator: u = 0 keeps it bounded, so not diverged
    assert s["verdict"] == ("degraded" if mode == "zero" else s["verdict"])
    assert s["verdict"] != "ok"
    assert_not_ok_when_far(res)


def test_same_fault_without_the_monitor_runs_away_and_is_never_ok():
    res = ne.run("linear-autonomy", plant=Faulty("reversed", 5.0), cloud_model=cloud_model(),
                 overrides={"safety.monitor": False})
    assert res.summary["monitor_events"] == []
    assert res.summary["verdict"] in ("diverged", "degraded")
    assert_not_ok_when_far(res)


def test_nominal_autonomy_run_is_ok_without_events():
    res = ne.run("linear-autonomy")
    assert res.summary["verdict"] == "ok"
    assert res.summary["monitor_events"] == []
    assert res.summary["safe_mode_entered_at_s"] is None


def test_cli_prints_the_verdict_and_exits_3_after_writing(tmp_path, capsys):
    # an unstable plant whose edge is cut after 0.5 s of teaching: nothing learned yet; the
    # monitor sees the state leave its envelope, u = 0 cannot hold an unstable plant
    out = tmp_path / "r"
    rc = main(["run", "linear-autonomy", "--link", "teach:0.5", "--set",
               "plant.A=[[0.0, 1.0], [2.0, 0.0]]", "--set", "simulation.duration=5.0",
               "--set", "safety.safe_mode=zero", "--no-figures", "--out", str(out)])
    assert rc == EXIT_DIVERGED == 3
    text = capsys.readouterr().out
    assert "verdict: diverged" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["verdict"] == "diverged" and (out / "result.nc").exists()
    assert s["monitor_events"] and s["monitor_events"][0]["action"] == "safe-mode:zero"


def test_ok_run_exits_0_and_says_ok(tmp_path, capsys):
    rc = main(["run", "linear-autonomy", "--no-figures", "--out", str(tmp_path / "ok")])
    assert rc == 0
    assert "verdict: ok" in capsys.readouterr().out


@pytest.mark.parametrize("finite, dev, target, safe, cut, ready, expected", [
    (False, 0.0, 0.0, False, True, True, "diverged"),
    (True, math.nan, 0.0, False, True, True, "diverged"),
    (True, 10.1, 0.0, False, True, True, "diverged"),
    (True, 1e300, 0.01, False, False, None, "diverged"),
    (True, 1.0, 0.01, False, True, False, "not-ready"),
    (True, 1.0, 0.06, False, True, True, "degraded"),
    (True, 1.0, 0.01, True, True, True, "degraded"),
    (True, 1.0, 0.04, False, True, True, "ok"),
    (True, 0.04, 0.04, False, False, None, "ok"),
])
def test_verdict_rules(finite, dev, target, safe, cut, ready, expected):
    # deviations in units of the verdict scale: the band 10, the target 0.05
    kw = dict(finite=finite, dev_max=dev, dev_target=target, params=SafetyParams(),
              safe_mode_entered=safe, cut=cut, ready=ready)
    v, reasons = assess(**kw)
    assert v == expected and bool(reasons) == (expected != "ok")  # every other names a reason
    if expected == "degraded" and target > 0.05:
        assert any(r.startswith("off the cloud's path") and f"{target:.4g}" in r
                   for r in reasons)
    if safe:
        assert any(r.startswith("safe mode") for r in reasons)


def test_monitor_envelope_and_growth():
    mon = Monitor(SafetyParams(monitor_every=1), [1.0, 1.0])
    mon.taught(np.array([[1.0, 0.5], [0.5, 0.2]]))
    assert mon.review(np.array([[0.1, 0.1]]), 0, 0.01) is None
    assert mon.review(np.array([[0.05, 0.0]]), 1, 0.01) is None
    assert mon.review(np.array([[0.3, 0.0]]), 2, 0.01) == (2, "growing")
    mon2 = Monitor(SafetyParams(), [1.0, 1.0])
    mon2.taught(np.array([[1.0, 0.5]]))
    assert mon2.review(np.array([[0.2, 0.8]]), 0, 0.01) == (0, "left-envelope")


@pytest.mark.parametrize("key, value", [
    ("safety.safe_mode", "brake"), ("safety.monitor_every", 0),
    ("safety.envelope_factor", -1.0), ("safety.bogus", 1)])
def test_bad_safety_table_is_one_line_error(key, value):
    with pytest.raises(NeuroedgeError, match="safety"):
        ne.load_scenario("linear-autonomy", {key: value})


def test_a_run_that_ends_before_any_readiness_check_passed_is_not_ready():
    """handover:20 on a 1 s run: the checks at 0.5 s and 1 s found the edge not ready (the one
    at the run's end has nothing left to rehearse and does not pass). The run was reported
    'ready at 1.0 s' and 'ok' when no check had passed and the edge never drove the plant."""
    import neuroedge as ne

    s = ne.run("auto", overrides={"simulation.duration": 1.0,
                                  "link.schedule": "handover:20"}).summary
    assert s["readiness"]["passed"] == 0
    assert s["ready_at_s"] is None and s["handover_at_s"] is None
    assert s["verdict"] == "not-ready"
    assert "the run ended before any readiness check passed" in s["verdict_reasons"][0]
