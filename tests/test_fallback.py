"""The linear fallback (``safety.safe_mode = "linear"``): its gain sent at set-up, its
interventions, the hand-back to the network and its compute, on a kicked inverted pendulum of
our own (``kicked_pendulum.py``)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from kicked_pendulum import A, B, recovered, run_kicked

import neuroedge as ne
from neuroedge.config.scenario import load_scenario
from neuroedge.config.specs import SafetyParams
from neuroedge.errors import NeuroedgeError
from neuroedge.sim.assembly import assemble
from neuroedge.sim.link_setup import decode_config, encode_config


@pytest.fixture(scope="module")
def kicked():
    """Seed 0 under the defaults (the linear fallback, the default monitor)."""
    return run_kicked(0)


def test_linear_is_the_default_safe_mode():
    assert SafetyParams().safe_mode == "linear"


def test_config_carries_the_fallback_gain():
    cfg = assemble(load_scenario("auto")).network_config
    p0 = encode_config(cfg, 2)
    K = np.array([[1.5, -2.25]])
    p = encode_config(cfg, 2, K)
    assert len(p) == len(p0) + 2
    d = decode_config(p, 2, 1)
    assert np.array_equal(d["fallback"]["gain"], K)
    assert d["network"] == cfg["network"]
    with pytest.raises(NeuroedgeError, match="fallback gain"):
        decode_config(p0, 2, 1)  # no gain where one is expected
    with pytest.raises(NeuroedgeError, match="beyond the layout"):
        decode_config(p, 2)  # a gain where none is expected
    with pytest.raises(NeuroedgeError, match="fallback gain"):
        encode_config(cfg, 2, [[np.nan, 1.0]])


def test_the_gain_is_the_clouds_lqr_gain(kicked):
    """Independent reference: the continuous LQR gain (Q = I, R = 1) from SciPy's Riccati
    solver, which the cloud's LQR policy of the ``auto`` scenario is."""
    P = scipy.linalg.solve_continuous_are(np.array(A), np.array(B), np.eye(2), np.eye(1))
    K = np.array(B).T @ P
    np.testing.assert_allclose(kicked.summary["fallback_gain"], K, rtol=1e-6)


def test_kicked_pendulum_recovers_under_the_fallback_and_gets_control_back(kicked):
    s, rec = kicked.summary, kicked.records
    assert recovered(kicked), s["verdict_reasons"]
    ev = s["monitor_events"]
    assert ev and ev[0]["action"] == "safe-mode:linear" and 5.0 <= ev[0]["t"] < 5.5
    assert s["fallback_entries"] >= 1 and s["fallback_returns"] == s["fallback_entries"]
    # the fallback drove the plant with u = -K x at its steps, the network everywhere else
    K = np.asarray(s["fallback_gain"])
    under = np.zeros(rec.n_run, dtype=bool)
    for a, b in rec.fallback:
        under[a:b] = True
    assert under.sum() == s["fallback_steps"] > 0
    np.testing.assert_allclose(rec.u_applied[under], -(rec.x[:-1][under] @ K.T), rtol=1e-12)
    back = np.flatnonzero(~under & (np.arange(rec.n_run) >= rec.fallback[0][0]))
    assert back.size > 500  # the network drove the rest of the run...
    assert np.abs(rec.u_applied[back[:50]]).max() > 0  # ... with its own output
    assert ev[0]["fallback_until_s"] == pytest.approx(back[0] * 0.01)
    # the verdict names the fallback; the state followed the cloud's policy on the plant
    assert s["verdict"] == "degraded"
    assert any("linear fallback" in r for r in s["verdict_reasons"])
    assert s["state_deviation_scaled_judged"] <= kicked.scenario.safety.max_deviation_rel


def test_the_fallback_compute_is_counted_as_fp32(kicked):
    s = kicked.summary
    e = kicked.scenario.energy
    assert s["fallback_macs"] == s["fallback_steps"] * 1 * 2  # m nx MACs a step
    assert s["fallback_energy_pJ"] == pytest.approx(s["fallback_steps"] * 2 * e.fp32_mac)


@pytest.mark.parametrize("mode", ["zero", "hold"])
def test_zero_and_hold_lose_the_kicked_pendulum(mode):
    """The other safe modes stay options, and they lose this plant (so the recovery above is
    the fallback's doing, not the plant's)."""
    res = run_kicked(0, duration=8.0, safety__safe_mode=mode)
    assert res.summary["verdict"] == "diverged" and not recovered(res)
    assert "fallback_steps" not in res.summary


def test_the_kicked_pendulum_recovers_in_further_seeds():
    for seed in (1, 2):
        assert recovered(run_kicked(seed)), seed


def test_a_hand_configured_edge_gets_the_same_gain_without_config():
    """``network.config = "manual"`` (no CONFIG message): the edge is given the gain at
    set-up. A monitor made hair-trigger raises an event right after the cut; the fallback
    drives with the workbench's LQR gain (SciPy reference) and hands control back."""
    res = ne.run("linear-autonomy", overrides={"safety.growth_factor": 1.0001,
                                               "safety.growth_floor": 1e-9})
    s, rec = res.summary, res.records
    wa, wb = np.array([[0.0, 1.0], [-2.0, 0.0]]), np.array([[0.0], [1.0]])
    P = scipy.linalg.solve_continuous_are(wa, wb, np.eye(2), np.eye(1))
    K = wb.T @ P
    np.testing.assert_allclose(s["fallback_gain"], K, rtol=1e-6)
    assert s["fallback_entries"] >= 1 and s["fallback_returns"] >= 1
    a, b = rec.fallback[0]
    np.testing.assert_allclose(rec.u_applied[a:b], -(rec.x[a:b] @ K.T), rtol=1e-12)


def test_the_zoo_cartpole_is_held_by_the_fallback_where_zero_loses_it():
    """The zoo's cart-pole, ``handover:8`` of 20 s, seed 1: the monitor fires after the cut;
    ``zero`` lets the pole fall, the fallback keeps it up and hands control back."""
    from neuroedge.studies.zoo import run_plant

    ov = {"simulation.duration": 20.0, "link.schedule": "handover:8"}
    lin = run_plant("cartpole", 1, ov)
    zero = run_plant("cartpole", 1, dict(ov, **{"safety.safe_mode": "zero"}))
    assert zero["verdict"] == "diverged"
    assert lin["verdict"] != "diverged"
    assert any("linear fallback" in r for r in lin["verdict_reasons"])
