"""The Nengo PES peer (neuroedge.peers.nengo_pes): skipped when nengo is not installed."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("nengo")

import neuroedge as ne  # noqa: E402
from neuroedge import NeuroedgeError  # noqa: E402
from neuroedge.peers import run_pes  # noqa: E402


@pytest.fixture(scope="module")
def short():
    return ne.load_scenario("linear", {"simulation.duration": 2.0})


@pytest.fixture(scope="module")
def taught(short):
    return run_pes(short, seed=0)


def test_tracks_teacher_better_than_zero(taught, short):
    m = taught["metrics"]
    n = short.n_steps
    assert taught["u_hat"].shape == taught["u_teacher"].shape == (n, 1)
    assert taught["x"].shape == taught["x_ref"].shape == (n, 2)
    assert taught["t"].shape == (n,) and taught["x_final"].shape == (2,)
    np.testing.assert_allclose(taught["x"][0], [5.0, 2.0])
    # zero output would give a normalized error of exactly 1
    assert 0 < m["normalized_control_error"] < 1
    # the teacher is the cloud's LQR on the plant's measured state: u = -K x_plant
    K = ne.LQRController(np.array([[0, 1], [-2, 0]]), np.array([[0], [1]]), np.eye(2),
                         np.eye(1)).K
    np.testing.assert_allclose(taught["u_teacher"], -taught["x"] @ K.T, rtol=1e-12)
    assert m["messages_down"] == m["messages_up"] == n
    assert m["link_duty_cycle"] == 1.0
    assert "normalized_control_error_after_cut" not in m


def test_spike_counts_are_integers(taught):
    m = taught["metrics"]
    assert isinstance(taught["spikes"], int) and taught["spikes"] > 0
    assert np.issubdtype(taught["spikes_per_neuron"].dtype, np.integer)
    assert taught["spikes_per_neuron"].shape == (100,)
    assert int(taught["spikes_per_neuron"].sum()) == taught["spikes"] == m["spikes"]
    # Nengo's LIF fires at most once per step
    assert taught["spikes_per_neuron"].max() <= m["nengo_steps"]
    assert m["energy_pJ"] == pytest.approx(23.6 * taught["spikes"])


def test_cut_stops_learning(short):
    dt, cut = short.dt, 1.0
    res = run_pes(short, seed=0, cut_time=cut, weights_every=dt)
    w, tw = res["weights"], res["weights_t"]
    assert w.shape[1:] == (1, 100)
    before = w[tw < cut - dt]
    after = w[tw > cut + 2 * dt]
    assert np.abs(before[-1] - before[0]).max() > 0  # learned before the cut
    assert len(after) > 10
    np.testing.assert_array_equal(after, np.broadcast_to(after[0], after.shape))
    m = res["metrics"]
    n_cut = int(round(cut / dt))
    assert m["messages_down"] == m["messages_up"] == n_cut
    assert m["link_duty_cycle"] == pytest.approx(n_cut / short.n_steps)
    for key in ("normalized_control_error_after_cut", "state_deviation_max_after_cut",
                "state_deviation_rel_max_after_cut"):
        assert np.isfinite(m[key])


def test_finer_nengo_step_holds_plant():
    scn = ne.load_scenario("linear", {"simulation.duration": 0.3})
    calls = []
    res = run_pes(scn, dt=0.001, progress=lambda i, n: calls.append((i, n)))
    assert res["params"]["hold"] == 10
    assert res["metrics"]["nengo_steps"] == 300
    assert res["u_hat"].shape == (30, 1)
    assert calls and calls[-1] == (30, 30)
    # the plant is the exact ZOH plant driven by the held u_hat
    plant = ne.LTIPlant([[0, 1], [-2, 0]], [[0], [1]], dt=0.01, x0=[5, 2])
    for u in res["u_hat"]:
        plant.step(u)
    np.testing.assert_allclose(res["x_final"], plant.state, rtol=1e-12)


def test_u_applied_is_what_the_plant_held(taught):
    """``u_applied`` (the causal error's u) replays the plant step by step; the decoded u at
    the end of each step (sampled one step later) does not."""
    def replay(us):
        plant = ne.LTIPlant([[0, 1], [-2, 0]], [[0], [1]], dt=0.01, x0=[5, 2])
        return np.array([plant.step(u).copy() for u in us])

    xs = np.vstack([taught["x"][1:], taught["x_final"]])
    np.testing.assert_allclose(replay(taught["u_applied"]), xs, rtol=1e-12, atol=1e-12)
    shifted = np.vstack([taught["u_hat"][1:], taught["u_hat"][-1:]])
    assert np.abs(replay(shifted) - xs).max() > 1e-6


def test_bad_dt():
    with pytest.raises(NeuroedgeError, match="divide"):
        run_pes("linear", dt=0.003)
