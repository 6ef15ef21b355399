"""Your own plant and controller through the same API the command line uses.

A hanging pendulum stepped by explicit Euler, written as a plain Python class: the edge never
sees its equations, and the cloud knows only its linearisation at the bottom. The ``auto``
scenario lets the cloud configure the edge network from that model and policy, check that the
edge is ready before handing over (the link is cut at 3 s in any case), and watch for
divergence. Nothing here is tuned for this pendulum.

    python examples/own_plant.py            # writes results/pendulum
"""

import numpy as np

import neuroedge as ne

X0 = [0.5, 0.0]  # rad, rad/s


class Pendulum:
    """Any object with ``state``, ``step(u)``, ``reset(x0)``, ``n_states``, ``n_inputs``,
    ``dt`` is a plant."""

    n_states, n_inputs, dt = 2, 1, 0.01

    def __init__(self, x0=X0):
        self.x0 = np.array(x0, dtype=float)
        self.reset()

    def reset(self, x0=None):
        """Back to ``x0`` (default: the initial state given to the constructor)."""
        self.state = np.array(self.x0 if x0 is None else x0, dtype=float)
        return self.state

    def step(self, u):
        th, w = self.state
        self.state = self.state + self.dt * np.array([w, -9.81 * np.sin(th) + u[0]])
        return self.state


def main(out=None):
    """Run the pendulum under ``auto``; print the main figures; write to ``out``."""
    A, B = [[0, 1], [-9.81, 0]], [[0], [1]]  # the cloud's model: the linearisation at 0
    K = ne.lqr(A, B, np.eye(2), 1.0)
    res = ne.run("auto", plant=Pendulum(), controller=lambda x, t: -K @ x,
                 cloud_model=ne.LTIPlant(A, B, 0.01, X0))  # needed: the plant is not LTI
    print({k: res.summary[k] for k in (
        "verdict", "ready_at_s", "handover_at_s", "normalized_control_error_after_cut",
        "state_deviation_rel_max_after_handover", "spikes", "messages_down")})
    if out:
        res.write(out)
    return res


if __name__ == "__main__":
    main("results/pendulum")
