"""The edge network (seed eq. 1-10) checked against the seed's own equations.

The kernel is stepped directly through :meth:`EdgeNetwork.run` (which calls
``kernel.run_steps``) with ``lti=False`` and a dummy plant state, one control step (and, with
``substeps=1``, one sub-step) at a time, so that every spike and every weight change can be
compared with what the equations say.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from neuroedge import EdgeNetwork, NetworkParams, NeuroedgeError
from neuroedge.plants import zoh


def _rec(n, nx, m, N, Nb):
    return {"x": np.zeros((n + 1, nx)), "u_hat": np.zeros((n, m)),
            "u_applied": np.zeros((n, m)), "spikes": np.zeros((n, N), np.int16),
            "omega_row": np.zeros((n, Nb))}


def _run(net, n0, n1, rec, u, taught, k, c=None, lti=False, Ad=None, Bd=None):
    m, nx = net.m, net.n_states
    net.run(n0, n1, lti=lti,
            Ad=np.zeros((nx, nx)) if Ad is None else Ad,
            Bd=np.zeros((nx, m)) if Bd is None else Bd,
            u_teacher=u, taught=taught, k_step=k,
            c_in=c, rec=rec)


def _cost(u, D, r, nu, mu):
    """Seed eq. (3), instantaneous: |u - D r|^2 + nu |r|_1 + mu |r|^2."""
    e = u - D @ r
    return float(e @ e + nu * np.abs(r).sum() + mu * r @ r)


# ------------------------------------------------------------------ parameters and set-up


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"N": 0}, "network.N"),
        ({"N": 2.5}, "network.N"),
        ({"N": True}, "network.N"),
        ({"n_basis": 0}, "network.n_basis"),
        ({"lam": -1.0}, "network.lam"),
        ({"mu": math.nan}, "network.mu"),
        ({"k": math.inf}, "network.k"),
        ({"eta": -1e-3}, "network.eta"),
        ({"decoder_var": 0.0}, "network.decoder_var"),
        ({"output_scale": -1.0}, "network.output_scale"),
        ({"decoder": "uniform"}, "network.decoder"),
        ({"substeps": 0}, "network.substeps"),
        ({"spike_rule": "best"}, "network.spike_rule"),
        ({"spike_increment": 0.0}, "network.spike_increment"),
        ({"spike_increment": "step"}, "network.spike_increment"),
        ({"scheme": "rk4"}, "network.scheme"),
        ({"basis_input": "x"}, "network.basis_input"),
        ({"k_anneal": (2.0, 1.0)}, "network.k_anneal"),
        ({"state_scale": (1.0, -1.0)}, "network.state_scale"),
    ],
)
def test_params_are_validated_where_declared(kwargs, field):
    with pytest.raises(NeuroedgeError, match=field.replace(".", r"\.")):
        NetworkParams(**kwargs)


@pytest.mark.parametrize("incr", [1.0, "dt", 0.3])
def test_fixed_weights_and_thresholds(incr):
    mu, nu, dt = 2e-3, 5e-3, 0.01
    p = NetworkParams(N=12, n_basis=5, mu=mu, nu=nu, decoder_var=10.0, spike_increment=incr)
    net = EdgeNetwork(p, 2, 3, dt)
    D = net.D
    assert D.shape == (2, 12) and net.Omega_s.shape == (12, 5)
    np.testing.assert_allclose(net.Omega_f, D.T @ D + mu * np.eye(12), rtol=1e-14)  # eq. (6)
    a = dt if incr == "dt" else incr
    assert net.incr == a
    # eq. (5) generalised to an increment a: the threshold at which a spike lowers eq. (3)
    np.testing.assert_allclose(net.T, (a * np.sum(D**2, axis=0) + nu + a * mu) / 2, rtol=1e-14)
    if a == 1.0:
        np.testing.assert_allclose(net.T, (np.einsum("ji,ji->i", D, D) + nu + mu) / 2)
    assert np.all(net.Omega_s == 0) and np.all(net.V == 0) and np.all(net.r == 0)


def test_decoder_scales():
    g = EdgeNetwork(NetworkParams(N=2000, decoder_var=10.0), 3, 2, 0.01)
    assert np.var(g.D) == pytest.approx(10.0, rel=0.08)  # 6000 samples: sd of var ~ 1.8 %
    assert abs(np.mean(g.D)) < 5 * math.sqrt(10.0 / 6000)
    f = EdgeNetwork(NetworkParams(N=50, decoder="fixed-norm", decoder_norm=0.1), 3, 2, 0.01)
    np.testing.assert_allclose(np.linalg.norm(f.D, axis=0), 0.1, rtol=1e-12)
    f1 = EdgeNetwork(NetworkParams(N=50, decoder="fixed-norm", decoder_norm=0.1), 1, 2, 0.01)
    np.testing.assert_allclose(np.abs(f1.D), 0.1, rtol=1e-12)
    assert 0 < np.sum(f1.D > 0) < 50  # random signs


def test_seed_literal_scheme_is_one_step_all_rule():
    p = NetworkParams(scheme="seed-literal", substeps=10, spike_rule="one")
    assert p.effective_substeps == 1 and p.effective_spike_rule == "all"
    assert EdgeNetwork(p, 1, 2, 0.01).h == 0.01
    q = NetworkParams(substeps=10)
    assert q.effective_substeps == 10 and EdgeNetwork(q, 1, 2, 0.01).h == pytest.approx(1e-3)


def test_seed_literal_scheme_shows_the_instability_spec_describes():
    import neuroedge as ne

    ov = {"simulation.duration": 2.0, "link.schedule": "always"}
    sound = ne.run("linear", overrides=ov)
    literal = ne.run("linear", overrides={**ov, "network.scheme": "seed-literal"})
    assert literal.summary["substeps"] == 1 and sound.summary["substeps"] == 10
    # k dt = 5: the error feedback overshoots, the network fires at every control step
    assert np.all(literal.records.spikes.sum(axis=1) > 0)
    assert literal.summary["normalized_control_error"] > 3 * sound.summary[
        "normalized_control_error"]
    assert sound.summary["normalized_control_error"] < 0.2


def test_k_schedule_is_a_linear_ramp():
    net = EdgeNetwork(NetworkParams(k=100.0), 1, 2, 0.01)
    t = np.arange(500) * 0.01
    k = net.k_schedule(t, (1.5, 3.0))
    want = np.where(t <= 1.5, 100.0, np.where(t >= 3.0, 0.0, 100.0 * (3.0 - t) / 1.5))
    np.testing.assert_allclose(k, want, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(net.k_schedule(t, None), np.full(t.shape, 100.0))
    step = net.k_schedule(t, (2.0, 2.0))
    np.testing.assert_array_equal(step, np.where(t >= 2.0 - 1e-12, 0.0, 100.0))


# ------------------------------------------------------------------ tracking (eq. 1, 2, 9)


@pytest.mark.parametrize("rule", ["one", "greedy"])
@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("seed", [0, 1])
def test_ebn_without_learning_tracks_a_slow_sine(rule, m, seed):
    dt, N, n, k = 0.01, 40, 300, 100.0
    p = NetworkParams(N=N, lam=10.0, mu=1e-3, nu=1e-3, k=k, eta=0.0, decoder="fixed-norm",
                      decoder_norm=0.1, substeps=10, spike_rule=rule, spike_increment=1.0,
                      seed=seed)
    net = EdgeNetwork(p, m, 1, dt)
    t = np.arange(n) * dt
    u = np.stack([0.5 * np.sin(2 * np.pi * 0.5 * t + j) for j in range(m)], axis=1)
    rec = _rec(n, 1, m, N, p.nb)
    _run(net, 0, n, rec, u, np.ones(n, np.uint8), np.full(n, k))
    err = u - rec["u_hat"]
    rms = math.sqrt(np.mean(np.sum(err[20:] ** 2, axis=1)))  # after a 0.2 s transient
    d_norm = np.linalg.norm(net.D, axis=0).min()
    assert rms < d_norm  # quantisation floor: a spike moves u_hat by a column D_i
    assert rms < 0.5 * math.sqrt(np.mean(np.sum(u**2, axis=1)))  # far from a silent net
    assert np.all(net.Omega_s == 0)  # eta = 0: nothing learned
    assert net.counters[1] == 0


def test_readout_is_decoder_times_rates_at_the_start_and_end_of_each_step():
    dt, N, m, n = 0.01, 20, 2, 60
    p = NetworkParams(N=N, lam=5.0, k=50.0, eta=0.0, decoder="fixed-norm", decoder_norm=0.2,
                      spike_increment=1.0, output_scale=0.5, seed=3)
    net = EdgeNetwork(p, m, 1, dt)
    u = np.tile([0.4, -0.3], (n, 1))
    rec = _rec(n, 1, m, N, p.nb)
    taught, ks = np.ones(n, np.uint8), np.full(n, 50.0)
    for i in range(n):
        want = 0.5 * net.D @ net.r
        np.testing.assert_allclose(net.readout(), want, rtol=1e-14)
        _run(net, i, i + 1, rec, u, taught, ks)
        # held on the plant: the output at the start of the step; u_hat: at its end
        np.testing.assert_allclose(rec["u_applied"][i], want, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(rec["u_hat"][i], 0.5 * net.D @ net.r, rtol=1e-12,
                                   atol=1e-15)
    assert rec["spikes"].sum() > 0


def test_kernel_steps_the_lti_plant_with_zero_order_hold_on_the_applied_output():
    dt, N, m, n = 0.01, 30, 1, 200
    A = np.array([[0.0, 1.0], [-2.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    Ad, Bd = zoh(A, B, dt)
    p = NetworkParams(N=N, lam=10.0, k=100.0, eta=0.0, decoder="fixed-norm", decoder_norm=0.1,
                      spike_increment=1.0)
    net = EdgeNetwork(p, m, 2, dt)
    t = np.arange(n) * dt
    u = np.sin(t)[:, None]
    rec = _rec(n, 2, m, N, p.nb)
    rec["x"][0] = [5.0, 2.0]
    _run(net, 0, n, rec, u, np.ones(n, np.uint8), np.full(n, 100.0), lti=True, Ad=Ad, Bd=Bd)
    x = np.array([5.0, 2.0])
    for i in range(n):
        x = Ad @ x + Bd @ rec["u_applied"][i]
        np.testing.assert_allclose(rec["x"][i + 1], x, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ the ideal EBN (eq. 3-5)


def _ideal_network(rule, incr, u_scale, seed=0):
    """k = 0, eta = 0, Omega_s = 0, c = lam u, V = D^T u (r = 0), one sub-step per call."""
    N, m, h, lam = 16, 2, 1e-3, 20.0
    p = NetworkParams(N=N, lam=lam, mu=2e-3, nu=1e-3, k=0.0, eta=0.0, decoder="fixed-norm",
                      decoder_norm=0.1, substeps=1, spike_rule=rule, spike_increment=incr,
                      output_scale=u_scale, seed=seed)
    net = EdgeNetwork(p, m, 1, h)
    return net, p


@pytest.mark.parametrize("rule", ["one", "greedy"])
@pytest.mark.parametrize("incr, u_scale", [(1.0, 1.0), (0.25, 1.0), (1.0, 0.5)])
def test_ideal_ebn_potential_is_the_projected_error_and_every_spike_lowers_the_cost(
        rule, incr, u_scale):
    net, p = _ideal_network(rule, incr, u_scale)
    D, mu, nu, a = net.D, p.mu, p.nu, net.incr
    n = 400
    u_phys = np.array([0.6, -0.35])
    u = u_phys / u_scale  # what the network encodes
    U = np.tile(u_phys, (n, 1))
    c = p.lam * U  # x' = -lam x + c holds x = u constant
    net.V[:] = D.T @ u  # eq. (4) with r = 0
    rec = _rec(n, 1, 2, p.N, p.nb)
    zeros, dec = np.zeros(n, np.uint8), math.exp(-p.lam * net.h)
    n_spiking_steps = n_silent_steps = 0
    for i in range(n):
        r_leaked = net.r * dec  # r just before the spike decision of this sub-step (eq. 2)
        _run(net, i, i + 1, rec, U, zeros, np.zeros(n), c=c)
        # eq. (4): sigma = D^T (u - D r) - mu r, at every sub-step
        np.testing.assert_allclose(net.V, D.T @ (u - D @ net.r) - mu * net.r,
                                   rtol=0, atol=1e-12)
        fired = rec["spikes"][i].astype(int)
        L0 = _cost(u, D, r_leaked, nu, mu)
        # the cost after one more spike of each neuron, from r alone
        L1 = np.array([_cost(u, D, r_leaked + a * np.eye(p.N)[j], nu, mu) for j in range(p.N)])
        np.testing.assert_allclose(net.r, r_leaked + a * fired, rtol=1e-12, atol=1e-15)
        if fired.sum() == 0:
            n_silent_steps += 1
            assert np.all(L1 >= L0 - 1e-12), "a spike would have lowered the cost"
            continue
        n_spiking_steps += 1
        if rule == "one":
            assert fired.sum() == 1
            j = int(np.argmax(fired))
            assert j == int(np.argmin(L1)), "the spike that lowers the cost most fires"
            assert L1[j] < L0
        else:
            # replay the spikes of this sub-step in the order that lowers the cost most:
            # each one must lower it
            r, left, L = r_leaked.copy(), fired.copy(), L0
            while left.sum():
                cand = [j for j in range(p.N) if left[j]]
                costs = [_cost(u, D, r + a * np.eye(p.N)[j], nu, mu) for j in cand]
                j = cand[int(np.argmin(costs))]
                assert min(costs) < L
                L = min(costs)
                r[j] += a
                left[j] -= 1
            assert L == pytest.approx(_cost(u, D, net.r, nu, mu), rel=1e-12)
            # greedy stops only when no further spike would lower the cost
            L_end = _cost(u, D, net.r, nu, mu)
            assert all(_cost(u, D, net.r + a * np.eye(p.N)[j], nu, mu) >= L_end - 1e-12
                       for j in range(p.N))
    assert n_spiking_steps >= 10 and n_silent_steps >= 10
    # and the network represents u (far closer than a silent network would)
    assert np.linalg.norm(u_phys - net.readout()) < 0.25 * np.linalg.norm(u_phys)


def test_greedy_fires_several_spikes_in_one_substep_from_rest():
    net, p = _ideal_network("greedy", 1.0, 1.0)
    u = np.array([0.6, -0.35])
    U = np.tile(u, (1, 1))
    net.V[:] = net.D.T @ u
    rec = _rec(1, 1, 2, p.N, p.nb)
    _run(net, 0, 1, rec, U, np.zeros(1, np.uint8), np.zeros(1), c=p.lam * U)
    assert rec["spikes"][0].sum() >= 3  # |u| / |D_i| ~ 7: one sub-step to get close
    one, _ = _ideal_network("one", 1.0, 1.0)
    one.V[:] = one.D.T @ u
    rec1 = _rec(1, 1, 2, p.N, p.nb)
    _run(one, 0, 1, rec1, U, np.zeros(1, np.uint8), np.zeros(1), c=p.lam * U)
    assert rec1["spikes"][0].sum() == 1


# ------------------------------------------------------------------ plasticity (eq. 10)


@pytest.mark.parametrize("basis", ["rate", "state"])
def test_slow_weight_update_is_local_per_row(basis):
    """Row i of Omega_s changes by eta h (D^T e)_i psi^T, psi the presynaptic basis.

    N != Nb so that a transposed update cannot pass; the reference is computed for every
    row from the rates and the basis alone, so an update that mixed rows (used another
    neuron's error projection) or used the wrong basis would fail.
    """
    N, Nb, m, nx, h, eta = 12, 7, 2, 3, 1e-3, 50.0
    p = NetworkParams(N=N, n_basis=Nb, lam=10.0, mu=1e-3, nu=1e-3, k=100.0, eta=eta,
                      decoder="fixed-norm", decoder_norm=0.1, substeps=1, spike_increment=1.0,
                      basis_input=basis, basis_gain_var=0.5, basis_bias_var=0.2,
                      state_scale=(2.0, 1.0, 0.5) if basis == "state" else None, seed=4)
    net = EdgeNetwork(p, m, nx, h)
    n = 300
    t = np.arange(n) * h
    U = np.stack([0.5 * np.sin(20 * t), 0.3 * np.cos(13 * t)], axis=1)
    taught = (np.arange(n) % 40 < 30).astype(np.uint8)  # windows with learning off
    rec = _rec(n, nx, m, N, Nb)
    rng = np.random.default_rng(0)
    rec["x"][:] = rng.normal(size=(n + 1, nx))  # the measured state (state basis)
    ks = np.full(n, 100.0)
    D, G, M, theta = net.D, net.G, net.M, net.theta
    changed_rows = np.zeros(N, bool)
    for i in range(n):
        r0, W0 = net.r.copy(), net.Omega_s.copy()
        _run(net, i, i + 1, rec, U, taught, ks)
        dW = net.Omega_s - W0
        if not taught[i]:
            assert np.all(dW == 0)
            continue
        if basis == "rate":
            psi = np.tanh(M.T @ r0 + theta)
        else:
            psi = np.tanh(M.T @ (rec["x"][i] / np.array(p.state_scale)) + theta)
        dte = D.T @ U[i] - G @ r0  # (D^T e)_i, neuron by neuron
        for row in range(N):
            np.testing.assert_allclose(dW[row], eta * h * dte[row] * psi, rtol=1e-9,
                                       atol=1e-15)
        changed_rows |= np.any(dW != 0, axis=1)
        np.testing.assert_array_equal(rec["omega_row"][i], net.Omega_s[0])
    assert changed_rows.all()
    assert rec["spikes"].sum() > 20  # the rates (hence e) moved during the run
    assert net.counters[1] == taught.sum()


@pytest.mark.parametrize("basis", ["rate", "state"])
def test_slow_weight_update_over_a_control_step_of_many_substeps(basis):
    """With no spike in the step, r decays as r0 e^{-lam s h}: the update is a sum over
    sub-steps of eta h (D^T e_s) psi_s^T (psi fixed over the step in state mode)."""
    N, Nb, m, nx, S, dt, eta, lam = 10, 6, 1, 2, 10, 0.01, 2.0, 10.0
    p = NetworkParams(N=N, n_basis=Nb, lam=lam, mu=1e-3, nu=1e-3, k=0.0, eta=eta,
                      decoder="fixed-norm", decoder_norm=0.1, substeps=S, spike_increment=1.0,
                      basis_input=basis, seed=5)
    net = EdgeNetwork(p, m, nx, dt)
    h = dt / S
    r0 = np.random.default_rng(1).uniform(0.0, 2.0, N)
    net.r[:] = r0
    U = np.array([[0.3]])
    rec = _rec(1, nx, m, N, Nb)
    rec["x"][0] = [0.7, -1.2]
    _run(net, 0, 1, rec, U, np.ones(1, np.uint8), np.zeros(1))
    assert rec["spikes"].sum() == 0
    D, G, M, theta = net.D, net.G, net.M, net.theta
    want = np.zeros((N, Nb))
    for s in range(S):
        rs = r0 * math.exp(-lam * h * s)
        psi = np.tanh(M.T @ rs + theta) if basis == "rate" else np.tanh(M.T @ rec["x"][0]
                                                                       + theta)
        want += eta * h * np.outer(D.T @ U[0] - G @ rs, psi)
    np.testing.assert_allclose(net.Omega_s, want, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(net.r, r0 * math.exp(-lam * dt), rtol=1e-12)
    assert net.counters[1] == S


def test_no_learning_and_no_feedback_when_not_taught():
    dt, N, n = 0.01, 20, 50
    p = NetworkParams(N=N, lam=10.0, k=100.0, eta=10.0, decoder="fixed-norm",
                      decoder_norm=0.1, spike_increment=1.0)
    net = EdgeNetwork(p, 1, 1, dt)
    U = np.full((n, 1), 0.5)
    rec = _rec(n, 1, 1, N, p.nb)
    _run(net, 0, n, rec, U, np.zeros(n, np.uint8), np.full(n, 100.0))
    # no teacher: no drive, so no spike, no weight change, V stays at rest
    assert rec["spikes"].sum() == 0 and np.all(net.Omega_s == 0) and np.all(net.V == 0)
    assert net.counters[1] == 0


# ------------------------------------------------------------------ kernel vs dense NumPy


@pytest.mark.parametrize("rule", ["one", "greedy", "all"])
@pytest.mark.parametrize("basis", ["rate", "state"])
@pytest.mark.parametrize("incr", [1.0, "dt"])
@pytest.mark.parametrize("omega0", [False, True])
def test_compiled_kernel_agrees_with_the_dense_numpy_reference(rule, basis, incr, omega0):
    """The kernel keeps ``Omega_s = Omega_0 + D^T W`` factored; the reference steps the dense
    N x Nb matrix. ``omega0``: the weights start from a random matrix outside D^T's span
    (the kernel's ``Omega_0`` path), else from zero as the seed's do."""
    reference = pytest.importorskip("neuroedge.snn.reference")
    dt, N, m, nx, n = 0.01, 14, 2, 2, 40
    p = NetworkParams(N=N, n_basis=9, lam=5.0, mu=1e-3, nu=1e-3, k=60.0, eta=20.0,
                      decoder="gaussian", decoder_var=0.02, substeps=5, spike_rule=rule,
                      spike_increment=incr, basis_input=basis, basis_gain_var=0.3, seed=7)
    t = np.arange(n) * dt
    U = np.stack([0.4 * np.sin(3 * t), 0.3 * np.cos(2 * t)], axis=1)
    taught = (np.arange(n) % 10 < 7).astype(np.uint8)
    ks = np.full(n, 60.0)
    c = 0.05 * np.stack([np.cos(5 * t), np.sin(4 * t)], axis=1)  # command input F c, eq. (9)
    Ad, Bd = zoh(np.array([[0.0, 1.0], [-2.0, 0.0]]), np.array([[0.0, 0.5], [1.0, 0.0]]), dt)
    out = []
    start = np.random.default_rng(5).normal(0.0, 0.05, (N, p.nb)) if omega0 else None
    for stepper in ("kernel", "reference"):
        net = EdgeNetwork(p, m, nx, dt)
        if start is not None:
            net.Omega_s = start
        rec = _rec(n, nx, m, N, p.nb)
        rec["x"][0] = [1.0, -0.5]
        kw = dict(lti=True, Ad=Ad, Bd=Bd, u_teacher=U, taught=taught, k_step=ks, c_in=c,
                  rec=rec)
        if stepper == "kernel":
            net.run(0, n, **kw)
        else:
            reference.reference_steps(net, 0, n, **kw)
        out.append((rec, net))
    (rk, nk), (rr, nr) = out
    assert rr["spikes"].sum() > 0
    np.testing.assert_array_equal(rk["spikes"], rr["spikes"])
    np.testing.assert_allclose(rk["u_hat"], rr["u_hat"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rk["x"], rr["x"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(nk.Omega_s, nr.Omega_s, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(nk.V, nr.V, rtol=1e-8, atol=1e-10)
    np.testing.assert_array_equal(nk.counters, nr.counters)


def test_slow_weights_are_set_whole_and_checked():
    p = NetworkParams(N=6, n_basis=4, basis_input="state", seed=1)
    net = EdgeNetwork(p, 2, 3, 0.01)
    want = np.arange(24.0).reshape(6, 4)
    net.Omega_s = want
    np.testing.assert_array_equal(net.Omega_s, want)  # Omega_0 + D^T 0: exact
    net.Omega_s[0, 0] = 99.0  # a copy: does not write through
    assert net.Omega_s[0, 0] == 0.0
    with pytest.raises(NeuroedgeError, match=r"Omega_s must have shape \(6, 4\)"):
        net.Omega_s = np.zeros((4, 6))


def test_branch_free_tanh_against_numpy():
    """The kernels' vectorizable tanh (Taylor expm1 and doublings) against NumPy's: absolute
    error below 5e-16, relative below 1e-15 (also for tiny arguments), exact limits, NaN."""
    from numba import njit

    from neuroedge.snn.kernel import _tanh

    @njit
    def each(xs, out):
        for b in range(xs.size):
            out[b] = _tanh(xs[b])

    x = np.concatenate([np.linspace(-25.0, 25.0, 200_001), np.logspace(-300, 1.3, 20_000),
                        -np.logspace(-300, 1.3, 20_000), [0.0, np.inf, -np.inf]])
    got = np.empty_like(x)
    each(x, got)
    want = np.tanh(x)
    err = np.abs(got - want)
    assert err.max() < 5e-16
    assert np.max(err / np.maximum(np.abs(want), 1e-300)) < 1e-15
    assert got[-2] == 1.0 and got[-1] == -1.0
    nan = np.empty(1)
    each(np.array([np.nan]), nan)
    assert np.isnan(nan[0])
