"""A Gymnasium environment as the plant (``pip install "neuroedge[gym]"``).

Any environment with a ``Box`` action space is a plant through
:class:`neuroedge.plants.GymPlant`: its ``step`` moves the plant, its observation is the state
the edge measures. Here a damped oscillator written as a Gymnasium environment; the cloud's
model is the oscillator's own linear model.

    python examples/gym_plant.py
"""

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from scipy.linalg import expm

import neuroedge as ne
from neuroedge.plants import GymPlant

A = np.array([[0.0, 1.0], [-1.0, -0.2]])
B = np.array([[0.0], [1.0]])
X0 = np.array([2.0, -1.0])


class Oscillator(gym.Env):
    """A damped oscillator, stepped exactly (zero-order hold) at 100 Hz."""

    metadata = {"render_modes": []}
    dt = 0.01

    def __init__(self):
        M = np.zeros((3, 3))
        M[:2, :2], M[:2, 2:] = A, B
        E = expm(M * self.dt)
        self.Ad, self.Bd = E[:2, :2], E[:2, 2:]
        self.action_space = spaces.Box(-20.0, 20.0, (1,), np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, (2,), np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = X0.copy()
        return self.x.copy(), {}

    def step(self, action):
        self.x = self.Ad @ self.x + self.Bd @ np.clip(action, -20.0, 20.0)
        return self.x.copy(), -float(self.x @ self.x), False, False, {}


def main():
    """Run ``auto`` on the environment; print and return the summary."""
    K = ne.lqr(A, B, np.eye(2), np.eye(1))
    res = ne.run("auto", plant=GymPlant(Oscillator()), controller=lambda x, t: -K @ x,
                 cloud_model=ne.LTIPlant(A, B, Oscillator.dt, X0))
    s = res.summary
    print(s["verdict"], "ready at", s["ready_at_s"], "s; max deviation after the handover",
          f"{100 * s['state_deviation_rel_max_after_handover']:.2f} % of |x0|")
    return s


if __name__ == "__main__":
    main()
