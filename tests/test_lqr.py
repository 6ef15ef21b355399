"""LQR cloud controller against the closed form and SciPy's Riccati solver."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from neuroedge import LQRController, NeuroedgeError, lqr
from neuroedge.sim.assembly import build_controller, build_plant

A_WB = np.array([[0.0, 1.0], [-2.0, 0.0]])
B_WB = np.array([[0.0], [1.0]])


def test_workbench_gain_matches_the_seed_and_the_closed_form():
    K = lqr(A_WB, B_WB, np.eye(2), np.eye(1))
    assert K.shape == (1, 2)
    np.testing.assert_allclose(K[0], [0.2361, 1.2133], atol=1e-4)
    # by hand from A'P + PA - PBB'P + Q = 0 with P = [[p1, p2], [p2, p3]], K = [p2, p3]:
    # (1,1): 1 - 4 p2 - p2^2 = 0 -> p2 = sqrt(5) - 2;  (2,2): 1 + 2 p2 - p3^2 = 0
    p2 = np.sqrt(5.0) - 2.0
    p3 = np.sqrt(1.0 + 2.0 * p2)
    np.testing.assert_allclose(K[0], [p2, p3], rtol=1e-10)


def _random_problem(seed, n, m):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    Lq = rng.normal(size=(n, n))
    Lr = rng.normal(size=(m, m))
    Q = Lq @ Lq.T + 0.1 * np.eye(n)
    R = Lr @ Lr.T + 0.5 * np.eye(m)
    # a random (A, B) is controllable with probability one; check it anyway
    ctrb = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])
    assert np.linalg.matrix_rank(ctrb) == n
    return A, B, Q, R


@pytest.mark.parametrize("seed, n, m", [(0, 2, 1), (1, 3, 1), (2, 4, 2), (3, 6, 3)])
def test_random_controllable_system_matches_scipy_care(seed, n, m):
    A, B, Q, R = _random_problem(seed, n, m)
    K = lqr(A, B, Q, R)
    P = solve_continuous_are(A, B, Q, R)
    K_ref = np.linalg.solve(R, B.T @ P)
    np.testing.assert_allclose(K, K_ref, rtol=1e-8, atol=1e-10)
    # the closed loop is stable
    assert np.max(np.linalg.eigvals(A - B @ K).real) < 0


@pytest.mark.parametrize("seed, n, m", [(0, 2, 1), (2, 4, 2), (3, 6, 3)])
def test_gain_matches_python_control_and_solves_the_riccati_equation(seed, n, m):
    import control as ct

    A, B, Q, R = _random_problem(seed, n, m)
    K = lqr(A, B, Q, R)
    K_ct, P, _ = ct.lqr(A, B, Q, R, method="scipy")
    np.testing.assert_allclose(K, K_ct, rtol=1e-12, atol=1e-14)
    # the Riccati residual A'P + PA - P B R^-1 B' P + Q of the P behind K = R^-1 B' P
    P = np.asarray(P)
    res = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
    assert np.max(np.abs(res)) < 1e-8 * max(1.0, np.max(np.abs(P)))


def test_a_gain_designed_again_is_the_design_bit_for_bit_and_a_fresh_copy():
    """lqr keeps the gains it designed in this process: asking again for the same matrices
    gives scipy's design bit for bit, as a new array (changing it changes no later answer);
    a matrix that differs in one ulp is designed anew."""
    import importlib

    lqr_mod = importlib.import_module("neuroedge.control.lqr")

    A, B, Q, R = _random_problem(7, 3, 2)
    lqr_mod._GAINS.clear()
    K1 = lqr(A, B, Q, R)
    P = solve_continuous_are(A, B, Q, R)
    np.testing.assert_array_equal(K1, np.linalg.solve(R, B.T @ P))  # the design, unmemoised
    K1[0, 0] = 1e9  # the caller's copy
    K2 = lqr(A.tolist(), B, Q, R)  # the same numbers, another container
    assert K2[0, 0] != 1e9 and K2 is not K1
    np.testing.assert_array_equal(K2, np.linalg.solve(R, B.T @ P))
    A2 = A.copy()
    A2[0, 0] = np.nextafter(A2[0, 0], np.inf)
    K3 = lqr(A2, B, Q, R)
    P2 = solve_continuous_are(A2, B, Q, R)
    np.testing.assert_array_equal(K3, np.linalg.solve(R, B.T @ P2))
    assert len(lqr_mod._GAINS) == 2
    for i in range(lqr_mod._GAINS_KEPT + 5):  # bounded: the oldest go
        lqr(A, B, Q * (1.0 + i), R)
    assert len(lqr_mod._GAINS) == lqr_mod._GAINS_KEPT
    with pytest.raises(NeuroedgeError, match="stabilizable"):  # a failed design stays one
        lqr(np.eye(2), np.zeros((2, 1)), np.eye(2), np.eye(1))


def test_asymmetric_weight_is_a_named_error():
    with pytest.raises(NeuroedgeError, match="Q must be symmetric"):
        lqr(A_WB, B_WB, [[1.0, 0.5], [0.0, 1.0]], np.eye(1))


@pytest.mark.parametrize("Q, R, match", [
    ([[-1.0, 0.0], [0.0, 1.0]], [[1.0]], "Q must be positive semidefinite, its smallest "
                                         "eigenvalue is -1"),
    ([[1.0, 2.0], [2.0, 1.0]], [[1.0]], "Q must be positive semidefinite"),  # eigenvalue -1
    (np.eye(2), [[0.0]], "R must be positive definite, its smallest eigenvalue is 0"),
    (np.eye(2), [[-2.0]], "R must be positive definite"),
    # positive definite, but 1e-20 of Q: scipy's "Hamiltonian pencil" said nothing of R
    (np.eye(2), [[1e-20]], "R is too small against Q to solve the Riccati equation "
                           r"\(smallest eigenvalue of R 1e-20, largest of Q 1;"),
])
def test_indefinite_weights_are_named_and_not_memoised(Q, R, match):
    """Not the Riccati solver's "Hamiltonian pencil" complaint: the weight and what it must be;
    a failed design is never kept, so it fails again."""
    import importlib

    lqr_mod = importlib.import_module("neuroedge.control.lqr")
    kept = dict(lqr_mod._GAINS)
    for _ in range(2):
        with pytest.raises(NeuroedgeError, match=f"^LQR design failed: {match}"):
            lqr(A_WB, B_WB, Q, R)
    assert lqr_mod._GAINS == kept


def test_a_semidefinite_weight_with_rounding_still_designs():
    """Q = c c^T (rank one, its zero eigenvalue -1e-16 after rounding) and a small R are
    within the tolerance, relative to each weight's scale."""
    c = np.array([[1.3], [0.9]])
    Q = c @ c.T
    assert np.linalg.eigvalsh(Q).min() < 0  # rounding
    K = lqr(A_WB, B_WB, Q, 1e-3 * np.eye(1))
    np.testing.assert_allclose(K, np.linalg.solve(
        1e-3 * np.eye(1), B_WB.T @ solve_continuous_are(A_WB, B_WB, Q, 1e-3 * np.eye(1))))


def test_controller_is_minus_K_x_as_a_policy():
    A, B, Q, R = _random_problem(5, 4, 2)
    c = LQRController(A, B, Q, R)
    x = np.array([1.0, -2.0, 0.5, 3.0])
    np.testing.assert_allclose(c(x, 0.7), -lqr(A, B, Q, R) @ x, rtol=1e-14)
    np.testing.assert_allclose(c(x), c(x, 123.0))  # time-invariant


@pytest.mark.parametrize(
    "args, match",
    [
        ((A_WB, B_WB, np.eye(3), np.eye(1)), "Q has shape"),
        ((A_WB, B_WB, np.eye(2), np.eye(2)), "R has shape"),
        ((A_WB, [[0.0], [1.0], [0.0]], np.eye(2), np.eye(1)), "B has shape"),
        ((A_WB, B_WB, np.eye(2), [[np.nan]]), "NaN"),
        # unstable mode that B cannot reach: no stabilising solution
        (([[1.0, 0.0], [0.0, 1.0]], [[1.0], [0.0]], np.eye(2), np.eye(1)),
         r"LQR design failed: the plant \(A, B\) is not stabilizable.* at 1\b"),
    ],
)
def test_bad_problems_raise_a_named_error(args, match):
    with pytest.raises(NeuroedgeError, match=match):
        lqr(*args)


def test_unstabilizable_modes_by_the_hautus_test():
    """Closed-form cases: diag(A) with B reaching only the first state."""
    from neuroedge.control.lqr import unstabilizable_modes

    B = [[1.0], [0.0], [0.0]]
    # 1 is reached by B, -1 is stable, 2 is unstable and unreachable
    assert unstabilizable_modes(np.diag([1.0, -1.0, 2.0]), B) == [2.0]
    # an unreachable but stable mode is stabilizable, and LQR then solves (against SciPy's CARE)
    A = np.diag([1.0, -1.0])
    assert unstabilizable_modes(A, [[1.0], [0.0]]) == []
    K = lqr(A, [[1.0], [0.0]], np.eye(2), np.eye(1))
    P = solve_continuous_are(A, np.array([[1.0], [0.0]]), np.eye(2), np.eye(1))
    np.testing.assert_allclose(K, np.array([[1.0, 0.0]]) @ P, rtol=1e-8)
    # a pair of unreachable imaginary modes (an undamped oscillator B does not touch)
    osc = np.array([[0.0, 1.0, 0.0], [-4.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    modes = unstabilizable_modes(osc, [[0.0], [0.0], [1.0]])
    assert sorted(abs(m.imag) for m in modes) == pytest.approx([2.0, 2.0])
    # a controllable random system has none (python-control's controllability matrix agrees)
    import control as ct

    rng = np.random.default_rng(3)
    A, B = rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    assert np.linalg.matrix_rank(ct.ctrb(A, B)) == 4
    assert unstabilizable_modes(A, B) == []


@pytest.mark.parametrize(
    "Q, R, Q_full, R_full",
    [
        (2.0, 3.0, 2.0 * np.eye(2), 3.0 * np.eye(1)),
        ([1.0, 4.0], [0.5], np.diag([1.0, 4.0]), np.array([[0.5]])),
        ([[1.0, 0.2], [0.2, 2.0]], [[1.0]], np.array([[1.0, 0.2], [0.2, 2.0]]), np.eye(1)),
    ],
)
def test_scenario_weights_scalar_diagonal_or_matrix(Q, R, Q_full, R_full):
    plant = build_plant({"kind": "lti", "A": A_WB.tolist(), "B": B_WB.tolist(),
                         "x0": [5.0, 2.0]}, 0.01)
    c = build_controller({"kind": "lqr", "Q": Q, "R": R}, plant)
    P = solve_continuous_are(A_WB, B_WB, Q_full, R_full)
    np.testing.assert_allclose(c.K, np.linalg.solve(R_full, B_WB.T @ P), rtol=1e-8)


def test_scenario_controller_rejects_unknown_keys_and_kinds():
    plant = build_plant({"A": A_WB.tolist(), "B": B_WB.tolist(), "x0": [5.0, 2.0]}, 0.01)
    with pytest.raises(NeuroedgeError, match="controller.gain"):
        build_controller({"kind": "lqr", "gain": 1.0}, plant)
    with pytest.raises(NeuroedgeError, match="controller.kind"):
        build_controller({"kind": "mpc"}, plant)
    with pytest.raises(NeuroedgeError, match="controller.Q"):
        build_controller({"kind": "lqr", "Q": [1.0, 2.0, 3.0]}, plant)


def test_an_lqr_cloud_reference_is_shared_only_with_the_same_loop():
    """Two runs with the same LQR cloud share its reference (checked by digest), and the
    summary is what it is without it; a subclass, a changed weight or x0 does not share."""
    import neuroedge as ne
    from neuroedge.link.cloud import reference_digest

    timing = {"wall_s", "wall_s_total"}
    first = ne.run("linear", overrides={"simulation.duration": 2.0})
    ref = first.cloud_reference
    assert ref is not None
    for ov in ({"network.N": 12, "network.seed": 3}, {"network.N": 40}):
        o = {"simulation.duration": 2.0, **ov}
        alone = ne.run("linear", overrides=o)
        shared = ne.run("linear", overrides=o, cloud_reference=ref)
        assert {k: v for k, v in shared.summary.items() if k not in timing} == {
            k: v for k, v in alone.summary.items() if k not in timing}
    # a reference with the right digest is used as it is: a planted one shows through
    fake = type(ref)(ref.digest, ref.x, ref.u * 0.0, {})
    planted = ne.run("linear", overrides={"simulation.duration": 2.0}, cloud_reference=fake)
    assert np.all(planted.dataset["u"].values == 0.0)
    # another loop has another digest (x0, Q), and a subclass names none
    c = LQRController(A_WB, B_WB, np.eye(2), np.eye(1))
    Ad, Bd = np.eye(2), np.ones((2, 1))
    d = reference_digest(c, Ad, Bd, np.array([5.0, 2.0]), 0.01, 100)
    assert d == reference_digest(LQRController(A_WB, B_WB, np.eye(2), np.eye(1)), Ad, Bd,
                                 np.array([5.0, 2.0]), 0.01, 100)
    assert d != reference_digest(c, Ad, Bd, np.array([5.0, 2.5]), 0.01, 100)
    assert d != reference_digest(LQRController(A_WB, B_WB, 2 * np.eye(2), np.eye(1)), Ad, Bd,
                                 np.array([5.0, 2.0]), 0.01, 100)

    class Saturated(LQRController):
        def __call__(self, x, t=0.0):
            return np.clip(super().__call__(x, t), -1.0, 1.0)

    assert Saturated(A_WB, B_WB, np.eye(2), np.eye(1)).reference_key() is None


def test_the_cloud_reference_of_an_lqr_is_its_loop_of_calls_bit_for_bit():
    """CloudService.reference runs LQRController.rollout (rollout_many of one state); it is
    the loop of policy calls to the last bit, on the built-in models, and a diverging loop
    raises the same one-line error."""
    import pytest

    from neuroedge import NeuroedgeError
    from neuroedge.config.scenario import load_scenario
    from neuroedge.sim.assembly import assemble

    for name in ("linear", "linear-autonomy", "rendezvous-autonomy"):
        s = assemble(load_scenario(name, {"simulation.duration": 20.0}))
        cloud, lqr_policy = s.cloud, s.cloud.policy
        cloud.policy = lambda x, t, p=lqr_policy: p(x, t)  # a plain callable: one call a step
        want = cloud.reference(s.x0)
        cloud.policy = lqr_policy
        got = cloud.reference(s.x0)
        for a, b in zip(want, got, strict=True):
            assert a.shape == b.shape and np.array_equal(a, b)
    cloud.Ad = cloud.Ad * 1e200  # diverges to inf, then NaN
    msgs = []
    for policy in (lambda x, t: lqr_policy(x, t), lqr_policy):
        cloud.policy = policy
        with np.errstate(all="ignore"), pytest.raises(NeuroedgeError, match="non-finite") as e:
            cloud.reference(s.x0)
        msgs.append(str(e.value))
    assert msgs[0] == msgs[1]


def test_a_wrong_input_to_the_plant_or_the_lqr_is_one_line():
    """LTIPlant.step([0, 1]) on a 1-input plant was numpy's 'cannot reshape array of size 2
    into shape (1,)'; LQRController([1, 0, 0], t) a matmul ValueError."""
    import numpy as np
    import pytest

    import neuroedge as ne

    p = ne.LTIPlant([[0, 1], [-2, 0]], [[0], [1]], 0.01, [5, 2])
    c = ne.LQRController([[0, 1], [0, 0]], [[0], [1]], np.eye(2), 1)
    for call, want in ((lambda: p.step([0.0, 1.0]), r"LTIPlant.step\(u\): u must be 1 number"),
                       (lambda: p.step(["a"]), r"LTIPlant.step\(u\): u must be 1 number"),
                       (lambda: c([1, 0, 0], 0.0), r"LQRController\(x, t\): x must be 2 number"),
                       (lambda: c("ab", 0.0), r"LQRController\(x, t\): x must be 2 number")):
        with pytest.raises(ne.NeuroedgeError, match=want):
            call()
    np.testing.assert_array_equal(c([1.0, 0.0], 0.0), -c.K @ np.array([1.0, 0.0]))
