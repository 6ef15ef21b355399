"""Your own plant and controller through the same API the CLI uses (README example).

The `auto` scenario: the cloud configures the edge network from its model and policy, checks
that the edge is ready before handing over (the link is cut at 3 s in any case), and the
edge's monitor watches for divergence. Nothing here is tuned for this pendulum.
"""

import numpy as np

import neuroedge as ne


class Pendulum:  # any object with state, step(u), reset(), n_states, n_inputs, dt
    n_states, n_inputs, dt = 2, 1, 0.01

    def __init__(self):
        self.reset()

    def reset(self, x0=None):
        self.state = np.array([0.5, 0.0])
        return self.state

    def step(self, u):
        th, w = self.state
        self.state = self.state + self.dt * np.array([w, -9.81 * np.sin(th) + u[0]])
        return self.state


def main(out=None):
    A, B = [[0, 1], [-9.81, 0]], [[0], [1]]  # the cloud's model: the linearisation at 0
    K = ne.lqr(A, B, np.eye(2), 1.0)
    res = ne.run("auto", plant=Pendulum(), controller=lambda x, t: -K @ x,
                 cloud_model=ne.LTIPlant(A, B, 0.01, [0.5, 0.0]))
    print({k: res.summary[k] for k in (
        "verdict", "ready_at_s", "handover_at_s", "normalized_control_error_after_cut",
        "state_deviation_rel_max_after_handover", "spikes", "messages_down")})
    if out:
        res.write(out)
    return res


if __name__ == "__main__":
    main("results/pendulum")
