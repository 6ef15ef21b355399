"""The edge's obstacle sensor: range, rate, noise, constant-velocity tracks."""

import numpy as np
import pytest

import neuroedge as ne
from neuroedge.control.obstacles import SphereObstacle
from neuroedge.control.sensor import ObstacleSensor, SensorParams, obstacle_features
from neuroedge.errors import NeuroedgeError

DT = 0.01


def state(p, v=(0.0, 0.0, 0.0)):
    return np.concatenate([np.asarray(p, float), np.asarray(v, float)])


def test_range_and_rate():
    ob = SphereObstacle([0.0, 0.0, 0.0], 2.0)
    s = ObstacleSensor(SensorParams(range_m=50.0, rate_hz=10.0), [ob], DT)
    assert s.period == 10
    assert s.update(0, state([60.0, 0, 0]))
    assert s.active_tracks() == []  # beyond 50 m
    for n in range(1, 10):
        assert not s.update(n, state([40.0, 0, 0]))  # not a sample step
    assert s.active_tracks() == []
    assert s.update(10, state([40.0, 0, 0]))
    assert len(s.active_tracks()) == 1 and s.active_tracks()[0].radius == 2.0
    s.update(20, state([51.0, 0, 0]))  # out of range again: track dropped
    assert s.active_tracks() == [] and s.samples == 3 and s.detections == 1


def test_noise_free_track_of_a_moving_obstacle_is_exact_between_samples():
    ob = SphereObstacle([5.0, -3.0, 1.0], 1.0, velocity=[0.2, 0.1, -0.05])
    s = ObstacleSensor(SensorParams(noise_pos_m=0.0, noise_vel_mps=0.0, rate_hz=1.0), [ob], DT)
    x = state([20.0, 4.0, -2.0], [-0.5, 0.1, 0.0])
    s.update(0, x)
    tr = s.active_tracks()[0]
    t = 0.73
    p = x[:3] + x[3:] * t
    d, w = tr.relative(p, x[3:], t)
    np.testing.assert_allclose(d, p - ob.position(t), atol=1e-12)
    np.testing.assert_allclose(w, x[3:] - ob.state(t)[3:], atol=1e-12)


def test_noise_has_the_documented_standard_deviation():
    ob = SphereObstacle([0.0, 0.0, 0.0], 1.0)
    sp = SensorParams(noise_pos_m=0.05, noise_vel_mps=0.01, rate_hz=100.0)
    s = ObstacleSensor(sp, [ob], DT, seed=3)
    x = state([10.0, 0, 0], [0.1, 0, 0])
    err_d, err_w = [], []
    for n in range(4000):
        s.update(n, x)
        tr = s.active_tracks()[0]
        err_d.append(tr.center - ob.position(0.0))
        err_w.append(tr.velocity)
    err_d, err_w = np.array(err_d), np.array(err_w)
    # 12,000 draws per quantity: the sample std is within 3 % of sigma (about 5 standard errors)
    assert np.std(err_d) == pytest.approx(0.05, rel=0.03)
    assert np.std(err_w) == pytest.approx(0.01, rel=0.03)
    assert abs(np.mean(err_d)) < 0.005


def test_features_of_the_nearest_obstacle():
    obs = [SphereObstacle([10.0, 0, 0], 1.0), SphereObstacle([0, 5.0, 0], 2.0)]
    s = ObstacleSensor(SensorParams(noise_pos_m=0.0, noise_vel_mps=0.0), obs, DT)
    x = state([0.0, 0, 0], [1.0, 0, 0])
    out = np.empty(6)
    s.features(x, 0.0, 10.0, 2.0, out)
    assert not out.any()  # nothing tracked yet
    s.update(0, x)
    s.features(x, 0.0, 10.0, 2.0, out)
    g = np.exp(-(5.0 - 2.0) / 10.0)  # clearance 3 m of the second, 9 m of the first
    np.testing.assert_allclose(out, [0.0, -g, 0.0, 0.5 * g, 0.0, 0.0])
    # at or inside the surface the weight is one
    f = obstacle_features(np.array([[0.0, 0.0, -1.5]]), np.zeros((1, 3)), 2.0, 10.0, 1.0)
    np.testing.assert_allclose(f, [[0, 0, -1.0, 0, 0, 0]])


@pytest.mark.parametrize("kw, name", [(dict(range_m=0.0), "range_m"),
                                      (dict(rate_hz=-1.0), "rate_hz"),
                                      (dict(noise_pos_m=-0.1), "noise_pos_m"),
                                      (dict(noise_vel_mps=float("nan")), "noise_vel_mps")])
def test_bad_parameters_name_the_field(kw, name):
    with pytest.raises(NeuroedgeError, match=f"sensor.{name}"):
        SensorParams(**kw)


def test_learned_avoidance_feeds_the_features_to_the_basis():
    """sensor.features: the network's basis input is x then the 6 obstacle features, and the
    rehearsal episodes carry an obstacle each (6 + 6 + 3 numbers per message)."""
    import neuroedge as ne

    ov = {"sensor.features": True, "sensor.range_m": 100.0, "teaching.episodes": 2,
          "teaching.episode_duration": 10.0, "simulation.duration": 5.0,
          "link.schedule": "teach:5.0"}
    res = ne.run("rendezvous-static-autonomy", overrides=ov, compare_free=False)
    s = res.summary
    assert s["obstacle_features"] and s["rehearsal_obstacles"] == 2
    assert res.records.obs.shape == (501, 12)
    feats = res.records.obs[:-1, 6:]
    np.testing.assert_array_equal(res.records.obs[:-1, :6], res.records.x[:-1])
    assert np.abs(feats).max() > 0  # the obstacle is 68 m away at the start
    g = np.linalg.norm(feats[:, :3], axis=1)  # exp(-clearance / 10 m), growing on approach
    assert 0 < g[0] < g[-1] < 1
    plain = ne.run("rendezvous-static-autonomy", overrides={
        k: v for k, v in ov.items() if k != "sensor.features"}, compare_free=False).summary
    # a rehearsal message carries 15 numbers instead of 9
    assert s["bytes_down"] > plain["bytes_down"]


def test_conventional_count_includes_the_six_feature_inputs():
    # the state basis W_x^T z costs nx * Nb MACs per control step: 6 more with the features
    ov = {"simulation.duration": 2.0, "teaching.episodes": 2}
    plain = ne.run("rendezvous-static-autonomy", overrides=ov, compare_free=False).summary
    feat = ne.run("rendezvous-static-autonomy", overrides={**ov, "sensor.features": True},
                  compare_free=False).summary
    nb, steps, reh_steps = 50, 200, 2 * 6000
    assert feat["conventional_macs_live"] - plain["conventional_macs_live"] == steps * 6 * nb
    assert (feat["conventional_macs_rehearsal"] - plain["conventional_macs_rehearsal"]
            == reh_steps * 6 * nb)


def test_feature_gate_keeps_the_features_only_while_closing():
    d = np.array([[5.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
    w = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.3, 0.0]])  # closing, away, beside
    plain = obstacle_features(d, w, 3.0, 10.0, 1.0)
    gated = obstacle_features(d, w, 3.0, 10.0, 1.0, gate=True)
    np.testing.assert_array_equal(gated[0], plain[0])
    assert np.all(plain[1:, 0] > 0) and not np.any(gated[1:])
    np.testing.assert_allclose(plain[0, :3], [np.exp(-0.2), 0, 0])
