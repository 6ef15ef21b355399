"""Obstacles, the HOCBF safety filter and the potential-field alternative (seed 4.3-4.4)."""

from types import SimpleNamespace

import numpy as np
import osqp
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from neuroedge.control.apf import PotentialFieldController
from neuroedge.control.cbf import CBFSafetyFilter
from neuroedge.control.lqr import LQRController
from neuroedge.control.obstacles import SphereObstacle
from neuroedge.errors import NeuroedgeError
from neuroedge.plants.cw import CWPlant, cw_matrices, mean_motion
from neuroedge.plants.lti import zoh

N = mean_motion()
A, B = cw_matrices(N)
DT = 0.01
AD, BD = zoh(A, B, DT)
X0 = np.array([70.0, 30.0, -5.0, -1.7, -0.9, 0.25])
ALPHA1, ALPHA2 = 0.12, 0.27
LQR = LQRController(A, B, 1e-6 * np.eye(6), np.eye(3))

# geometry found for the seed's interaction windows (LQR nominal, dt = 0.01, 360 s)
STATIC = dict(center=[8.23, 1.20, -1.33], radius=5.0)
MOVING = dict(center=[14.99, -5.90, 1.19], radius=4.0, velocity=[-0.0745, 0.1855, 0.0055])

CENTER = np.array([10.0, 5.0, -2.0])
RADIUS = 3.0
MARGIN = 1e-3  # absorbs the O(dt^3) sampled-data error, see neuroedge.control.cbf

unit = st.tuples(*[st.floats(-1, 1)] * 3).map(np.array).filter(lambda e: np.linalg.norm(e) > 0.1)


def const(u):
    return lambda x, t: np.asarray(u, dtype=float)


def closed_loop(filt, steps, x0=X0):
    p = CWPlant(dt=DT, x0=x0)
    xs = np.empty((steps + 1, 6))
    xs[0] = p.state
    for k in range(steps):
        xs[k + 1] = p.step(filt(p.state, k * DT))
    return xs


# ---------------------------------------------------------------- obstacles
@pytest.mark.parametrize("motion", ["linear", "cw"])
def test_positions_are_position_at_each_time_bit_for_bit(motion):
    ob = SphereObstacle([14.99, -5.90, 1.19], 3.5, velocity=[-0.0745, 0.1855, 0.0055],
                        motion=motion)
    ts = np.arange(36001) * DT if motion == "linear" else np.arange(500) * 0.73
    np.testing.assert_array_equal(ob.positions(ts), np.array([ob.position(t) for t in ts]))
    assert ob.positions([]).shape == (0, 3)
    with pytest.raises(NeuroedgeError, match="finite"):
        ob.positions([0.0, np.nan])


def test_linear_obstacle_motion():
    ob = SphereObstacle([1, 2, 3], 2.0, velocity=[0.1, 0.0, -0.2])
    np.testing.assert_allclose(ob.position(10.0), [2, 2, 1])
    np.testing.assert_allclose(ob.state(10.0)[3:], [0.1, 0, -0.2])
    np.testing.assert_array_equal(ob.acceleration_at(5.0), np.zeros(3))
    assert not ob.is_static and SphereObstacle([0, 0, 0], 1).is_static
    assert ob.distance([2, 2, 1], 10.0) == pytest.approx(0.0)


def test_cw_obstacle_drifts_like_the_unforced_plant():
    c, v = [20.0, -5.0, 3.0], [-0.1, 0.05, 0.02]
    ob = SphereObstacle(c, 1.0, velocity=v, motion="cw")
    p = CWPlant(dt=DT, x0=np.r_[c, v])
    for _ in range(10000):
        p.step(np.zeros(3))
    np.testing.assert_allclose(ob.position(100.0), p.state[:3], atol=1e-8)
    np.testing.assert_allclose(ob.state(100.0)[3:], p.state[3:], atol=1e-10)
    np.testing.assert_allclose(ob.acceleration_at(100.0), (A @ p.state)[3:], atol=1e-12)


@pytest.mark.parametrize("kwargs, word", [
    (dict(center=[0, 0], radius=1.0), "center"),
    (dict(center=[0, np.nan, 0], radius=1.0), "center"),
    (dict(center=[0, 0, 0], radius=0.0), "radius"),
    (dict(center=[0, 0, 0], radius=-2.0), "radius"),
    (dict(center=[0, 0, 0], radius="big"), "radius"),
    (dict(center=[0, 0, 0], radius=1.0, velocity=[0, 0]), "velocity"),
    (dict(center=[0, 0, 0], radius=1.0, velocity=[0, np.inf, 0]), "velocity"),
    (dict(center=[0, 0, 0], radius=1.0, motion="ballistic"), "motion"),
    (dict(center=[0, 0, 0], radius=1.0, motion="cw", n=-1.0), "n"),
])
def test_obstacle_validation(kwargs, word):
    with pytest.raises(NeuroedgeError, match=word):
        SphereObstacle(**kwargs)


# ---------------------------------------------------------------- filter construction
@pytest.mark.parametrize("kwargs, word", [
    (dict(alpha1=0.0), "alpha1"),
    (dict(alpha2=-1.0), "alpha2"),
    (dict(alpha1=60.0, alpha2=60.0), "alpha1 \\+ alpha2"),
    (dict(dt=0.0), "dt"),
    (dict(u_max=0.0), "u_max"),
    (dict(solver="cvxopt"), "solver"),
    (dict(margin=-0.1), "margin"),
    (dict(B=np.ones((6, 3))), "B"),
    (dict(A=np.eye(5)), "B"),
    (dict(obstacles=[(0, 0, 0)]), "obstacles"),
    (dict(nominal=None), "nominal"),
])
def test_filter_validation(kwargs, word):
    args = dict(nominal=LQR, obstacles=[SphereObstacle(CENTER, RADIUS)], A=A, B=B, dt=DT,
                alpha1=ALPHA1, alpha2=ALPHA2)
    args.update(kwargs)
    with pytest.raises(NeuroedgeError, match=word):
        CBFSafetyFilter(**args)


def test_no_obstacle_returns_nominal():
    f = CBFSafetyFilter(LQR, [], A, B, DT, ALPHA1, ALPHA2)
    np.testing.assert_array_equal(f(X0, 0.0), LQR(X0, 0.0))
    assert f.n_solves == 0 and f.active_log == [False]


def test_inactive_far_away_and_active_when_closing():
    f = CBFSafetyFilter(const([0, 0, 0]), [SphereObstacle(CENTER, RADIUS)], A, B, DT,
                        ALPHA1, ALPHA2)
    far = np.r_[CENTER + [500.0, 0, 0], 0, 0, 0]
    np.testing.assert_allclose(f(far, 0.0), 0.0, atol=1e-8)
    closing = np.r_[CENTER + [6.0, 0, 0], -2.0, 0, 0]
    assert f.active(closing, 0.0)
    assert f.n_solves == 1 and f.active_log == [False]  # active() leaves the logs alone
    u = f(closing, 0.0)
    assert u[0] > 0.01  # brakes along the outward normal (+x)
    assert f.active_log == [False, True] and f.interaction_window() == (0.0, 0.0)
    assert f.n_solves == 2 and len(f.solve_times) == 2 and f.mean_solve_time_s > 0


def test_qp_is_set_up_once(monkeypatch):
    calls = []
    real_setup = osqp.OSQP.setup

    def counting_setup(self, *a, **k):
        calls.append(1)
        return real_setup(self, *a, **k)

    monkeypatch.setattr(osqp.OSQP, "setup", counting_setup)
    f = CBFSafetyFilter(LQR, [SphereObstacle(CENTER, RADIUS)], A, B, DT, ALPHA1, ALPHA2,
                        u_max=1.0, solver="osqp")
    qp = f._qp
    x = np.r_[CENTER + [8.0, 1.0, 0.5], -1.0, 0.0, 0.0]
    for k in range(50):
        x = AD @ x + BD @ f(x, k * DT)
    assert len(calls) == 1 and f._qp is qp and f.n_solves == 50


# ---------------------------------------------------------------- one-step safety (property)
# Sampled states are restricted to the HOCBF's forward-invariant set {h >= 0, psi1 >= 0}
# (psi1 = h_dot + alpha1 h): outside it the chaser is closing faster than the chosen alpha1
# allows, and no controller with bounded rate can be promised to stay out (with u_max, a state
# near the sphere moving at it quickly cannot brake in time at all). Inside it the condition
# psi2 >= 0 gives h(t) >= h(0) exp(-alpha1 t) in continuous time.
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(e=unit, gap=st.floats(0.0, 6.0), v=st.tuples(*[st.floats(-2, 2)] * 3),
       u_nom=st.tuples(*[st.floats(-1, 1)] * 3), ov=st.tuples(*[st.floats(-0.3, 0.3)] * 3),
       t=st.floats(0, 100))
def test_one_step_never_enters_keep_out(e, gap, v, u_nom, ov, t):
    ob = SphereObstacle(CENTER, RADIUS, velocity=ov)
    f = CBFSafetyFilter(const(u_nom), [ob], A, B, DT, ALPHA1, ALPHA2, margin=MARGIN)
    x = np.r_[ob.position(t) + (RADIUS + MARGIN + gap) * e / np.linalg.norm(e), v]
    h, psi1 = f.barrier_values(x, t)[0]
    assume(h >= 0 and psi1 >= 0)
    u = f(x, t)
    x1 = AD @ x + BD @ u
    dist = np.linalg.norm(x1[:3] - ob.position(t + DT))
    assert f.qp_failures == 0
    assert dist >= RADIUS  # the true keep-out sphere
    assert dist >= RADIUS + MARGIN - 1e-6  # and the barrier's own sphere up to O(dt^3)


# With |u_i| <= 0.1 m/s^2 the QP stays feasible here: psi2 >= 0 asks for
# d_hat.u >= |drift| + alpha1^2 h / (2|d|) - |w|^2 / |d| once psi1 >= 0 (d.w >= -alpha1 h / 2),
# below 0.045 m/s^2 for |d| <= R + 4 m and |v| <= 0.3 m/s, while the box offers d_hat.u up to
# u_max = 0.1. Farther out or faster, a bounded chaser may be unrecoverable.
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(e=unit, gap=st.floats(0.0, 4.0), v=st.tuples(*[st.floats(-0.17, 0.17)] * 3),
       u_nom=st.tuples(*[st.floats(-0.1, 0.1)] * 3))
def test_one_step_safe_with_input_bounds(e, gap, v, u_nom):
    ob = SphereObstacle(CENTER, RADIUS)
    f = CBFSafetyFilter(const(u_nom), [ob], A, B, DT, ALPHA1, ALPHA2, u_max=0.1,
                        margin=MARGIN)
    x = np.r_[CENTER + (RADIUS + MARGIN + gap) * e / np.linalg.norm(e), v]
    assume(np.all(f.barrier_values(x, 0.0) >= 0))
    u = f(x, 0.0)
    assert f.qp_failures == 0
    assert np.all(np.abs(u) <= 0.1 + 1e-6)
    x1 = AD @ x + BD @ u
    assert np.linalg.norm(x1[:3] - CENTER) >= RADIUS


# ---------------------------------------------------------------- fallback
def test_infeasible_qp_returns_max_braking_fallback():
    # 2 m/s straight at the sphere from 10 m (psi2 = -4.6 m^2/s^2 at u = 0) with at most
    # 1e-3 m/s^2, which can raise psi2 by only 0.02: infeasible
    f = CBFSafetyFilter(const([-0.001, 0, 0]), [SphereObstacle(CENTER, RADIUS)], A, B, DT,
                        ALPHA1, ALPHA2, u_max=1e-3)
    x = np.r_[CENTER + [10.0, 0.0, 0.0], -2.0, 0.0, 0.0]
    u = f(x, 0.0)  # must not raise
    assert f.qp_failures == 1 and f.n_solves == 1
    np.testing.assert_allclose(u, [1e-3, 0.0, 0.0], atol=1e-12)  # full thrust outward
    assert f.active_log == [True]


@pytest.mark.parametrize("solver", ["osqp", "clarabel"])
def test_contradictory_constraints_fall_back(solver):
    # two spheres squeezing the chaser from both sides, both closing: no u satisfies both
    obs = [SphereObstacle([-3.2, 0, 0], 3.0, velocity=[1.0, 0, 0]),
           SphereObstacle([3.2, 0, 0], 3.0, velocity=[-1.0, 0, 0])]
    f = CBFSafetyFilter(const([0, 0, 0]), obs, A, B, DT, ALPHA1, ALPHA2, solver=solver)
    x = np.zeros(6)
    u = f(x, 0.0)
    assert f.qp_failures == 1
    # fallback without u_max: u_nom projected on the most violated half-space
    G, fv, _ = f._rows(x, 0.0)
    j = int(np.argmin(fv / np.linalg.norm(G, axis=1)))
    assert G[j] @ u >= -fv[j] - 1e-9


def test_mocked_solver_failure_status_returns_fallback():
    ob = SphereObstacle(CENTER, RADIUS)
    f = CBFSafetyFilter(const([-0.5, 0, 0]), [ob], A, B, DT, ALPHA1, ALPHA2, u_max=0.2,
                        solver="osqp")

    class FailingQP:
        def update(self, **kwargs):
            pass

        def solve(self, raise_error=False):
            info = SimpleNamespace(status="maximum iterations reached",
                                   status_val=osqp.SolverStatus.OSQP_MAX_ITER_REACHED)
            return SimpleNamespace(x=np.full(3, np.nan), info=info)

    f._qp = FailingQP()
    x = np.r_[CENTER + [5.0, 0.0, 0.0], -1.0, 0.0, 0.0]
    u = f(x, 0.0)
    assert f.qp_failures == 1 and "maximum iterations" in f.last_status
    np.testing.assert_allclose(u, [0.2, 0.0, 0.0])

    class RaisingQP(FailingQP):
        def solve(self, raise_error=False):
            raise RuntimeError("solver crashed")

    f._qp = RaisingQP()
    u = f(x, 0.1)
    assert f.qp_failures == 2 and "crashed" in f.last_status
    np.testing.assert_allclose(u, [0.2, 0.0, 0.0])


def test_solution_violating_constraints_is_rejected():
    f = CBFSafetyFilter(const([-0.5, 0, 0]), [SphereObstacle(CENTER, RADIUS)], A, B, DT,
                        ALPHA1, ALPHA2, solver="osqp")

    class WrongQP:
        def update(self, **kwargs):
            pass

        def solve(self, raise_error=False):
            info = SimpleNamespace(status="solved", status_val=osqp.SolverStatus.OSQP_SOLVED)
            return SimpleNamespace(x=np.array([-0.5, 0.0, 0.0]), info=info)  # = u_nom

    f._qp = WrongQP()
    x = np.r_[CENTER + [5.0, 0.0, 0.0], -1.0, 0.0, 0.0]
    u = f(x, 0.0)
    assert f.qp_failures == 1
    G, fv, _ = f._rows(x, 0.0)
    assert G[0] @ u >= -fv[0] - 1e-9


# ---------------------------------------------------------------- solvers agree
def test_osqp_and_clarabel_agree():
    ob = SphereObstacle(CENTER, RADIUS, velocity=[0.05, 0, 0])
    rng = np.random.default_rng(3)
    fo = CBFSafetyFilter(LQR, [ob], A, B, DT, ALPHA1, ALPHA2, u_max=0.5, solver="osqp")
    fc = CBFSafetyFilter(LQR, [ob], A, B, DT, ALPHA1, ALPHA2, u_max=0.5, solver="clarabel")
    for _ in range(40):
        e = rng.normal(size=3)
        x = np.r_[CENTER + (RADIUS + 1 + 5 * rng.random()) * e / np.linalg.norm(e),
                  rng.uniform(-1, 1, 3)]
        np.testing.assert_allclose(fo(x, 1.0), fc(x, 1.0), atol=1e-5)
    assert fo.qp_failures == fc.qp_failures == 0
    assert any(fo.active_log)


# ---------------------------------------------------------------- closed form, one sphere
# The closed form (projection; with a box, the multiplier found on the breakpoints of
# clip(u_nom + lambda g)) against OSQP on random states, static, linear and CW-drifting
# spheres, with and without a box: the same u, and the same infeasible cases.
@settings(max_examples=200, deadline=None)
@given(e=unit, gap=st.floats(-1.0, 8.0), v=st.tuples(*[st.floats(-2, 2)] * 3),
       u_nom=st.tuples(*[st.floats(-1, 1)] * 3), ov=st.tuples(*[st.floats(-0.3, 0.3)] * 3),
       t=st.floats(0, 100), u_max=st.one_of(st.none(), st.floats(0.005, 1.0)),
       motion=st.sampled_from(["linear", "cw"]))
def test_closed_form_solves_the_qp_as_osqp(e, gap, v, u_nom, ov, t, u_max, motion):
    ob = SphereObstacle(CENTER, RADIUS, velocity=ov, motion=motion)
    x = np.r_[ob.position(t) + (RADIUS + gap) * e / np.linalg.norm(e), v]
    kw = dict(u_max=u_max, margin=0.3)
    fo = CBFSafetyFilter(const(u_nom), [ob], A, B, DT, ALPHA1, ALPHA2, solver="osqp", **kw)
    fc = CBFSafetyFilter(const(u_nom), [ob], A, B, DT, ALPHA1, ALPHA2, solver="closed-form",
                         **kw)
    uo, uc = fo(x, t), fc(x, t)
    G, f, _ = fo._rows(x, t)
    g, lo = G[0] / np.linalg.norm(G[0]), -f[0] / np.linalg.norm(G[0])
    if fo.qp_failures != fc.qp_failures:  # only on the edge of feasibility
        assert u_max is not None and abs(u_max * np.abs(g).sum() - lo) < 1e-6
        return
    np.testing.assert_allclose(uc, uo, atol=1e-6)
    if fc.qp_failures == 0:  # KKT: feasible, u = clip(u_nom + lam g), lam >= 0, complementary
        assert g @ uc >= lo - 1e-9
        un = np.asarray(u_nom)
        lam = 0.0 if g @ np.clip(un, -(u_max or np.inf), u_max or np.inf) >= lo else None
        if lam is None:
            assert abs(g @ uc - lo) < 1e-9
            free = np.abs(uc) < (u_max or np.inf) - 1e-12
            if free.any() and np.any(g[free] != 0):
                i = np.flatnonzero(free & (g != 0))[0]
                assert (uc[i] - un[i]) / g[i] >= -1e-12


def test_closed_form_rollout_is_the_loop_of_calls():
    ob = SphereObstacle(**MOVING)
    for u_max in (None, 0.01):
        fo = CBFSafetyFilter(LQR, [ob], A, B, DT, ALPHA1, ALPHA2, u_max=u_max, margin=0.5)
        fc = CBFSafetyFilter(LQR, [ob], A, B, DT, ALPHA1, ALPHA2, u_max=u_max, margin=0.5,
                             solver="closed-form")
        xo, uo = fo.rollout(X0, AD, BD, 7000)  # OSQP, a call per step
        xc, uc = fc.rollout(X0, AD, BD, 7000)  # compiled
        np.testing.assert_allclose(uc, uo, atol=1e-7)
        np.testing.assert_allclose(xc, xo, atol=1e-5)
        assert fc.active_log == fo.active_log and fc.t_log == fo.t_log
        assert fc.qp_failures == fo.qp_failures and fc.n_solves == fo.n_solves == 7000
        assert any(fc.active_log)


@pytest.mark.parametrize("solver", ["osqp", "clarabel"])
def test_qp_rollout_is_the_loop_of_calls_bit_for_bit(solver):
    """A QP solver's rollout skips what a call re-derives (argument checks, the nominal's
    dispatch, each centre on its own): the same u, states, logs and solver state as calls."""
    obs = [SphereObstacle(**MOVING), SphereObstacle([30.0, 14.0, -3.0], 2.0)]  # two spheres
    for u_max in (None, 0.004):  # the box binds: fallbacks and box rows
        fast, calls = (CBFSafetyFilter(LQR, obs, A, B, DT, ALPHA1, ALPHA2, u_max=u_max,
                                       margin=0.5, solver=solver) for _ in range(2))
        xs, us = fast.rollout(X0, AD, BD, 4000)
        xc = np.empty_like(xs)
        xc[0] = X0
        uc = np.empty_like(us)
        for k in range(4000):
            uc[k] = calls(xc[k], k * DT)
            xc[k + 1] = AD @ xc[k] + BD @ uc[k]
        np.testing.assert_array_equal(us, uc)
        np.testing.assert_array_equal(xs, xc)
        assert fast.active_log == calls.active_log and fast.t_log == calls.t_log
        assert (fast.qp_failures, fast.n_solves) == (calls.qp_failures, calls.n_solves)
        assert any(fast.active_log)
        np.testing.assert_array_equal(fast(xs[-1], 40.0), calls(xs[-1], 40.0))  # solver state
    assert fast.qp_failures > 0  # the tight box made the fallback act


def test_osqp_called_directly_is_osqp_through_its_interface():
    obs = [SphereObstacle(**MOVING)]
    for u_max in (None, 0.004):
        direct, interface = (CBFSafetyFilter(LQR, obs, A, B, DT, ALPHA1, ALPHA2, u_max=u_max,
                                             margin=0.5, solver="osqp") for _ in range(2))
        assert direct._osqp_ext is not None  # osqp 1.x: its compiled solver
        interface._osqp_ext = None  # OSQP.update and OSQP.solve
        xd, ud = direct.rollout(X0, AD, BD, 4000)
        xi, ui = interface.rollout(X0, AD, BD, 4000)
        np.testing.assert_array_equal(ud, ui)
        np.testing.assert_array_equal(xd, xi)
        assert direct.active_log == interface.active_log and any(direct.active_log)
        assert direct.qp_failures == interface.qp_failures
        assert direct.last_status == interface.last_status


def test_qp_rollout_stops_on_a_non_finite_state():
    f = CBFSafetyFilter(LQR, [SphereObstacle(**MOVING)], A, B, DT, ALPHA1, ALPHA2, solver="osqp")
    bad = AD.copy()
    bad[0, 0] = np.inf
    with pytest.raises(NeuroedgeError, match="x contains NaN or inf"):
        f.rollout(X0, bad, BD, 10)


def test_closed_form_takes_one_sphere_only():
    with pytest.raises(NeuroedgeError, match="one sphere"):
        CBFSafetyFilter(LQR, [SphereObstacle(CENTER, RADIUS), SphereObstacle(-CENTER, RADIUS)],
                        A, B, DT, ALPHA1, ALPHA2, solver="closed-form")


# ---------------------------------------------------------------- a rollout shared between runs
def _moving_osqp():
    return CBFSafetyFilter(LQR, [SphereObstacle(**MOVING)], A, B, DT, ALPHA1, ALPHA2,
                           solver="osqp", margin=0.5)


def _same_logs(a, b):
    """Two log_state() dicts are equal (``last_u_nom`` an array)."""
    return a.keys() == b.keys() and all(
        np.array_equal(a[k], b[k]) if k == "last_u_nom" else a[k] == b[k] for k in a)


def test_adopted_rollout_stands_where_the_rollout_left_the_filter():
    n = 3000  # 30 s: the filter acts from about 19 s
    ran = _moving_osqp()
    xs, _ = ran.rollout(X0, AD, BD, n)
    logs = ran.log_state()
    assert sum(logs["active_log"]) > 100 and logs["n_solves"] == n
    took, fresh = _moving_osqp(), _moving_osqp()
    took.adopt_rollout(logs, X0, AD, BD, n)
    fresh.adopt_rollout(logs, X0, AD, BD, n)
    fresh._replay = None  # the logs without the replay of the solver's warm start
    assert _same_logs(took.log_state(), logs)
    assert took.interaction_window() == ran.interaction_window()
    # later calls (a measured-mode cloud, a rehearsal): bit for bit those of the filter that
    # ran the rollout, because the rollout is replayed first; without it OSQP's warm start
    # differs and so do most of the solutions (in the last digits)
    differ = 0
    for k in range(50):
        x, t = xs[-1] + 0.01 * k, (n + k) * DT
        u = ran(x, t)
        np.testing.assert_array_equal(took(x, t), u)
        differ += not np.array_equal(fresh(x, t), u)
    assert differ > 10
    assert took.log_state()["active_log"] == ran.log_state()["active_log"]
    assert took.n_solves == ran.n_solves == n + 50


def test_reference_key_names_only_an_unused_filter_with_an_lqr_nominal():
    f = _moving_osqp()
    assert f.reference_key() is not None
    f(X0, 0.0)
    assert f.reference_key() is None  # its solver carries that call
    with pytest.raises(NeuroedgeError, match="not been called"):
        f.adopt_rollout(_moving_osqp().log_state(), X0, AD, BD, 1)
    assert CBFSafetyFilter(lambda x, t: LQR(x, t), [SphereObstacle(**MOVING)], A, B, DT,
                           ALPHA1, ALPHA2).reference_key() is None


def test_cloud_uses_a_shared_reference_only_when_it_is_its_own():
    from neuroedge.link.cloud import CloudService

    n = 2500
    first = CloudService(_moving_osqp(), AD, BD, X0, DT, n)
    assert not first.reused and first.shared is not None
    same = _moving_osqp()
    same.rollout = None  # a reused reference does not run the loop
    c = CloudService(same, AD, BD, X0, DT, n, shared=first.shared)
    assert c.reused
    np.testing.assert_array_equal(c.x_ref, first.x_ref)
    np.testing.assert_array_equal(c.u_ref, first.u_ref)
    assert _same_logs(same.log_state(), first.shared.policy_logs)
    # anything else is refused: computed here, as without a shared reference
    def other_alpha():
        return CBFSafetyFilter(LQR, [SphereObstacle(**MOVING)], A, B, DT, ALPHA1 * 1.01,
                               ALPHA2, solver="osqp", margin=0.5)

    other_x0 = X0.copy()
    other_x0[0] = np.nextafter(X0[0], np.inf)
    for make, x0, steps in [(other_alpha, X0, n), (_moving_osqp, other_x0, n),
                            (_moving_osqp, X0, n - 1), (lambda: LQR, X0, n)]:
        c = CloudService(make(), AD, BD, x0, DT, steps, shared=first.shared)
        assert not c.reused
        if make() is LQR:  # an LQR cloud names its loop: its own, not the filter's
            assert c.shared is not None and c.shared.digest != first.shared.digest
        alone = CloudService(make(), AD, BD, x0, DT, steps)
        np.testing.assert_array_equal(c.x_ref, alone.x_ref)
        np.testing.assert_array_equal(c.u_ref, alone.u_ref)


# ---------------------------------------------------------------- closed-loop rendezvous
def test_rendezvous_static_obstacle_on_nominal_path():
    ob = SphereObstacle(**STATIC)
    nominal = closed_loop(LQR, 36000)
    assert np.min(np.linalg.norm(nominal[:, :3] - ob.center, axis=1)) < ob.radius  # on the path
    f = CBFSafetyFilter(LQR, [ob], A, B, DT, ALPHA1, ALPHA2, margin=0.0)
    xs = closed_loop(f, 36000)
    dist = np.linalg.norm(xs[:, :3] - ob.center, axis=1)
    assert dist.min() >= ob.radius
    assert np.linalg.norm(xs[-1, :3]) < 0.1 and np.linalg.norm(xs[-1, 3:]) < 0.01
    assert f.qp_failures == 0 and f.n_solves == 36000
    t0, t1 = f.interaction_window()
    assert abs(t0 - 22.5) < 1.0 and abs(t1 - 62.0) < 1.0


def test_rendezvous_moving_obstacle_crossing_path():
    ob = SphereObstacle(**MOVING)
    f = CBFSafetyFilter(LQR, [ob], A, B, DT, ALPHA1, ALPHA2)
    xs = closed_loop(f, 36000)
    centers = ob.center + np.outer(np.arange(36001) * DT, ob.velocity)
    assert np.linalg.norm(xs[:, :3] - centers, axis=1).min() >= ob.radius
    assert np.linalg.norm(xs[-1, :3]) < 0.1
    assert f.qp_failures == 0
    t0, t1 = f.interaction_window()
    assert abs(t0 - 19.0) < 1.0 and abs(t1 - 72.0) < 1.0


# ---------------------------------------------------------------- potential field
def test_potential_field_pushes_radially_inside_influence_only():
    ob = SphereObstacle([0, 0, 0], 2.0)
    ctl = PotentialFieldController(const([0.01, 0, 0]), [ob], gain=0.5, influence_radius=3.0)
    np.testing.assert_allclose(ctl(np.r_[10.0, 0, 0, 0, 0, 0], 0.0), [0.01, 0, 0])
    u = ctl(np.r_[0, 3.0, 0, 0, 0, 0], 1.0)  # rho = 1
    np.testing.assert_allclose(u, [0.01, 0.5 * (1 - 1 / 3), 0])
    assert ctl.active_log == [False, True] and ctl.interaction_window() == (1.0, 1.0)
    clipped = PotentialFieldController(const([0, 0, 0]), ob, gain=0.5, influence_radius=3.0,
                                       u_max=0.05)
    assert np.all(np.abs(clipped(np.r_[0, 0, 2.001, 0, 0, 0], 0.0)) <= 0.05)
    with pytest.raises(NeuroedgeError, match="influence_radius"):
        PotentialFieldController(LQR, [ob], gain=1.0, influence_radius=0.0)
    with pytest.raises(NeuroedgeError, match="gain"):
        PotentialFieldController(LQR, [ob], gain=-1.0, influence_radius=1.0)


# -------------------------------------------------- auto: the closed form where it applies
@pytest.mark.parametrize("name", ["rendezvous-static", "rendezvous-moving"])
def test_closed_form_is_osqp_state_by_state_on_the_obstacle_scenarios(name):
    """The cloud's reference of each obstacle scenario (36,000 steps of the filtered LQR on
    the cloud's model), through OSQP and through the compiled closed form: the same states to
    1e-6 m and 1e-6 m/s, the same u to OSQP's tolerance (eps 1e-9, so 1e-7 here), the filter
    active at the same steps, no fallback. ``auto`` (the scenarios' solver) is the closed
    form."""
    from neuroedge.config.scenario import load_scenario
    from neuroedge.sim.assembly import assemble

    runs = {}
    for solver in ("osqp", "closed-form", "auto"):
        system = assemble(load_scenario(name, {"controller.solver": solver}))
        f, model = system.policy, system.cloud_model
        xs, us = f.rollout(system.x0, model.Ad, model.Bd, 36000)
        runs[solver] = xs, us, np.array(f.active_log), f.qp_failures, f.solver
    (xo, uo, ao, fo, _), (xc, uc, ac, fc, _) = runs["osqp"], runs["closed-form"]
    assert fo == fc == 0 and ao.any() and np.array_equal(ao, ac)
    np.testing.assert_allclose(xc[:, :3], xo[:, :3], rtol=0, atol=1e-6)
    np.testing.assert_allclose(xc[:, 3:], xo[:, 3:], rtol=0, atol=1e-6)
    np.testing.assert_allclose(uc, uo, rtol=0, atol=1e-7)
    xa, ua, _, _, solver = runs["auto"]
    assert solver == "closed-form" and np.array_equal(xa, xc) and np.array_equal(ua, uc)


def test_auto_takes_osqp_for_more_than_one_sphere():
    one = CBFSafetyFilter(LQR, [SphereObstacle(**STATIC)], A, B, DT, ALPHA1, ALPHA2)
    two = CBFSafetyFilter(LQR, [SphereObstacle(**STATIC), SphereObstacle(**MOVING)], A, B, DT,
                          ALPHA1, ALPHA2)
    assert (one.solver, two.solver) == ("closed-form", "osqp")
    x = np.array([20.0, 8.0, -2.0, -1.0, -0.5, 0.1])
    u = CBFSafetyFilter(LQR, [SphereObstacle(**STATIC)], A, B, DT, ALPHA1, ALPHA2,
                        solver="osqp")(x, 0.0)
    np.testing.assert_allclose(one(x, 0.0), u, atol=1e-7)
