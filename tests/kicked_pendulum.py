"""A purpose-built inverted pendulum, kicked, for the safe-mode tests and the benchmark.

``theta'' = (g / l) sin(theta) + u`` with ``|u| <= U_MAX`` (saturated in the plant), stepped
from Python (ten Euler sub-steps per control period); at ``t_kick`` the angle jumps by
``kick`` rad. The cloud's model is the linearisation at the top (an :class:`~neuroedge.LTIPlant`)
and its policy the LQR of the ``auto`` scenario (Q = I, R = 1).
"""

from __future__ import annotations

import numpy as np

import neuroedge as ne

G, U_MAX, DT = 9.81, 4.2, 0.01
A, B = [[0.0, 1.0], [G, 0.0]], [[0.0], [1.0]]
X0 = [0.2, 0.0]


class KickedPendulum:
    """The pendulum (state ``[theta, omega]``, rad and rad/s); the angle kicked at ``t_kick``."""

    n_states, n_inputs, dt = 2, 1, DT

    def __init__(self, kick: float = 0.25, t_kick: float = 5.0):
        self.kick, self.t_kick = kick, t_kick
        self.reset()

    def reset(self, x0=None):
        self.n = 0
        self.state = np.array(X0 if x0 is None else x0, dtype=float)
        return self.state

    def step(self, u):
        u = float(np.clip(np.asarray(u, dtype=float).reshape(-1)[0], -U_MAX, U_MAX))
        th, w = self.state
        h = DT / 10
        for _ in range(10):
            w = w + h * (G * np.sin(th) + u)
            th = th + h * w
        self.n += 1
        if self.n == round(self.t_kick / DT):
            th += self.kick
        self.state = np.array([th, w])
        return self.state


def run_kicked(seed: int, duration: float = 15.0, **overrides):
    """``neuroedge.run("auto")`` (``network.config = "auto"``, ``handover:3``) on the kicked
    pendulum, the default monitor and safe mode unless ``overrides`` say otherwise."""
    ov = {"simulation.duration": duration, "network.seed": seed}
    ov.update({k.replace("__", "."): v for k, v in overrides.items()})
    return ne.run("auto", plant=KickedPendulum(), cloud_model=ne.LTIPlant(A, B, DT, X0),
                  overrides=ov)


def recovered(res, window_s: float = 1.0) -> bool:
    """Ran to its end, and over its last ``window_s`` every state is within the verdict's band
    (``safety.max_deviation_rel`` of its verdict scale) of the origin, where the cloud's
    policy brings it."""
    s = res.summary
    if s["verdict"] == "diverged" or s["ended_at_s"] < res.scenario.duration - 1e-9:
        return False
    k = int(round(window_s / DT))
    z = np.abs(res.records.x[-k:]) / np.asarray(s["verdict_scale"])
    return bool(z.max() <= res.scenario.safety.max_deviation_rel)
