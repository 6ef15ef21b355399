"""The three knobs behind the seed's figures, each on a case counted by hand: the capped spike
rule, the ``gated`` schedule (the threshold check gates the learning only) and the order in
which the plant reads ``u_hat``."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

import neuroedge as ne
from neuroedge import EdgeNetwork, NetworkParams, NeuroedgeError
from neuroedge.link import Schedule


def _two_neurons(rule: str) -> EdgeNetwork:
    """N = 2, m = 1, D = [0.1, 0.1], no leak, no cost terms, no feedback, one sub-step per
    control step of 1 ms, delta spikes: thresholds T_i = |D_i|^2 / 2 = 0.005, a spike of either
    neuron lowers both potentials by D_i . D_j = 0.01."""
    p = NetworkParams(N=2, lam=0.0, mu=0.0, nu=0.0, k=0.0, eta=0.0, substeps=1,
                      spike_rule=rule, spike_increment=1.0)
    net = EdgeNetwork(p, 1, 1, 1e-3)
    D = np.array([[0.1, 0.1]])
    net.D[...] = D
    net._G_cols[...] = (D.T @ D).T
    net._Omega_f_cols[...] = (D.T @ D).T
    net.T[...] = 0.5 * np.sum(D * D, axis=0)
    net.V[...] = [0.1, 0.1]  # sigma = D^T e with e = 1 (eq. 4, r = 0)
    return net


def _spikes_per_substep(rule: str, n: int = 8) -> np.ndarray:
    net = _two_neurons(rule)
    rec = {"x": np.zeros((n + 1, 1)), "u_hat": np.zeros((n, 1)),
           "u_applied": np.zeros((n, 1)), "spikes": np.zeros((n, 2), np.int16),
           "omega_row": np.zeros((n, 2))}
    net.run(0, n, lti=False, Ad=np.zeros((1, 1)), Bd=np.zeros((1, 1)),
            u_teacher=np.zeros((n, 1)), taught=np.zeros(n, np.uint8), k_step=np.zeros(n),
            rec=rec)
    return rec["spikes"]


def test_capped_rule_fires_each_neuron_at_most_once_per_substep_counted_by_hand():
    # V = 0.1 each, T = 0.005, each spike lowers both by 0.01: ten spikes bring V to 0.
    # greedy: all ten in the first sub-step; capped: two per sub-step (each neuron once) for
    # five sub-steps; one: one per sub-step for ten sub-steps
    greedy = _spikes_per_substep("greedy", 12).sum(axis=1)
    capped = _spikes_per_substep("capped", 12)
    one = _spikes_per_substep("one", 12).sum(axis=1)
    assert greedy.tolist() == [10] + [0] * 11
    assert capped.tolist() == [[1, 1]] * 5 + [[0, 0]] * 7
    assert one.tolist() == [1] * 10 + [0] * 2


def test_capped_equals_greedy_when_no_neuron_would_fire_twice():
    """On the workbench the capped rule is the greedy rule with a cap: its spike count per
    step never exceeds N x sub-steps, and while greedy never fires a neuron twice in a
    sub-step (a slowly varying u) the two rules give the same run."""
    ov = {"network.N": 30, "simulation.duration": 2.0, "link.schedule": "always"}
    g = ne.run("linear", overrides={**ov, "network.spike_rule": "greedy"})
    c = ne.run("linear", overrides={**ov, "network.spike_rule": "capped"})
    sc = c.dataset.spikes.values
    assert sc.max() <= c.summary["substeps"]  # each neuron at most once per sub-step
    assert c.summary["spikes"] != g.summary["spikes"]  # the cap binds in the first transient
    # with a decoder 100x finer no spike is ever capped: the same run as greedy
    fine = {**ov, "network.decoder_var": 1e-3, "simulation.duration": 0.3, "network.k": 50.0}
    g2 = ne.run("linear", overrides={**fine, "network.spike_rule": "greedy"})
    c2 = ne.run("linear", overrides={**fine, "network.spike_rule": "capped"})
    if g2.dataset.spikes.values.max() <= 1:  # greedy never fired a neuron twice per step
        np.testing.assert_array_equal(g2.dataset.u_hat.values, c2.dataset.u_hat.values)


def test_end_of_step_read_is_the_start_of_step_read_shifted_by_one_step():
    """With the cloud's teacher from its own model the network does not see the plant, so the
    two orders run the same network; the plant holds u_hat(start of step n + 1) = u_hat(end of
    step n) instead of u_hat(start of step n), and its states follow the exact ZOH recursion
    (SciPy's expm) with that input."""
    ov = {"network.N": 15, "simulation.duration": 3.0}
    a = ne.run("linear", overrides=ov).dataset
    b = ne.run("linear", overrides={**ov, "network.plant_reads": "end"}).dataset
    np.testing.assert_array_equal(a.u_hat.values, b.u_hat.values)
    np.testing.assert_array_equal(a.spikes.values, b.spikes.values)
    # (the start-of-step read is D r summed afresh, the end-of-step one kept up to date through
    # the step: equal up to rounding)
    np.testing.assert_allclose(b.u_applied.values[:-1], a.u_applied.values[1:], rtol=0,
                               atol=1e-12)
    np.testing.assert_array_equal(b.u_applied.values, b.u_hat.values)
    A = np.array([[0.0, 1.0], [-2.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    dt = 0.01
    E = expm(np.block([[A, B], [np.zeros((1, 3))]]) * dt)
    Ad, Bd = E[:2, :2], E[:2, 2:]
    x = b.x.values
    for n in range(len(b.time) - 1):  # (x holds the state at the start of each step)
        np.testing.assert_allclose(x[n + 1], Ad @ x[n] + Bd @ b.u_hat.values[n], atol=1e-12)


def test_gated_schedule_streams_every_step_and_its_checks_gate_learning_only():
    # N = 5 with the capped rule: a network whose error crosses e_th at some checks only
    ov = {"network.N": 5, "network.seed": 1, "network.spike_rule": "capped",
          "link.schedule": "gated", "link.check": "seed", "simulation.duration": 4.0}
    r = ne.run("linear", overrides=ov)
    ds, s = r.dataset, r.summary
    assert s["link_duty_cycle"] == 1.0  # the cloud's u crosses the link at every step
    assert ds.taught.values.all()  # feedback at every step
    w = ds.omega_s_row0.values
    u, uapp = ds.u.values[:, 0], ds.u_applied.values[:, 0]
    changed = np.abs(np.diff(np.vstack([np.zeros(w.shape[1]), w]), axis=0)).max(axis=1) > 0
    assert changed[:50].all()  # the first 50 steps learn
    n_steps, seen = len(ds.time), {True: 0, False: 0}
    for n in range(50, n_steps, 50):
        gate = abs(u[n] - uapp[n]) > 0.1  # the seed's check: u against the start-of-step u_hat
        assert changed[n:n + 50].all() == gate and changed[n:n + 50].any() == gate
        seen[bool(gate)] += 1
    assert seen[True] and seen[False]  # both kinds of block occur in this run


def test_gated_is_a_schedule_and_bad_values_are_named():
    assert str(Schedule.parse("gated")) == "gated"
    assert not Schedule.parse("gated").teaches_every_step
    with pytest.raises(NeuroedgeError, match="network.spike_rule"):
        ne.run("linear", overrides={"network.spike_rule": "cap"})
    with pytest.raises(NeuroedgeError, match="network.plant_reads"):
        ne.run("linear", overrides={"network.plant_reads": "middle"})
