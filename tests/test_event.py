"""The event-driven integrator (:mod:`neuroedge.snn.event`) against independent references:
its closed-form kernels against quadrature, and whole runs against SciPy's ``solve_ivp``
integrating the same ODEs (seed eq. 2, 9, 10) with threshold events."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from neuroedge import EdgeNetwork, NetworkParams, NeuroedgeError
from neuroedge.plants import zoh
from neuroedge.snn import event


@pytest.mark.parametrize("lam", [0.0, 1e-4, 1.0, 50.0, 400.0])
@pytest.mark.parametrize("s", [1e-5, 2e-3, 0.01])
def test_closed_form_kernels_match_quadrature(lam, s):
    E, P1, P2, Q = event._scalars(lam, s)
    opts = dict(epsabs=0.0, epsrel=1e-13)
    p1 = quad(lambda t: np.exp(-lam * t), 0, s, **opts)[0]
    p2 = quad(lambda t: np.exp(-lam * (s - t)) * t, 0, s, **opts)[0]
    q = quad(lambda t: np.exp(-lam * (s - t)) * quad(lambda v: np.exp(-lam * v), 0, t,
                                                         **opts)[0], 0, s, **opts)[0]
    assert E == pytest.approx(np.exp(-lam * s), rel=1e-15)
    assert P1 == pytest.approx(p1, rel=1e-12)
    assert P2 == pytest.approx(p2, rel=1e-12)
    assert Q == pytest.approx(q, rel=1e-12)


def test_first_crossing_finds_a_crossing_that_returns_below_threshold():
    """A trajectory that rises above threshold and falls back within the step: its end is
    below threshold, the crossing is still found (concave piece, maximum above T)."""
    lam, H = 0.0, 0.01
    # V(s) = be s + de s^2 / 2 (lam = 0): max at s = -be/de = 5 ms, V = 1.25e-3
    be, de, T = 0.5, -100.0, 1.0e-3
    E, P1, P2, Q = event._scalars(lam, H)
    assert be * P1 + de * P2 < T  # ends below threshold
    sc = event._first_crossing(0.0, be, 0.0, de, 0.0, lam, T, H, E, P1, P2, Q, 1e-16)
    want = (-be + np.sqrt(be**2 + 2 * de * T)) / de  # smaller root of be s + de s^2/2 = T
    assert sc == pytest.approx(want, rel=1e-10)
    # and none when the maximum stays below
    assert event._first_crossing(0.0, be, 0.0, de, 0.0, lam, 2e-3, H, E, P1, P2, Q,
                                 1e-16) == -1.0


def _scipy_reference(net, n_steps, U, taught, ks, c, Ad, Bd, x0, W0=None):
    """The network's ODEs integrated by solve_ivp (rtol 1e-11) with terminal events at
    ``V_i = T_i``: the first neuron to cross fires, the reset is applied, and any neuron left
    above threshold fires at the same instant (furthest above first). The slow weights are the
    dense N x Nb matrix, from ``W0`` (default zero)."""
    p = net.params
    N, Nb, m = p.N, p.nb, net.m
    lam, us, a_inc, eta = p.lam, p.output_scale, net.incr, p.eta
    D, G, Of, T = net.D, net.G, net.Omega_f, net.T
    V, r = np.zeros(N), np.zeros(N)
    W = np.zeros((N, Nb)) if W0 is None else np.array(W0, float)
    x = np.array(x0, float)
    spikes = np.zeros((n_steps, N), int)
    u_hat = np.zeros((n_steps, m))
    for n in range(n_steps):
        u_app = us * D @ r
        psi = np.tanh(net.M.T @ (x / net.x_scale) + net.theta)
        a = D.T @ (U[n] / us)
        Fc = D.T @ (c[n] / us)
        teach = bool(taught[n])
        k = ks[n] if teach else 0.0

        def rhs(t, y, a=a, Fc=Fc, psi=psi, k=k, teach=teach):
            V_, r_, W_ = y[:N], y[N:2 * N], y[2 * N:].reshape(N, Nb)
            dte = a - G @ r_
            dV = -lam * V_ + Fc + W_ @ psi + k * dte
            dW = np.outer(eta * dte, psi) if teach else np.zeros((N, Nb))
            return np.concatenate([dV, -lam * r_, dW.ravel()])

        events = []
        for i in range(N):
            def ev(t, y, i=i):
                return y[i] - T[i]
            ev.terminal, ev.direction = True, 1.0
            events.append(ev)
        t0, t1 = 0.0, net.dt
        y = np.concatenate([V, r, W.ravel()])
        while True:
            sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-11, atol=1e-14,
                            events=events)
            y = sol.y[:, -1].copy()
            if sol.status != 1:
                break
            t0 = sol.t[-1]
            i = next(j for j in range(N) if sol.t_events[j].size)
            while i is not None:
                y[:N] -= a_inc * Of[:, i]
                y[N + i] += a_inc
                spikes[n, i] += 1
                z = y[:N] - T
                i = int(np.argmax(z)) if z.max() > 0 else None
        V, r, W = y[:N].copy(), y[N:2 * N].copy(), y[2 * N:].reshape(N, Nb).copy()
        u_hat[n] = us * D @ r
        x = Ad @ x + Bd @ u_app
    return spikes, u_hat, V, r, W


@pytest.mark.parametrize("lam, omega0", [(0.0, False), (5.0, False), (5.0, True)])
def test_event_integrator_agrees_with_solve_ivp(lam, omega0):
    """``omega0``: the slow weights start from a random matrix outside D^T's span (the
    kernel's ``Omega_0``, beside the learned factor ``W``), else from zero."""
    dt, N, m, nx, n = 0.01, 6, 2, 2, 30
    p = NetworkParams(N=N, n_basis=4, lam=lam, mu=1e-3, nu=1e-3, k=100.0, eta=20.0,
                      decoder="gaussian", decoder_var=0.01, spike_increment=1.0,
                      basis_input="state", basis_gain_var=0.3, integrator="event", seed=3)
    t = np.arange(n) * dt
    U = np.stack([0.4 * np.sin(30 * t) + 0.3, 0.3 * np.cos(20 * t)], axis=1)
    taught = (np.arange(n) % 6 < 4).astype(np.uint8)
    ks = np.full(n, 100.0)
    c = 0.05 * np.stack([np.cos(5 * t), np.sin(4 * t)], axis=1)
    Ad, Bd = zoh(np.array([[0.0, 1.0], [-2.0, 0.0]]), np.array([[0.0, 0.5], [1.0, 0.0]]), dt)
    x0 = [1.0, -0.5]
    net = EdgeNetwork(p, m, nx, dt)
    W0 = np.random.default_rng(11).normal(0.0, 0.02, (N, p.nb)) if omega0 else None
    if W0 is not None:
        net.Omega_s = W0
    rec = {"x": np.zeros((n + 1, nx)), "u_hat": np.zeros((n, m)),
           "u_applied": np.zeros((n, m)), "spikes": np.zeros((n, N), np.int16),
           "omega_row": np.zeros((n, p.nb))}
    rec["x"][0] = x0
    net.run(0, n, lti=True, Ad=Ad, Bd=Bd, u_teacher=U, taught=taught, k_step=ks, c_in=c,
            rec=rec)
    spikes, u_hat, V, r, W = _scipy_reference(net, n, U, taught, ks, c, Ad, Bd, x0, W0)
    assert spikes.sum() > 10
    np.testing.assert_array_equal(rec["spikes"], spikes)
    np.testing.assert_allclose(rec["u_hat"], u_hat, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(net.V, V, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(net.r, r, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(net.Omega_s, W, rtol=1e-6, atol=1e-9)
    assert net.spike_count == spikes.sum()
    assert net.learning_substeps == int(taught.sum())  # one exact rank-1 update per step


@pytest.mark.parametrize("kwargs", [
    {"integrator": "rk4"},
    {"integrator": "event", "basis_input": "rate"},
    {"integrator": "event", "basis_input": "state", "scheme": "seed-literal"},
])
def test_integrator_is_validated(kwargs):
    with pytest.raises(NeuroedgeError, match=r"network\.integrator"):
        NetworkParams(**kwargs)


@pytest.mark.parametrize("lam", [0.0, 5.0])
def test_relaxation_crossing_closed_form(lam):
    """The autonomous edge's crossing time (no feedback, no learning) against the general
    bracketed Newton root of the same V(s) = al E + be P1."""
    al, be, Ti, H = -0.01, 3.0, 0.02, 0.05
    sc = event._relax_crossing(al, be, lam, Ti)
    E, P1, P2, Q = event._scalars(lam, H)
    general = event._first_crossing(al, be, 0.0, 0.0, 0.0, lam, Ti, H, E, P1, P2, Q, 1e-16)
    assert 0.0 < sc < H
    assert sc == pytest.approx(general, rel=1e-12, abs=1e-16)
    E, P1, _, _ = event._scalars(lam, sc)
    assert al * E + be * P1 == pytest.approx(Ti, rel=1e-12)
