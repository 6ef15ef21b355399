"""The plant suite: its plants, its conditions and its conventional tracking edge."""

import numpy as np
import pytest
from scipy.linalg import expm

from neuroedge.errors import NeuroedgeError
from neuroedge.plants import suite as ps
from neuroedge.plants.suite import ODEPlant
from neuroedge.studies.compare import fly
from neuroedge.studies.suite import CONDITIONS, TrackingEdge, TrackingPolicy, cell, suite_table


def _jacobian(p, x, u, h=1e-6):
    f, prm = p.f, p.params
    n, m = len(x), len(u)
    A, B = np.zeros((n, n)), np.zeros((n, m))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        A[:, j] = (f(x + e, u, prm) - f(x - e, u, prm)) / (2 * h)
    for j in range(m):
        e = np.zeros(m)
        e[j] = h
        B[:, j] = (f(x, u + e, prm) - f(x, u - e, prm)) / (2 * h)
    return A, B


@pytest.mark.parametrize("name", ["maglev", "ball-beam", "vanderpol"])
def test_cloud_model_is_the_linearisation_of_the_nonlinear_plant(name):
    z = ps.plant(name)
    A, B = _jacobian(z.plant, np.zeros(z.plant.n_states), np.zeros(z.plant.n_inputs))
    np.testing.assert_allclose(A, z.cloud_model.A, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(B, z.cloud_model.B, rtol=1e-5, atol=1e-6)
    # the origin is an equilibrium of the true plant
    assert np.allclose(z.plant.f(np.zeros(len(A)), np.zeros(B.shape[1]), z.plant.params), 0)


def test_rk4_plant_matches_the_exact_flow_of_a_linear_ode():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    p = ODEPlant(lambda x, u, prm: A @ x + np.array([0.0, u[0]]), {}, 2, 1, 0.01, [1.0, 0.0])
    for _ in range(100):
        p.step([0.0])
    np.testing.assert_allclose(p.state, expm(A * 1.0) @ [1.0, 0.0], atol=1e-8)


def test_quadrotor_shape_and_hover_physics():
    z = ps.plant("quadrotor")
    A, B = z.cloud_model.A, z.cloud_model.B
    assert A.shape == (12, 12) and B.shape == (12, 4)
    assert A[6, 4] == pytest.approx(9.81) and A[7, 3] == pytest.approx(-9.81)
    assert B[8, 0] == pytest.approx(1 / 0.5)  # thrust on a 0.5 kg body


def test_mismatch_scales_the_true_plant_only():
    z = ps.plant("flexible", 1.25)
    nominal = ps.plant("flexible")
    np.testing.assert_allclose(z.cloud_model.A, nominal.cloud_model.A)
    w2 = np.sort(np.abs(np.linalg.eigvals(z.plant.A)) ** 2)
    assert w2 == pytest.approx(np.repeat([1.25, 1.25 * 9], 2), rel=1e-9)
    # zeta = 0.01 on both modes, before and after
    for p in (z.plant, nominal.plant):
        ev = np.linalg.eigvals(p.A)
        assert -ev.real / np.abs(ev) == pytest.approx(np.full(4, 0.01), rel=1e-9)
    with pytest.raises(NeuroedgeError, match="scale"):
        ps.plant("flexible", -1)
    with pytest.raises(NeuroedgeError, match="unknown suite plant"):
        ps.plant("nope")


def test_conditioned_plant_delays_changes_and_disturbs_the_input():
    z = ps.plant("cartpole")
    us = np.random.default_rng(0).normal(size=(30, 1))
    ref = fly(lambda x, t: us[int(round(t / 0.01))], z.plant, z.plant.state, 30, 0.01)[0]
    d = ps.ConditionedPlant(z.plant, delay_steps=5)
    xs = [d.state]
    for u in us:
        xs.append(d.step(u).copy())
    # 5 steps of zeros, then the same inputs: the state is the undelayed one with those inputs
    shifted = np.vstack([np.zeros((5, 1)), us[:-5]])
    want = fly(lambda x, t: shifted[int(round(t / 0.01))], z.plant, z.plant.state, 30, 0.01)[0]
    np.testing.assert_allclose(np.array(xs), want, atol=1e-12)
    assert not np.allclose(want, ref)
    c = ps.ConditionedPlant(z.plant, change_at=10, gain_after=0.7, disturbance=[0.2])
    for _ in range(20):
        c.step([1.0])
    scaled = np.array([1.2] * 10 + [0.9] * 10).reshape(-1, 1)
    want = fly(lambda x, t: scaled[int(round(t / 0.01))], z.plant, z.plant.state, 20, 0.01)[0]
    np.testing.assert_allclose(c.state, want[-1], atol=1e-12)


def test_conditioned_plant_noise_has_its_std_and_copies_draw_the_same():
    z = ps.plant("vanderpol")
    p = ps.ConditionedPlant(z.plant, noise_std=[0.1, 0.0], seed=4)
    true, meas = [], []
    for _ in range(2000):
        meas.append(p.step([0.0]).copy())
        true.append(p.inner.state.copy())
    err = np.array(meas) - np.array(true)
    assert err[:, 0].std() == pytest.approx(0.1, rel=0.05) and np.all(err[:, 1] == 0)
    a = fly(lambda x, t: -x[:1], p, z.plant.x0, 50, 0.01)[0]
    b = fly(lambda x, t: -x[:1], p, z.plant.x0, 50, 0.01)[0]
    np.testing.assert_array_equal(a, b)


def test_tracking_edge_in_fp32_matches_the_cloud_policy():
    z = ps.plant("maglev")
    from neuroedge.control import lqr
    K = lqr(z.cloud_model.A, z.cloud_model.B, z.Q, z.R)
    for kind in ("step", "sine"):
        pol = TrackingPolicy(K, z.cloud_model.A, z.cloud_model.B, 1.0, kind)
        edge = TrackingEdge(pol)
        rng = np.random.default_rng(1)
        for _ in range(50):
            x, t = rng.normal(size=2), float(rng.uniform(0, 10))
            u64 = pol(x, t)
            assert np.abs(edge(x, t) - u64).max() < 1e-5 * (np.abs(u64).max() + 1e-3)
        # at the reference with the feed-forward, the model is at rest: A x_r + B u_ff = 0
        xr = np.array([pol.r(1.0), 0.0])
        np.testing.assert_allclose(z.cloud_model.A @ xr + z.cloud_model.B @ pol(xr, 1.0), 0,
                                   atol=1e-9)


def test_every_condition_builds_and_the_table_counts():
    for cnd in CONDITIONS:
        c = cell("vanderpol", cnd, 0)
        assert c["n_steps"] == 1000 and c["plant"].n_states == 2
    with pytest.raises(NeuroedgeError, match="unknown suite condition"):
        cell("vanderpol", "windy", 0)
    recs = [{"plant": "p", "condition": "c", "verdict": v, "verdict_reasons": [why],
             "conv_verdict": "ok", "conv_verdict_reasons": [], "cloud_final_rel": 0.0}
            for v, why in (("ok", ""), ("diverged", "diverged: x"), ("diverged", "diverged: x"))]
    row = suite_table(recs)[0]
    assert row["spiking"] == {"ok": 1, "diverged": 2} and row["spiking_ok"] == 1
    assert row["conventional_ok"] == 3 and row["reason"] == "diverged: x"
