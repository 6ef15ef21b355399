"""Verdicts a control engineer can trust: exit codes, units, references, bounded errors.

Purpose-built plants through the public API (``ne.run`` with a plant, a cloud model and a
controller of our own): no false ``ok``, no false ``diverged``, and every verdict's reason
names its cause.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import neuroedge as ne
from neuroedge.cli.main import main
from neuroedge.errors import NeuroedgeError
from neuroedge.sim import verdict as vd

DOCS = Path(__file__).parents[1] / "docs"


# -- the exit codes --------------------------------------------------------------------------

def test_the_docs_page_is_generated_from_the_code():
    assert (DOCS / "verdicts.md").read_text() == vd.verdicts_markdown(), (
        "regenerate docs/verdicts.md (neuroedge.sim.verdict.verdicts_markdown)")


def test_the_page_s_table_holds_every_code_of_the_code():
    text = (DOCS / "verdicts.md").read_text()
    for v, code in vd.EXIT_CODES.items():
        assert f"| {code} | {v} |" in text
    codes = [*vd.EXIT_CODES.values(), vd.EXIT_BAD_INPUT, vd.EXIT_INTERRUPTED]
    assert len(set(codes)) == len(codes)  # distinct
    assert set(vd.EXIT_CODES) == set(vd.SEVERITY)


@pytest.mark.parametrize("verdicts, fail_on, code", [
    (["ok"], "", 0),
    (["degraded", "not-ready", "ok"], "", 0),
    (["degraded"], "degraded", 6),
    (["not-ready", "degraded"], "not-ready", 5),
    (["not-ready", "degraded"], "degraded,not-ready", 5),  # the most severe first
    (["ok", "keepout-entered", "degraded"], "", 4),
    (["keepout-entered", "diverged"], "", 3),
    (["error", "ok"], "", 0),  # a run that raised is not a verdict
])
def test_the_exit_code_is_that_of_the_worst_failing_verdict(verdicts, fail_on, code):
    assert vd.exit_code(verdicts, vd.parse_fail_on(fail_on)) == code


def test_a_bad_fail_on_is_one_line_error_before_anything_runs(tmp_path, capsys):
    with pytest.raises(NeuroedgeError, match="--fail-on takes degraded, not-ready"):
        vd.parse_fail_on("degraded,diverged")
    rc = main(["run", "linear", "--fail-on", "bogus", "--no-figures", "--out",
               str(tmp_path / "x")])
    assert rc == 2 and not (tmp_path / "x").exists()
    assert "--fail-on takes" in capsys.readouterr().err


def test_a_run_into_the_keepout_zone_exits_4_after_writing(tmp_path):
    """The moving obstacle with the link out from 20 s to 40 s and the edge shield off: the
    plant enters the sphere (it exited 0)."""
    out = tmp_path / "k"
    rc = main(["run", "rendezvous-moving", "--set", "link.outages=[[20,40]]", "--set",
               "simulation.duration=60", "--set", "shield.enabled=false", "--no-figures",
               "--out", str(out)])
    s = json.loads((out / "summary.json").read_text())
    assert s["verdict"] == "keepout-entered" and rc == vd.EXIT_KEEPOUT == 4
    assert s["min_obstacle_clearance_plant"] < 0
    assert s["verdict_reasons"][0].startswith("keepout-entered")


def test_degraded_exits_0_unless_asked(tmp_path):
    args = ["run", "linear", "--set", "simulation.duration=2", "--no-figures"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["verdict"] == "degraded"
    assert main([*args, "--out", str(tmp_path / "b"), "--fail-on", "degraded"]) == 6


# -- purpose-built plants --------------------------------------------------------------------

def _lqr_policy(A, B, Q, R):
    from neuroedge.control.lqr import lqr

    K = lqr(np.asarray(A, float), np.asarray(B, float), np.asarray(Q, float),
            np.asarray(R, float))
    return K, (lambda x, t: -K @ x)


class Live:
    """A plant of the Python protocol that cannot be copied (a live resource: a Gym
    environment, a device): the verdict has no reference on it but the cloud's model's."""

    def __init__(self, A, B, dt, x0):
        self._p = ne.LTIPlant(A, B, dt, x0)
        self.n_states, self.n_inputs, self.dt = self._p.n_states, self._p.n_inputs, dt

    @property
    def state(self):
        return self._p.state

    def reset(self, x0=None):
        return self._p.reset(x0)

    def step(self, u):
        return self._p.step(u)

    def __deepcopy__(self, memo):
        raise TypeError("a live resource cannot be copied")


def test_mixed_units_give_the_same_verdict_and_no_false_diverged():
    """A magnetic-levitation-like plant (x = gap in m, velocity; unstable at 10 /s): x0 = 1 cm,
    the velocity in m/s, and the same physics with the velocity in units of 0.1 m/s (x' = T x,
    A' = T A T^-1, B' = T B, the same policy). The raw-norm band 10 |x0| = 0.1 stopped both at
    0.01 s as diverged (the first step moves the velocity 0.11 m/s off the cloud's path, while
    the gap is 1 cm); judged per state, both are the same verdict, ok, each state's verdict
    scale in its own units."""
    A1, B1 = np.array([[0.0, 1.0], [100.0, 0.0]]), np.array([[0.0], [10.0]])
    K1, _ = _lqr_policy(A1, B1, np.diag([1e4, 1.0]), [[1.0]])
    got = []
    for unit in (1.0, 0.1):
        T = np.diag([1.0, 1.0 / unit])
        Ti = np.linalg.inv(T)
        K = K1 @ Ti
        res = ne.run("auto", plant=ne.LTIPlant(T @ A1 @ Ti, T @ B1, 0.01, T @ [0.01, 0.0]),
                     controller=lambda x, t, K=K: -K @ x,
                     overrides={"simulation.duration": 4.0, "link.schedule": "handover:2"})
        got.append(res.summary)
    a, b = got
    assert a["verdict"] == b["verdict"] == "ok", (a["verdict_reasons"], b["verdict_reasons"])
    assert a["ended_at_s"] == b["ended_at_s"] == 4.0
    np.testing.assert_allclose(np.array(b["verdict_scale"]) / a["verdict_scale"], [1.0, 10.0],
                               rtol=1e-9)
    # the two runs are not bit for bit the same (rounding), the verdict's measure is alike
    da, db = a["state_deviation_scaled_judged"], b["state_deviation_scaled_judged"]
    assert max(da, db) < 0.05 and 0.5 < da / db < 2.0


@pytest.mark.parametrize("factor", [1.25, 0.75])
def test_model_mismatch_is_judged_against_the_cloud_s_policy_on_the_plant(factor):
    """A stable 3-state plant whose dynamics are 25 % faster or slower than the cloud's model:
    the cloud's own policy on the true plant leaves the model's path by 12-15 % of |x0| (it
    would fail a 5 % rule judged on the model). The edge is judged against that policy on the
    plant, stays within the target and is ok (no false degraded)."""
    A = np.array([[-0.5, 1.0, 0.0], [-1.0, -0.4, 0.5], [0.0, 0.3, -0.8]])
    B = np.array([[0.0], [1.0], [0.5]])
    _, policy = _lqr_policy(A, B, np.eye(3), [[1.0]])
    x0 = [1.0, -0.5, 0.8]
    s = ne.run("auto", plant=ne.LTIPlant(A * factor, B, 0.01, x0),
               cloud_model=ne.LTIPlant(A, B, 0.01, x0), controller=policy,
               overrides={"simulation.duration": 12.0, "link.schedule": "handover:6"}).summary
    assert s["verdict_reference"] == "the cloud's policy on the plant"
    assert s["cloud_on_plant_deviation_rel_max_from_model"] > 0.1  # the model's own error
    assert s["verdict"] == "ok", s["verdict_reasons"]
    # the edge did control the plant: no edge would have been far off
    assert s["no_edge_deviation_scaled_rms"] > 10 * s["edge_deviation_scaled_rms"]


def test_a_plant_the_cloud_s_gain_cannot_hold_diverges_and_says_so():
    """The other way: the true plant is unstable under the cloud's gain (designed on a stable
    model): the cloud's own policy on it runs away too, and so does the edge: diverged, the
    reason names the band and the step that crossed it."""
    A = np.array([[0.0, 1.0], [-2.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    _, policy = _lqr_policy(A, B, np.eye(2), [[10.0]])
    s = ne.run("auto", plant=ne.LTIPlant([[0.0, 1.0], [6.0, 0.5]], B, 0.01, [1.0, 0.0]),
               cloud_model=ne.LTIPlant(A, B, 0.01, [1.0, 0.0]), controller=policy,
               overrides={"simulation.duration": 10.0, "link.schedule": "handover:5"}).summary
    assert s["verdict"] == "diverged" and s["ended_at_s"] < 10.0
    assert s["verdict_reasons"][0].startswith("diverged:")
    assert "x the verdict scale from the cloud's path" in s["verdict_reasons"][1]


@pytest.mark.parametrize("live", [False, True])
def test_an_edge_with_no_output_after_the_cut_is_not_ok(live):
    """Decoders of ~1e-15: the edge outputs nothing, on a slow plant that barely moves without
    it (its path stays within the deviation target, so the path cannot tell). After the cut
    it is named: "negligible output", with the ratio to the cloud's u, also on a plant that
    cannot be copied (no reference on it: the rule on the path cannot apply)."""
    A = [[-0.05, 0.0], [0.0, -0.02]]
    B = [[0.02], [0.01]]
    x0 = [1.0, 1.0]
    plant = Live(A, B, 0.01, x0) if live else ne.LTIPlant(A, B, 0.01, x0)
    s = ne.run("linear", plant=plant, cloud_model=ne.LTIPlant(A, B, 0.01, x0) if live else None,
               overrides={"simulation.duration": 4.0, "link.schedule": "teach:1",
                          "network.decoder_var": 1e-30, "safety.monitor": False}).summary
    assert s["state_deviation_scaled_judged"] < 0.05  # on the path: the path cannot tell
    assert s["edge_output_rel_cloud_alone"] < vd.NEGLIGIBLE_OUTPUT
    assert s["verdict"] == "degraded"
    assert any(r.startswith("negligible output: from t = 1 s on") for r in s["verdict_reasons"])
    assert s["verdict_reference"] == "the cloud's closed loop on its model"


def test_bounded_control_errors_against_the_dataset():
    """``control_error_rms`` is the rms of ||u - u_hat|| in the units of u, and
    ``control_error_rel_umax`` that over the cloud's largest |u| (computed here from the
    dataset); after the handover the normalised error divides by a u that has decayed."""
    res = ne.run("auto")
    s, ds = res.summary, res.dataset
    e = ds.u.values - ds.u_hat.values
    rms = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
    assert s["control_error_rms"] == pytest.approx(rms, rel=1e-9)
    assert s["control_error_rel_umax"] == pytest.approx(rms / np.max(np.abs(ds.u.values)),
                                                        rel=1e-9)
    h = int(round(s["handover_at_s"] / s["dt"]))
    e2 = e[h:]
    assert s["control_error_rms_alone"] == pytest.approx(
        float(np.sqrt(np.mean(np.sum(e2**2, axis=1)))), rel=1e-9)
    assert s["control_error_rel_umax_alone"] <= s["normalized_control_error_after_cut"]


# -- up-front checks -------------------------------------------------------------------------

def test_a_lambda_controller_too_fast_for_dt_is_refused_in_one_line():
    """A DC motor with tau = 10 ms at dt = 10 ms, its continuous-time LQR as a lambda (the
    README's form): the sampled loop is unstable (the cloud's own path grows to overflow; the
    check ran only for the TOML LQR). A fast unstable plant (+100 /s) with a gain too weak
    for dt: the same one-line error, before anything runs."""
    tau = 0.01
    A, B = np.array([[0.0, 1.0], [0.0, -1 / tau]]), np.array([[0.0], [1 / tau]])
    _, policy = _lqr_policy(A, B, np.diag([1e4, 1.0]), [[1e-4]])
    with pytest.raises(NeuroedgeError, match=r"does not stabilise its model at simulation.dt "
                       r"= 0.01: the sampled loop Ad - Bd K has spectral radius 99"):
        ne.run("auto", plant=ne.LTIPlant(A, B, 0.01, [1.0, 0.0]), controller=policy)
    _, weak = _lqr_policy([[100.0]], [[1.0]], [[1.0]], [[1e-4]])
    with pytest.raises(NeuroedgeError, match=r"spectral radius 1.43 >= 1"):
        ne.run("linear", plant=ne.LTIPlant([[100.0]], [[1.0]], 0.01, [1.0]), controller=weak)
    # the same policy at a step it can hold runs
    _, fine = _lqr_policy([[100.0]], [[1.0]], [[1.0]], [[1.0]])
    s = ne.run("linear", plant=ne.LTIPlant([[100.0]], [[1.0]], 0.01, [1.0]), controller=fine,
               overrides={"simulation.duration": 0.2, "link.schedule": "always"}).summary
    assert s["verdict"] in vd.VERDICTS


def test_a_slow_plant_and_a_huge_rehearsal_are_warned_before_the_run_starts():
    """A thermal plant (time constants 1 h and 4 h) for 10 s: the run is 7e-4 of its slowest
    closed-loop mode, and the cloud's rehearsal would be 8e7 control steps; both are said, with
    the cost, before anything is built (the run is stopped at the second warning here)."""
    from neuroedge.sim.runner import ConfigWarning

    A = np.array([[-1 / 3600 - 1 / 14400, 1 / 14400], [1 / 14400, -1 / 14400]])
    B = np.array([[1 / 3600], [0.0]])
    _, policy = _lqr_policy(A, B, np.eye(2), [[1.0]])

    class Started(Exception):
        pass

    said = []

    def show(message, category, *args, **kwargs):  # stop the run at its second warning
        if category is ConfigWarning:
            said.append(str(message))
        if len(said) == 2:
            raise Started

    with warnings.catch_warnings(), pytest.raises(Started):
        warnings.simplefilter("always")
        warnings.showwarning = show
        ne.run("auto", plant=ne.LTIPlant(A, B, 0.01, [1.0, 0.5]), controller=policy,
               overrides={"simulation.duration": 10.0, "link.schedule": "handover:5"})
    assert any("slowest time constant" in m and "hardly moves" in m for m in said), said
    assert any(m.startswith("the rehearsal is ") and "x as long as the run" in m
               for m in said), said
