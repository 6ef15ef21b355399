"""The edge shield: closed form against OSQP and SciPy, the keep-out kept, counted energy."""

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

import neuroedge as ne
from neuroedge.control.lqr import LQRController
from neuroedge.control.obstacles import SphereObstacle
from neuroedge.control.sensor import ObstacleSensor, SensorParams, Track
from neuroedge.control.shield import EdgeShield, ShieldParams
from neuroedge.energy import EnergyModel
from neuroedge.errors import NeuroedgeError
from neuroedge.plants.cw import CWPlant, cw_matrices, mean_motion
from neuroedge.plants.lti import zoh

A, B = cw_matrices(mean_motion())
DT = 0.01
AD, BD = zoh(A, B, DT)
X0 = np.array([70.0, 30.0, -5.0, -1.7, -0.9, 0.25])
LQR = LQRController(A, B, 1e-6 * np.eye(6), np.eye(3))
STEPS = 10_000  # 100 s: the approach, where the static and moving obstacles of the seed sit


def _nominal_path(steps=STEPS):
    x = np.empty((steps + 1, 6))
    x[0] = X0
    for k in range(steps):
        x[k + 1] = AD @ x[k] + BD @ LQR(x[k], k * DT)
    return x


PATH = _nominal_path()


def fly(ob, shield=True, steps=STEPS, sensor=None, params=None, seed=0):
    """An obstacle-blind edge (the nominal LQR u stands in for u_hat) through the shield."""
    plant = CWPlant(dt=DT, x0=X0)
    sens = ObstacleSensor(sensor or SensorParams(), [ob], DT, seed)
    sh = EdgeShield(params or ShieldParams(), A, B, DT)
    clear = np.empty(steps + 1)
    first = None  # h with the true geometry (inflated radius) at the first sensed step
    for k in range(steps):
        x = plant.state
        t = k * DT
        clear[k] = ob.distance(x[:3], t) - ob.radius
        sens.update(k, x)
        tracks = sens.active_tracks()
        if tracks and first is None:
            d = x[:3] - ob.position(t)
            first = d @ d - (ob.radius + sh.params.margin) ** 2
        u = LQR(x, t)
        if shield:
            u = sh(x, t, u, tracks)
        plant.step(u)
    clear[-1] = ob.distance(plant.state[:3], steps * DT) - ob.radius
    return clear, sh, first


def random_track(rng):
    return Track(rng.uniform(-20, 20, 3), rng.uniform(-0.3, 0.3, 3), rng.uniform(1, 6), 0.0)


# ---------------------------------------------------------------- the filter itself
@pytest.mark.parametrize("seed", range(6))
def test_projection_matches_osqp_and_scipy(seed):
    rng = np.random.default_rng(seed)
    x = np.concatenate([rng.uniform(-20, 20, 3), rng.uniform(-2, 2, 3)])
    tr = random_track(rng)
    u_hat = rng.normal(0, 0.05, 3)
    proj = EdgeShield(ShieldParams(method="projection"), A, B, DT)
    qp = EdgeShield(ShieldParams(method="osqp"), A, B, DT)
    u_p = proj(x, 0.5, u_hat, [tr])
    u_q = qp(x, 0.5, u_hat, [tr])
    G, f, _ = proj.rows(x, 0.5, [tr])
    ref = minimize(lambda v: np.sum((v - u_hat) ** 2), u_hat, jac=lambda v: 2 * (v - u_hat),
                   constraints=[{"type": "ineq", "fun": lambda v: G[0] @ v + f[0],
                                 "jac": lambda v: G[0]}], method="SLSQP",
                   options={"ftol": 1e-14, "maxiter": 200})
    assert ref.success
    np.testing.assert_allclose(u_p, ref.x, atol=1e-7)
    np.testing.assert_allclose(u_q, ref.x, atol=1e-6)
    assert G[0] @ u_p + f[0] >= -1e-9


def test_inactive_far_from_the_obstacle_and_without_tracks():
    sh = EdgeShield(ShieldParams(), A, B, DT)
    u = np.array([0.01, -0.02, 0.003])
    far = Track(np.array([1000.0, 0, 0]), np.zeros(3), 3.0, 0.0)
    np.testing.assert_array_equal(sh(X0, 0.0, u, [far]), u)
    np.testing.assert_array_equal(sh(X0, 0.0, u, []), u)
    assert sh.interventions == 0 and sh.calls == 2


def test_box_is_honoured_and_infeasible_braking_is_counted():
    # heading at 2 m/s straight at a sphere 6 m away with 1e-3 m/s^2 of thrust: no u helps
    sh = EdgeShield(ShieldParams(u_max=1e-3), A, B, DT)
    x = np.array([6.0, 0, 0, -2.0, 0, 0])
    tr = Track(np.zeros(3), np.zeros(3), 3.0, 0.0)
    u = sh(x, 0.0, np.zeros(3), [tr])
    assert np.all(np.abs(u) <= 1e-3 + 1e-15) and sh.infeasible == 1
    np.testing.assert_allclose(u, [1e-3, 0, 0], atol=1e-15)  # full braking away


def test_counted_energy_is_priced_with_the_energy_model():
    sh = EdgeShield(ShieldParams(), A, B, DT)
    tr = Track(np.array([40.0, 20.0, 0.0]), np.zeros(3), 5.0, 0.0)
    sh(X0, 0.0, LQR(X0, 0.0), [tr])
    one = (sh.macs, sh.mults, sh.adds)
    assert sh.macs > 0 and sh.adds > 0
    sh(X0, 0.0, LQR(X0, 0.0), [tr, tr])
    assert sh.macs > 2 * one[0]  # a second track adds its own rows
    em = EnergyModel()
    assert sh.energy_pJ(em) == pytest.approx(sh.macs * 4.6 + sh.mults * 3.7 + sh.adds * 0.9)
    s = sh.summary(em)
    assert s["shield_calls"] == 2 and s["shield_energy_pJ"] == sh.energy_pJ(em)


@pytest.mark.parametrize("kw, name", [(dict(method="magic"), "method"),
                                      (dict(alpha1=0.0), "alpha1"),
                                      (dict(margin=-1.0), "margin"),
                                      (dict(u_max=0.0), "u_max"),
                                      (dict(max_tracks=0), "max_tracks"),
                                      (dict(enabled="yes"), "enabled")])
def test_bad_parameters_name_the_field(kw, name):
    with pytest.raises(NeuroedgeError, match=f"shield.{name}"):
        ShieldParams(**kw)


def test_shield_needs_relative_degree_two():
    with pytest.raises(NeuroedgeError, match="B rows 0-2"):
        EdgeShield(ShieldParams(), A, np.ones((6, 3)), DT)


# ---------------------------------------------------------------- the keep-out kept
def test_blind_edge_enters_and_the_shielded_one_does_not():
    ob = SphereObstacle(PATH[4000, :3] + [0.5, 0.0, 0.0], 4.0)  # on the path at t = 40 s
    clear_blind, _, _ = fly(ob, shield=False)
    clear, sh, _ = fly(ob)
    assert clear_blind.min() < -2.0  # the test can fail: the blind path goes through
    assert clear.min() >= 0.0 and sh.interventions > 0 and sh.infeasible == 0
    # the osqp method agrees
    clear_q, sh_q, _ = fly(ob, params=ShieldParams(method="osqp"))
    assert clear_q.min() >= 0.0
    assert clear_q.min() == pytest.approx(clear.min(), abs=1e-3)


@example(tau=2.0, radius=3.0, off=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), moving=False,
         seed=0)  # first seen 3.9 m away, closing at 1.9 m/s: avoided only by the faster rate
@example(tau=0.5, radius=4.0, off=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), moving=False,
         seed=0)  # the chaser starts inside the sphere: infeasible, entered
@settings(max_examples=20, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(tau=st.floats(0.0, 80.0), radius=st.floats(1.0, 6.0),
       off=st.tuples(*[st.floats(-0.5, 0.5)] * 3),
       vel=st.tuples(*[st.floats(-0.2, 0.2)] * 3), moving=st.booleans(),
       seed=st.integers(0, 100))
def test_property_random_obstacles_on_the_path(tau, radius, off, vel, moving, seed):
    """An obstacle anywhere on the chaser's path (static or crossing): the shielded edge never
    enters, unless the situation was infeasible from the start: the chaser already inside the
    (inflated) sphere when it first senses it. Obstacles first seen close and closing fast get
    a faster barrier rate (see neuroedge.control.shield) and are avoided."""
    k = int(round(tau / DT))
    v = np.array(vel) if moving else np.zeros(3)
    # the centre passes the path point at tau
    center = PATH[k, :3] + radius * np.array(off) - v * tau
    ob = SphereObstacle(center, radius, velocity=v)
    clear, sh, first = fly(ob, steps=STEPS, seed=seed)
    entered = bool(clear.min() < 0)
    if entered:
        assert first is not None and first < 0, (clear.min(), first)
    else:
        assert clear.min() >= 0


# ---------------------------------------------------------------- in the closed loop
def test_run_with_the_shield_keeps_the_seed_network_out():
    """The seed's network, blind after a cut at 20 s, enters the static keep-out sphere; with
    the edge shield on its output it does not (run summary, verdict, counted energy)."""
    ov = {"link.schedule": "cut:20", "simulation.duration": 100.0}
    blind = ne.run("rendezvous-static", overrides={**ov, "shield.enabled": False},
                   compare_free=False).summary
    res = ne.run("rendezvous-static", overrides={**ov, "shield.enabled": True},
                 compare_free=False)
    s = res.summary
    assert blind["keepout_entered_plant"] and blind["verdict"] == "keepout-entered"
    # not entered; the blind seed network still drifts off its path: "degraded", not "ok"
    assert not s["keepout_entered_plant"] and s["verdict"] == "degraded"
    assert s["min_obstacle_clearance_plant"] > 0
    assert s["shield_interventions"] > 0 and s["shield_energy_pJ"] > 0
    assert s["shield_calls"] == s["steps"]
    u_plant, u_app = res.dataset.u_plant.values, res.dataset.u_applied.values
    changed = np.max(np.abs(u_plant - u_app), axis=1) > 1e-7
    assert changed.sum() == s["shield_interventions"]


def test_run_reports_an_infeasible_start_as_keepout_entered():
    """An obstacle placed on the chaser at t = 0: no filter can help; the verdict says so."""
    ob = {"center": X0[:3].tolist(), "radius": 3.0}
    res = ne.run("rendezvous-static", overrides={
        "obstacles": [ob], "simulation.duration": 5.0, "shield.enabled": True},
        compare_free=False)
    assert res.summary["verdict"] == "keepout-entered"
    assert res.summary["min_obstacle_clearance_plant"] < 0


def test_frontpage_section_shows_the_blind_edge_entering_and_the_shielded_one_not(tmp_path):
    from neuroedge.studies.keepout import frontpage_section

    sec = frontpage_section(tmp_path, True)
    entered = {(r["scenario"], r["shield"]): r["entered"] for r in sec.rows}
    assert entered == {("rendezvous-static", "no shield"): "yes",
                       ("rendezvous-static", "projection"): "no",
                       ("rendezvous-moving", "no shield"): "yes",
                       ("rendezvous-moving", "projection"): "no"}
    assert all(p.is_file() for p in sec.figures.values())


def test_keepout_rows_verdicts():
    from neuroedge.studies.keepout import link_up_fraction, rows

    base = {"scenario": "s", "shield": True, "cloud": "measured", "link_duty_cycle": 0.5,
            "shield_interventions": 10, "shield_energy_pJ": 1.0, "verdict": "ok"}
    recs = [
        {**base, "fault": "a", "seed": 0, "link_up_fraction": 1.0,
         "keepout_entered_plant": False, "min_obstacle_clearance_plant": 0.5,
         "final_position_error_m": 0.1},
        {**base, "fault": "b", "seed": 0, "link_up_fraction": 0.9,
         "keepout_entered_plant": False, "min_obstacle_clearance_plant": 0.5,
         "final_position_error_m": 3.0},
        {**base, "fault": "c", "seed": 0, "link_up_fraction": 0.9,
         "keepout_entered_plant": True, "min_obstacle_clearance_plant": -0.1,
         "final_position_error_m": 0.1},
        {**base, "fault": "d", "seed": 0, "link_up_fraction": 0.4,
         "keepout_entered_plant": False, "min_obstacle_clearance_plant": 0.5,
         "final_position_error_m": 3.0},
    ]
    v = {r["fault"]: r["verdict"] for r in rows(recs)}
    assert v == {"a": "ok", "b": "target-missed", "c": "keepout-entered",
                 "d": "target-missed (link down > half)"}
    assert link_up_fraction({"link.loss": 0.5, "link.outages": [[10.0, 70.0]]}, 360.0) == \
        pytest.approx(0.5 * 300 / 360)


def test_cloud_killed_in_process_loses_its_session_and_the_edge_reopens():
    from neuroedge.studies.keepout import cloud_killed_link

    ov = {"link.schedule": "teach:8.0", "network.seed": 1}
    plain = ne.run("linear-autonomy", overrides=ov).summary
    killed = ne.run("linear-autonomy", overrides=ov, link=cloud_killed_link(1.0, 5.0)).summary
    assert plain["link_lost_events"] == 0 and plain["link_handshakes"] == 1
    # silent from 1 s: declared lost after the 3 s timeout, re-opened with the new cloud
    assert killed["link_lost_events"] == 1 and killed["link_handshakes"] == 2
    (t0, t1), = killed["link_lost_periods"]
    assert 0.9 <= t0 <= 1.0 + 1e-9 and 5.0 <= t1 < 5.5
    assert killed["messages_up"] > plain["messages_up"]  # HELLO retries into the void
    with pytest.raises(NeuroedgeError, match="come back"):
        cloud_killed_link(5.0, 1.0)


def test_a_keepout_sphere_around_the_start_or_the_target_is_warned_about():
    """A sphere around the target ran 'ok' with the final position error the cloud also had
    (46 m for radius 40); one around the start point ran without a word before the verdict."""
    import warnings

    from neuroedge.sim.runner import ConfigWarning

    for ob, want in (({"center": [0.0, 0.0, 0.0], "radius": 2.0}, "contains the origin"),
                     ({"center": [1.0, 0.0, 0.0], "radius": 2.0}, "contains the origin"),
                     ({"center": [0.0, -100.0, 0.0], "radius": 5.0}, "starts inside")):
        ov = {"obstacles": [ob], "simulation.duration": 0.5, "plant.x0": [0.0, -100.0, 0.0,
                                                                          0.0, 0.5, 0.0]}
        with warnings.catch_warnings(record=True) as got:
            warnings.simplefilter("always")
            s = ne.run("rendezvous-static", overrides=ov, compare_free=False).summary
        msgs = [str(w.message) for w in got if w.category is ConfigWarning]
        assert any(want in m for m in msgs), msgs
        assert any(want in m for m in s["warnings"])
    with warnings.catch_warnings(record=True) as got:  # the nominal sphere: not a word of it
        warnings.simplefilter("always")
        ne.run("rendezvous-static", overrides={"simulation.duration": 0.5}, compare_free=False)
    said = [str(w.message) for w in got if w.category is ConfigWarning]
    assert not [m for m in said if "sphere" in m or "origin" in m], said
    assert len(said) == 1 and "slowest time constant" in said[0]  # 0.5 s of a 44.7 s mode
