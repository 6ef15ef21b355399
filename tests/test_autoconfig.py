"""Configuration by the cloud: each rule against an independent computation, and the
``auto`` scenario end to end."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import neuroedge as ne
from neuroedge.control import autoconfig as ac
from neuroedge.errors import NeuroedgeError
from neuroedge.link import InProcessLink
from neuroedge.link.messages import Kind, message_bytes
from neuroedge.plants import zoo

A_WB, B_WB, X0_WB = np.array([[0.0, 1.0], [-2.0, 0.0]]), np.array([[0.0], [1.0]]), [5.0, 2.0]


def lqr_scipy(A, B, Q, R):
    """LQR gain from SciPy's Riccati solver (independent of python-control)."""
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def cfg_for(A, B, x0, Q, R, duration=10.0, deadline=3.0):
    K = lqr_scipy(A, B, Q, R)
    return K, ac.autoconfigure(A, B, 0.01, lambda x, t: -K @ x, x0, duration=duration,
                               deadline=deadline)


def test_policy_gain_is_recovered_from_the_policy_alone():
    K, cfg = cfg_for(A_WB, B_WB, X0_WB, np.eye(2), np.eye(1))
    np.testing.assert_allclose(cfg["derived"]["K"], K, rtol=1e-6)


def test_lam_k_substeps_follow_the_closed_loop_bandwidth():
    K, cfg = cfg_for(A_WB, B_WB, X0_WB, np.eye(2), np.eye(1))
    ev = np.linalg.eigvals(A_WB - B_WB @ K)
    bw = max(np.abs(ev).max(), np.abs(np.linalg.eigvals(K @ B_WB)).max())
    net = cfg["network"]
    assert net["lam"] == pytest.approx(max(ac.LAM_OVER_BANDWIDTH * bw, ac.LAM_MIN))
    assert net["k"] == pytest.approx(ac.K_OVER_LAM * net["lam"])
    assert net["k"] * 0.01 / net["substeps"] <= ac.KH_MAX + 1e-12
    assert cfg["derived"]["tau_slow_s"] == pytest.approx(1 / np.min(np.abs(ev.real)))


def test_scales_are_the_nominal_ranges():
    K, cfg = cfg_for(A_WB, B_WB, X0_WB, np.eye(2), np.eye(1))
    # independent nominal run: the continuous closed loop sampled by expm
    Acl = A_WB - B_WB @ K
    ts = np.arange(1001) * 0.01
    xs = np.array([scipy.linalg.expm(Acl * t) @ X0_WB for t in ts])
    us = -(K @ xs.T).T
    np.testing.assert_allclose(cfg["network"]["state_scale"], np.abs(xs).max(axis=0),
                               rtol=5e-3)  # ZOH vs continuous: O(dt)
    assert cfg["network"]["output_scale"] == pytest.approx(np.abs(us).max() / ac.U_STEPS,
                                                            rel=5e-3)


def test_rehearsal_is_chosen_when_the_live_window_cannot_tell_the_gains_apart():
    _, wb = cfg_for(A_WB, B_WB, X0_WB, np.eye(2), np.eye(1))
    assert wb["teaching"]["design"] == "live"
    cw = zoo.get("cw")
    _, c = cfg_for(cw.cloud_model.A, cw.cloud_model.B, cw.plant.state, cw.Q, cw.R, 360.0, 72.0)
    assert c["teaching"]["design"] == "rehearsal"
    assert c["derived"]["excitation_cond"] > ac.EXCITATION_COND > wb["derived"]["excitation_cond"]
    np.testing.assert_allclose(c["teaching"]["state_range"],
                               ac.REHEARSAL_BOX * np.array(c["network"]["state_scale"]))


def test_teaching_length_is_bounded_by_the_deadline():
    _, cfg = cfg_for(A_WB, B_WB, X0_WB, np.eye(2), np.eye(1), deadline=1.0)
    assert cfg["derived"]["teaching_length_s"] == pytest.approx(1.0)
    assert cfg["network"]["k_anneal"] == pytest.approx([0.5, 1.0])


def test_policy_that_does_not_stabilise_its_model_is_an_error():
    with pytest.raises(NeuroedgeError, match="does not stabilise"):
        ac.autoconfigure(A_WB, B_WB, 0.01, lambda x, t: np.array([x[0]]), X0_WB,
                         duration=10.0, deadline=3.0)


def test_auto_scenario_reports_config_setup_message_readiness_and_verdict():
    held = {}

    def make_link(cloud, faults, seed):
        held["link"] = InProcessLink(cloud, faults, seed=seed)
        return held["link"]

    res = ne.run("auto", link=make_link)
    s = res.summary
    cfg = s["network_config"]
    assert cfg["mode"] == "auto" and cfg["network"]["lam"] > 0
    log = held["link"].log.table()
    config = log[log["kind"] == int(Kind.CONFIG)]
    assert config.size == 1  # one counted set-up message
    assert config["nbytes"][0] == message_bytes(cfg["setup_floats"])
    assert int(np.sum(log["kind"] == int(Kind.READOUT))) == s["readiness"]["checks"] >= 1
    assert s["verdict"] in ("ok", "degraded", "not-ready")
    if s["ready_at_s"] is not None:
        assert s["handover_at_s"] == pytest.approx(s["ready_at_s"])
        assert s["handover_at_s"] <= 3.0 + 1e-9
    assert res.dataset.attrs["summary.verdict"] == s["verdict"]


def test_nonlinear_plant_without_cloud_model_is_an_error():
    p = zoo.InvertedPendulum()
    with pytest.raises(NeuroedgeError, match="cloud_model"):
        ne.run("auto", plant=p, controller=lambda x, t: -x[:1])


def test_auto_ignores_and_names_the_hand_set_keys():
    res = ne.run("linear-autonomy", overrides={"network.config": "auto",
                                               "simulation.duration": 1.0,
                                               "link.schedule": "teach:0.5"})
    cfg = res.summary["network_config"]
    assert "lam" in cfg["ignored_network_keys"] and "seed" not in cfg["ignored_network_keys"]
    assert res.scenario.network.lam == 10.0 and cfg["network"]["lam"] != 10.0


def test_bad_network_config_value():
    with pytest.raises(NeuroedgeError, match="network.config"):
        ne.load_scenario("auto", {"network.config": "magic"})


@pytest.mark.parametrize("integrator", ["substep", "event"])
def test_auto_keeps_the_edges_own_integrator_and_faults(monkeypatch, integrator):
    # the cloud chooses the network; how the edge integrates it, and its own faults, stay
    # the scenario's (the rate basis of the unconfigured table never applies)
    from neuroedge.snn import event

    calls = []
    real = event.run_events
    monkeypatch.setattr(event, "run_events", lambda *a: calls.append(1) or real(*a))
    res = ne.run("auto", overrides={"network.integrator": integrator, "network.silence": 0.2,
                                    "simulation.duration": 4.0})
    s = res.summary
    assert bool(calls) == (integrator == "event")
    assert s["neurons_silenced"] == round(0.2 * s["network_config"]["network"]["N"])
    assert s["network_config"]["ignored_network_keys"] == []
    assert s["verdict"] in ("ok", "degraded", "not-ready")


@pytest.mark.parametrize("with_omega0", [False, True])
def test_readout_carries_the_factored_weights_and_the_cloud_rebuilds_the_edge_exactly(
        with_omega0):
    """The READOUT carries W (m x Nb), Omega_0 only when one was set from outside, V, r and
    x. The cloud's copy of the network (same configuration, same seed: the same D) rebuilt
    from it is the edge's bit for bit, and its simulated handovers give the deviations the
    edge's own network gives; a payload of another length fails the check."""
    import copy

    from neuroedge.sim.readiness import ReadinessCheck
    from neuroedge.snn.network import EdgeNetwork, NetworkParams

    dt, N, nb = 0.01, 20, 12
    A, B = A_WB, B_WB
    K = lqr_scipy(A, B, np.eye(2), np.eye(1))
    Md = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 3))]]) * dt)
    Ad, Bd = Md[:2, :2], Md[:2, 2:]
    p = NetworkParams(N=N, n_basis=nb, basis_input="state", state_scale=(5.0, 5.0),
                      decoder="fixed-norm", decoder_norm=0.1, spike_rule="one", seed=4)
    rng = np.random.default_rng(0)
    edge = EdgeNetwork(p, 1, 2, dt)
    if with_omega0:
        edge.Omega_s = rng.normal(scale=0.01, size=(N, nb))
    edge.W[:] = rng.normal(scale=0.1, size=edge.W.shape)
    edge.V[:] = rng.normal(scale=0.01, size=N)
    edge.r[:] = rng.uniform(0, 1, size=N)
    x = np.array([4.0, -1.0])

    seen = []

    class Check(ReadinessCheck):
        def __call__(self, net, x_now, n):
            seen.append((copy.deepcopy(net), np.array(x_now)))
            return super().__call__(net, x_now, n)

    def check(cls=Check):
        return cls(Ad, Bd, lambda z, t: -K @ z, dt, 300, target=0.27, x0_norm=5.4,
                     n_starts=2, seed=1)

    cloud = check()
    payload = cloud.upload(edge, x)
    assert payload.size == cloud.upload_floats(edge) == (
        nb + 2 * N + 2 + (N * nb if with_omega0 else 0))
    template = EdgeNetwork(p, 1, 2, dt)  # the cloud's copy: the configuration and the seed
    passed = cloud.from_upload(template, payload, 100)
    (net, x_up), = seen
    np.testing.assert_array_equal(net.D, edge.D)
    np.testing.assert_array_equal(net.W, edge.W)
    np.testing.assert_array_equal(net.Omega_0, edge.Omega_0)
    np.testing.assert_array_equal(net.Omega_s, edge.Omega_s)
    np.testing.assert_array_equal(net.V, edge.V)
    np.testing.assert_array_equal(net.r, edge.r)
    np.testing.assert_array_equal(x_up, x)
    own = check(ReadinessCheck)  # the same check on the edge's own network: the same deviations
    assert own(copy.deepcopy(edge), x, 100) == passed
    assert own.history[-1]["max_deviation"] == cloud.history[-1]["max_deviation"]
    assert not cloud.from_upload(template, payload[:-1], 100)
    assert not cloud.from_upload(template, np.concatenate([payload, [0.0]]), 100)
    assert len(seen) == 1  # neither wrong length was simulated
