"""GymPlant: a Gymnasium environment as the plant (skipped when the extra is absent)."""

from __future__ import annotations

import numpy as np
import pytest

import neuroedge as ne
from neuroedge.errors import NeuroedgeError

gym = pytest.importorskip("gymnasium")
from gymnasium import spaces  # noqa: E402

from neuroedge.plants import GymPlant  # noqa: E402

A, B = np.array([[0.0, 1.0], [-1.0, -0.2]]), np.array([[0.0], [1.0]])


class Oscillator(gym.Env):
    """A damped oscillator written as a Gymnasium environment, stepped exactly (ZOH)."""

    metadata = {"render_modes": []}
    dt = 0.01

    def __init__(self):
        from scipy.linalg import expm

        M = np.zeros((3, 3))
        M[:2, :2], M[:2, 2:] = A, B
        E = expm(M * self.dt)
        self.Ad, self.Bd = E[:2, :2], E[:2, 2:]
        self.action_space = spaces.Box(-20.0, 20.0, (1,), np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, (2,), np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = np.array([2.0, -1.0])
        return self.x.copy(), {}

    def step(self, action):
        a = np.clip(action, -20.0, 20.0)
        self.x = self.Ad @ self.x + self.Bd @ a
        return self.x.copy(), -float(self.x @ self.x), False, False, {}


def test_gym_pendulum_steps_as_the_environment_itself():
    plant = GymPlant("Pendulum-v1", seed=3)
    ref = gym.make("Pendulum-v1")
    obs, _ = ref.reset(seed=3)
    np.testing.assert_allclose(plant.state, obs)
    assert (plant.n_states, plant.n_inputs, plant.dt) == (3, 1, 0.05)
    for u in np.linspace(-2, 2, 20):
        obs, *_ = ref.step(np.array([u], dtype=np.float32))
        np.testing.assert_allclose(plant.step([u]), obs)


def test_auto_runs_through_a_gymnasium_environment():
    env_plant = GymPlant(Oscillator())
    K = ne.lqr(A, B, np.eye(2), np.eye(1))
    res = ne.run("auto", plant=env_plant, controller=lambda x, t: -K @ x,
                 cloud_model=ne.LTIPlant(A, B, 0.01, [2.0, -1.0]))
    s = res.summary
    # the environment is the cloud's model exactly: the edge must be ready and hold it
    assert s["verdict"] == "ok" and s["ready_at_s"] is not None
    assert s["state_deviation_rel_max_after_handover"] <= 0.05


def test_gym_plant_rejects_discrete_actions_and_unknown_ids():
    with pytest.raises(NeuroedgeError, match="Box"):
        GymPlant("CartPole-v1")
    with pytest.raises(NeuroedgeError, match="could not make"):
        GymPlant("NoSuchEnv-v9")
    # Pendulum-v1 steps 0.05 s: dt = 0.01 was accepted and the run's time axis 5x off
    with pytest.raises(NeuroedgeError, match=r"GymPlant\(dt=0.01\): the environment steps "
                                             r"0.05 s at a time"):
        GymPlant("Pendulum-v1", dt=0.01)
    assert GymPlant("Pendulum-v1", dt=0.05).dt == 0.05


def test_gym_plant_needs_cloud_model():
    with pytest.raises(NeuroedgeError, match="cloud_model"):
        ne.run("auto", plant=GymPlant(Oscillator()), controller=lambda x, t: -x[:1])
