"""neuroedge.sim.assembly: the one wiring, Scenario -> System."""

import numpy as np
import pytest
from scipy.linalg import expm

import neuroedge as ne
from neuroedge import NeuroedgeError
from neuroedge.plants.lti import zoh
from neuroedge.sim.assembly import PLANTS, build_plant, free_kinds, register_plant


def test_zoh_matches_the_block_matrix_exponential():
    """python-control's sample_system against expm([[A, B], [0, 0]] dt) (independent)."""
    rng = np.random.default_rng(3)
    A, B, dt = rng.normal(size=(4, 4)), rng.normal(size=(4, 2)), 0.05
    blk = np.zeros((6, 6))
    blk[:4, :4], blk[:4, 4:] = A, B
    E = expm(blk * dt)
    Ad, Bd = zoh(A, B, dt)
    np.testing.assert_allclose(Ad, E[:4, :4], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, E[:4, 4:], rtol=1e-12, atol=1e-14)


def test_assemble_wires_the_scenario():
    sysm = ne.assemble(ne.load_scenario("linear"))
    assert sysm.n_states == 2 and sysm.n_inputs == 1
    np.testing.assert_allclose(sysm.x0, [5.0, 2.0])
    # the cloud's reference is its own closed loop on its model
    x, u = sysm.cloud.x_ref, sysm.cloud.u_ref
    np.testing.assert_allclose(x[1], sysm.cloud_model.Ad @ x[0] + sysm.cloud_model.Bd @ u[0])
    assert sysm.custom_controller is False and sysm.obstacles == []


def test_interaction_window_is_read_on_the_reference():
    sysm = ne.assemble(ne.load_scenario("rendezvous-static"))
    t0, t1 = sysm.interaction_window
    assert 15 < t0 < t1 < 80  # the static obstacle's window, near the seed's 22.5-62 s


def test_a_plant_that_is_not_lti_needs_the_clouds_model():
    class Python:
        n_states, n_inputs, dt = 2, 1, 0.01
        state = np.array([5.0, 2.0])

        def step(self, u):
            return self.state

    with pytest.raises(NeuroedgeError, match="cloud_model"):
        ne.assemble(ne.load_scenario("linear"), plant=Python())


def test_plant_registry_by_kind():
    assert {"lti", "cw"} <= set(PLANTS)

    def scaled(table, dt):
        return ne.LTIPlant([[0.0, 1.0], [-table["k"], 0.0]], [[0], [1]], dt, table["x0"])

    register_plant("spring-test", scaled, {"k"})
    try:
        p = build_plant({"kind": "spring-test", "k": 3.0, "x0": [1.0, 0.0]}, 0.01)
        np.testing.assert_allclose(p.A, [[0, 1], [-3, 0]])
        with pytest.raises(NeuroedgeError, match="unknown scenario key 'plant.q'"):
            build_plant({"kind": "spring-test", "k": 3.0, "q": 1, "x0": [1.0, 0.0]}, 0.01)
    finally:
        free_kinds("spring-test")
    with pytest.raises(NeuroedgeError, match="plant.kind must be one of"):
        build_plant({"kind": "spring-test", "x0": [1.0]}, 0.01)
