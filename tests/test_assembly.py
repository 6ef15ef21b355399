"""neuroedge.sim.assembly: the one wiring, Scenario -> System."""

import numpy as np
import pytest

import neuroedge as ne
from neuroedge import NeuroedgeError
from neuroedge.plants.lti import zoh
from neuroedge.sim.assembly import PLANTS, build_plant, free_kinds, register_plant


def test_zoh_matches_python_control_and_the_closed_forms():
    """Against python-control's sample_system (independent), the double integrator's and the
    scalar plant's closed forms, and the semigroup property Ad(2 dt) = Ad(dt)^2."""
    import control as ct

    rng = np.random.default_rng(3)
    A, B, dt = rng.normal(size=(4, 4)), rng.normal(size=(4, 2)), 0.05
    Ad, Bd = zoh(A, B, dt)
    sysd = ct.sample_system(ct.ss(A, B, np.zeros((1, 4)), np.zeros((1, 2))), dt, method="zoh")
    np.testing.assert_allclose(Ad, sysd.A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, sysd.B, rtol=1e-12, atol=1e-14)
    Ad2, Bd2 = zoh(A, B, 2 * dt)
    np.testing.assert_allclose(Ad2, Ad @ Ad, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(Bd2, Ad @ Bd + Bd, rtol=1e-11, atol=1e-13)  # two held steps
    Ad, Bd = zoh([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], 0.1)  # double integrator
    np.testing.assert_allclose(Ad, [[1.0, 0.1], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(Bd, [[0.005], [0.1]], atol=1e-15)
    a, b, h = -3.0, 2.0, 0.2  # scalar: e^(a h), b (e^(a h) - 1) / a
    Ad, Bd = zoh([[a]], [[b]], h)
    np.testing.assert_allclose([Ad[0, 0], Bd[0, 0]], [np.exp(a * h), b * np.expm1(a * h) / a],
                               rtol=1e-13)


def test_zoh_gives_the_same_matrices_again_as_copies():
    """zoh keeps what it computed in this process: the same matrices and dt give expm's
    numbers again, bit for bit, as fresh arrays (editing one changes nothing after); another
    dt, or another A, is computed."""
    from scipy.linalg import expm

    from neuroedge.plants import lti

    A, B, dt = np.array([[0.0, 1.0], [-2.0, -0.3]]), np.array([[0.0], [1.0]]), 0.01
    Ad, Bd = zoh(A, B, dt)
    E = expm(dt * np.block([[A, B], [np.zeros((1, 3))]]))
    assert np.array_equal(Ad, E[:2, :2]) and np.array_equal(Bd, E[:2, 2:])
    Ad[:] = 0.0
    Ad2, Bd2 = zoh(A.copy(), B.copy(), dt)
    assert np.array_equal(Ad2, E[:2, :2]) and Ad2 is not Ad and Bd2 is not Bd
    assert not np.array_equal(zoh(A, B, 2 * dt)[0], Ad2)
    A[1, 1] = -0.4
    assert not np.array_equal(zoh(A, B, dt)[0], Ad2)
    assert len(lti._ZOH) <= lti._ZOH_KEPT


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


_INTEGRATOR = {"plant.A": [[0.0]], "plant.B": [[1.0]], "plant.x0": [1.0], "controller.R": [[1.0]],
               "link.e_th": [0.1], "simulation.duration": 0.5}


def test_an_lqr_too_fast_for_the_control_step_is_a_named_error():
    """x' = u with Q = q, R = 1: K = sqrt(q) (closed form), and the sampled loop at dt is
    x+ = (1 - dt K) x. q = 201^2 at dt = 0.01 gives 1 - 2.01 = -1.01: unstable, a one-line
    error naming that radius; q = 199^2 gives -0.99: it runs."""
    with pytest.raises(NeuroedgeError, match=r"spectral radius 1\.01 >= 1.*simulation\.dt"):
        ne.run("linear", overrides={**_INTEGRATOR, "controller.Q": [[201.0**2]]})
    s = ne.run("linear", overrides={**_INTEGRATOR, "controller.Q": [[199.0**2]]}).summary
    assert s["verdict"] in ("ok", "degraded", "diverged")  # it ran


def test_a_cloud_model_at_another_step_is_a_named_error():
    from neuroedge.plants import LTIPlant

    A, B, x0 = [[0.0, 1.0], [-2.0, 0.0]], [[0.0], [1.0]], [5.0, 2.0]
    with pytest.raises(NeuroedgeError, match=r"cloud_model\.dt \(0\.05\) differs from "
                                             r"simulation\.dt \(0\.01\)"):
        ne.run("linear", plant=LTIPlant(A, B, 0.01, x0), cloud_model=LTIPlant(A, B, 0.05, x0))


def test_a_weight_of_the_wrong_size_names_the_model_it_must_fit():
    """The scenario's Q is 2 x 2; your own 3-state plant is the cloud's model: the error says
    the size comes from the model."""
    from neuroedge.plants import LTIPlant

    triple = LTIPlant([[0, 1, 0], [0, 0, 1], [0, 0, 0]], [[0], [0], [1]], 0.01, [1, 0, 0])
    with pytest.raises(NeuroedgeError, match=r"controller\.Q has shape \(2, 2\), expected "
                                             r"\(3, 3\) \(the cloud's model has 3 state\(s\)"):
        ne.run("linear", plant=triple)


@pytest.mark.parametrize("controller, match", [
    (lambda x, t: np.array([1.0, 2.0]), "returned 2 inputs at t = 0, expected 1"),
    (lambda x, t: "abc", "returned 'abc' at t=0, not a vector of numbers"),
    (lambda x, t: None, "returned None at t = 0"),
    (lambda x, t: np.array([np.nan]), "non-finite u at t = 0"),
    (3, "controller must be a callable"),
    (lambda x: -x[:1], r"a controller is called as policy\(x, t\)"),
])
@pytest.mark.parametrize("scenario", ["linear", "auto"])
def test_your_own_controller_is_checked_once_before_anything_runs(controller, match, scenario):
    """The same one-line error whether the cloud configures the edge (auto, which called the
    controller unchecked: numpy's broadcast errors) or not."""
    with pytest.raises(NeuroedgeError, match=match):
        ne.run(scenario, controller=controller, overrides={"simulation.duration": 0.5})
