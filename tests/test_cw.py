"""Clohessy-Wiltshire plant (seed 4.2, eq. 13-17) against its closed-form solution."""

import numpy as np
import pytest

from neuroedge.control.lqr import LQRController, lqr
from neuroedge.errors import NeuroedgeError
from neuroedge.plants.cw import CWPlant, cw_closed_form, cw_matrices, cw_plant, mean_motion
from neuroedge.plants.lti import LTIPlant

X0 = np.array([70.0, 30.0, -5.0, -1.7, -0.9, 0.25])  # seed Table 2
N = mean_motion()


def test_mean_motion_value():
    assert mean_motion() == pytest.approx(1.1332e-3, rel=1e-4)
    assert mean_motion(398600.0, 6771.0) == pytest.approx(np.sqrt(398600.0 / 6771.0**3))


@pytest.mark.parametrize("bad", [dict(mu_earth_km3s2=-1.0), dict(radius_km=0.0),
                                 dict(radius_km=float("nan"))])
def test_mean_motion_rejects_bad_input(bad):
    with pytest.raises(NeuroedgeError):
        mean_motion(**bad)


def test_hill_matrix_entries():
    A, B = cw_matrices(N)
    assert A.shape == (6, 6) and B.shape == (6, 3)
    np.testing.assert_array_equal(A[:3, 3:], np.eye(3))
    np.testing.assert_array_equal(B, np.vstack([np.zeros((3, 3)), np.eye(3)]))
    assert A[3, 5] == 2 * N and A[4, 1] == -(N**2)
    assert A[5, 3] == -2 * N and A[5, 2] == 3 * N**2
    assert np.count_nonzero(A[3:]) == 4


def test_seed_printed_matrix_as_printed():
    A, _ = cw_matrices(N, "seed-printed")
    rows = np.array([[0, 0, 0, 0, 0, 2 * N], [0, 0, 0, 0, -(N**2), 0],
                     [0, 0, 0, -2 * N, 0, 2 * N**2]])
    np.testing.assert_array_equal(A[3:], rows)


def test_seed_printed_differs_from_hill():
    Ah, _ = cw_matrices(N, "hill")
    As, _ = cw_matrices(N, "seed-printed")
    assert not np.allclose(Ah, As)
    ph, ps = cw_plant(1.0, X0), cw_plant(1.0, X0, variant="seed-printed")
    for _ in range(360):
        ph.step(np.zeros(3))
        ps.step(np.zeros(3))
    # free drift over 360 s: the printed matrix ends metres away from the Hill solution
    assert np.linalg.norm(ph.state[:3] - ps.state[:3]) > 1.0


@pytest.mark.parametrize("variant", ["clohessy", "", None, "HILL"])
def test_bad_variant_raises(variant):
    with pytest.raises(NeuroedgeError, match="variant"):
        cw_matrices(N, variant)
    with pytest.raises(NeuroedgeError, match="variant"):
        CWPlant(dt=0.01, variant=variant)


@pytest.mark.parametrize("n", [0.0, -1e-3, float("inf"), "fast"])
def test_bad_mean_motion_raises(n):
    with pytest.raises(NeuroedgeError, match="n"):
        cw_matrices(n)


def test_closed_form_initial_value_and_ode():
    t = np.linspace(-50.0, 400.0, 91)
    xs = cw_closed_form(X0, t, N)
    np.testing.assert_allclose(cw_closed_form(X0, 0.0, N)[0], X0, atol=1e-12)
    # satisfies dx/dt = A x (central differences; independent of the matrix exponential)
    A, _ = cw_matrices(N)
    h = 1e-3
    deriv = (cw_closed_form(X0, t + h, N) - cw_closed_form(X0, t - h, N)) / (2 * h)
    np.testing.assert_allclose(deriv, xs @ A.T, atol=1e-7)


@pytest.mark.parametrize("x0", [X0, [0, 0, 10, 0, 0, 0], [5, -3, 2, 0.1, 0.2, -0.05],
                                [0, 0, 0, 0.01, 0, 0]])
def test_zoh_plant_matches_closed_form_over_360s(x0):
    dt = 0.01
    p = CWPlant(dt=dt, x0=x0)
    steps = 36000
    traj = np.empty((steps + 1, 6))
    traj[0] = p.state
    for k in range(steps):
        traj[k + 1] = p.step(np.zeros(3))
    ref = cw_closed_form(x0, np.arange(steps + 1) * dt, N)
    scale = max(1.0, np.abs(ref).max())
    np.testing.assert_allclose(traj, ref, atol=1e-9 * scale)


def test_cw_plant_is_an_lti_plant():
    p = cw_plant(dt=0.01, x0=X0)
    assert isinstance(p, CWPlant) and isinstance(p, LTIPlant)
    assert p.n == N and p.variant == "hill"
    assert (p.n_states, p.n_inputs) == (6, 3)
    np.testing.assert_array_equal(p.A, cw_matrices(N)[0])
    q = CWPlant(dt=0.01, n=2e-3, variant="seed-printed")
    assert q.n == 2e-3
    np.testing.assert_array_equal(q.A, cw_matrices(2e-3, "seed-printed")[0])


def test_cw_plant_forced_step_matches_integrated_thrust():
    # constant thrust along x for one step: compare with fine RK4 integration
    A, B = cw_matrices(N)
    u = np.array([0.02, -0.01, 0.005])
    p = CWPlant(dt=1.0, x0=X0)
    x1 = p.step(u)
    x, h = X0.copy(), 1e-3
    f = lambda x: A @ x + B @ u  # noqa: E731
    for _ in range(1000):
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(x1, x, atol=1e-10)


@pytest.mark.parametrize("variant", ["hill", "seed-printed"])
def test_lqr_closed_loop_is_stable(variant):
    A, B = cw_matrices(N, variant)
    K = lqr(A, B, 1e-6 * np.eye(6), np.eye(3))
    eig = np.linalg.eigvals(A - B @ K)
    assert np.all(eig.real < 0)


def test_lqr_rendezvous_reaches_target():
    A, B = cw_matrices(N)
    ctl = LQRController(A, B, 1e-6 * np.eye(6), np.eye(3))
    np.testing.assert_allclose(ctl(X0, 0.0), [0.006, 0.010, -0.010], atol=6e-4)
    p = CWPlant(dt=0.01, x0=X0)
    for k in range(36000):
        p.step(ctl(p.state, k * 0.01))
    assert np.linalg.norm(p.state[:3]) < 0.1
