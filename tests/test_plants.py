"""LTI plants: exact zero-order-hold discretisation against independent references."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

from neuroedge import LTIPlant, NeuroedgeError
from neuroedge.plants import Plant, zoh

WORKBENCH_A = [[0.0, 1.0], [-2.0, 0.0]]
WORKBENCH_B = [[0.0], [1.0]]


def _random_system(seed: int, n: int, m: int):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, n)), rng.normal(size=(n, m))


SYSTEMS = {
    "workbench": (np.array(WORKBENCH_A), np.array(WORKBENCH_B)),
    "unstable": (np.array([[0.5, 2.0], [0.0, 0.3]]), np.array([[0.0], [1.0]])),
    "random-3x2": _random_system(1, 3, 2),
    "random-5x3": _random_system(2, 5, 3),
}


@pytest.mark.parametrize("name", list(SYSTEMS))
@pytest.mark.parametrize("dt", [0.01, 0.25])
def test_step_matches_solve_ivp_with_piecewise_constant_input(name, dt):
    A, B = SYSTEMS[name]
    n, m = B.shape
    rng = np.random.default_rng(42)
    x0 = rng.normal(size=n)
    us = rng.normal(size=(12, m))
    plant = LTIPlant(A, B, dt=dt, x0=x0)

    x_ref = x0.copy()
    for k, u in enumerate(us):
        sol = solve_ivp(lambda t, x, u=u: A @ x + B @ u, (k * dt, (k + 1) * dt), x_ref,
                        method="DOP853", rtol=1e-12, atol=1e-14)
        x_ref = sol.y[:, -1]
        x = plant.step(u)
        np.testing.assert_allclose(x, x_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(plant.state, x_ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_zoh_matches_scipy_cont2discrete(name):
    A, B = SYSTEMS[name]
    n, m = B.shape
    Ad, Bd = zoh(A, B, 0.05)
    Ad_ref, Bd_ref, *_ = cont2discrete((A, B, np.eye(n), np.zeros((n, m))), 0.05, method="zoh")
    np.testing.assert_allclose(Ad, Ad_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, Bd_ref, rtol=1e-12, atol=1e-14)


def test_zoh_closed_forms():
    # scalar: x' = a x + b u  ->  Ad = e^{a dt}, Bd = b (e^{a dt} - 1) / a
    a, b, dt = -2.0, 3.0, 0.1
    Ad, Bd = zoh(np.array([[a]]), np.array([[b]]), dt)
    assert Ad[0, 0] == pytest.approx(np.exp(a * dt), rel=1e-14)
    assert Bd[0, 0] == pytest.approx(b * np.expm1(a * dt) / a, rel=1e-13)
    # double integrator: Ad = [[1, dt], [0, 1]], Bd = [dt^2/2, dt]
    Ad, Bd = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), dt)
    np.testing.assert_allclose(Ad, [[1.0, dt], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(Bd, [[dt**2 / 2], [dt]], rtol=1e-13)
    # harmonic oscillator (the workbench, w = sqrt 2): a rotation-like closed form
    w = np.sqrt(2.0)
    Ad, Bd = zoh(np.array(WORKBENCH_A), np.array(WORKBENCH_B), dt)
    c, s = np.cos(w * dt), np.sin(w * dt)
    np.testing.assert_allclose(Ad, [[c, s / w], [-w * s, c]], rtol=1e-13)
    np.testing.assert_allclose(Bd, [[(1 - c) / w**2], [s / w]], rtol=1e-12)


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_from_statespace_gives_the_same_matrices(name):
    A, B = SYSTEMS[name]
    n, m = B.shape
    sys = ct.ss(A, B, np.eye(n), np.zeros((n, m)))
    x0 = np.arange(1.0, n + 1)
    p = LTIPlant.from_statespace(sys, dt=0.02, x0=x0)
    direct = LTIPlant(A, B, dt=0.02, x0=x0)
    np.testing.assert_array_equal(p.A, A)
    np.testing.assert_array_equal(p.B, B)
    np.testing.assert_array_equal(p.Ad, direct.Ad)
    np.testing.assert_array_equal(p.Bd, direct.Bd)
    np.testing.assert_array_equal(p.state, x0)
    assert (p.n_states, p.n_inputs, p.dt) == (n, m, 0.02)
    # python-control's own ZOH discretisation is an independent reference
    d = ct.c2d(sys, 0.02, method="zoh")
    np.testing.assert_allclose(p.Ad, d.A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(p.Bd, d.B, rtol=1e-12, atol=1e-14)


def test_from_statespace_rejects_a_discrete_system():
    sys = ct.ss(WORKBENCH_A, WORKBENCH_B, [[1.0, 0.0]], [[0.0]], 0.1)
    with pytest.raises(NeuroedgeError, match="continuous"):
        LTIPlant.from_statespace(sys, dt=0.1)


def test_reset_and_protocol():
    p = LTIPlant(WORKBENCH_A, WORKBENCH_B, dt=0.01, x0=[5.0, 2.0])
    assert isinstance(p, Plant)
    for _ in range(5):
        p.step([1.0])
    assert not np.allclose(p.state, [5.0, 2.0])
    np.testing.assert_array_equal(p.reset(), [5.0, 2.0])
    np.testing.assert_array_equal(p.reset([1.0, -1.0]), [1.0, -1.0])
    p.step([0.0])
    np.testing.assert_array_equal(p.reset(), [1.0, -1.0])  # the new x0 is kept
    assert np.array_equal(LTIPlant(WORKBENCH_A, WORKBENCH_B, dt=0.01).state, [0.0, 0.0])


def test_zero_input_step_is_the_matrix_exponential():
    from scipy.linalg import expm

    A, B = SYSTEMS["random-3x2"]
    p = LTIPlant(A, B, dt=0.3, x0=[1.0, 2.0, 3.0])
    x = p.step([0.0, 0.0])
    np.testing.assert_allclose(x, expm(A * 0.3) @ [1.0, 2.0, 3.0], rtol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(A=[[0.0, 1.0]], B=[[0.0], [1.0]]), "square"),
        (dict(A=WORKBENCH_A, B=[[0.0], [1.0], [2.0]]), "B has shape"),
        (dict(A=[[0.0, np.nan], [-2.0, 0.0]], B=WORKBENCH_B), "NaN"),
        (dict(A=WORKBENCH_A, B=[[0.0], [np.inf]]), "NaN or inf"),
        (dict(A=[["a", 1.0], [0.0, 0.0]], B=WORKBENCH_B), "numeric"),
        (dict(A=WORKBENCH_A, B=WORKBENCH_B, x0=[5.0, np.nan]), "x0"),
        (dict(A=WORKBENCH_A, B=WORKBENCH_B, x0=[5.0, 2.0, 1.0]), "x0 has length 3"),
        (dict(A=WORKBENCH_A, B=WORKBENCH_B, dt=0.0), "dt"),
        (dict(A=WORKBENCH_A, B=WORKBENCH_B, dt=-0.01), "dt"),
        (dict(A=WORKBENCH_A, B=WORKBENCH_B, dt=np.nan), "dt"),
        (dict(A=WORKBENCH_A, B=WORKBENCH_B, dt=np.inf), "dt"),
    ],
)
def test_bad_inputs_raise_a_named_error(kwargs, match):
    kwargs = {"dt": 0.01, **kwargs}
    with pytest.raises(NeuroedgeError, match=match):
        LTIPlant(**kwargs)


def test_a_b_of_the_wrong_shape_is_not_transposed_silently():
    """LTIPlant(A, [[0, 1]]) took the 1 x 2 matrix for its 2 x 1 transpose; the same B in a
    scenario file is an error, and so it is here. A 1-D B is one input's column."""
    import pytest

    from neuroedge import LTIPlant, NeuroedgeError

    A = [[0.0, 1.0], [-2.0, 0.0]]
    assert LTIPlant(A, [0.0, 1.0], 0.01).B.tolist() == [[0.0], [1.0]]
    with pytest.raises(NeuroedgeError, match=r"B has shape \(1, 2\), expected \(2, m\)"):
        LTIPlant(A, [[0.0, 1.0]], 0.01)
