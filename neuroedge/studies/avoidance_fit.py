"""Learned avoidance: can the network's own state basis represent the cloud's avoiding policy?

The best any decoder of the basis ``psi = tanh(W_x^T (z / z_s) + theta)`` can do is the
least-squares readout ``u = Theta^T psi(z)``. This study fits it on the learned-avoidance
rehearsal episodes (:mod:`neuroedge.sim.avoidance`: the same initial states, random spheres
and avoiding cloud), checks it on held-out episodes, and flies it on the live scenario with the
true obstacle features (no spikes, no sensor noise), beside the same readout fitted without
obstacles (blind) and the fitted readout with its features switched off once the obstacle is
passed. It separates what the basis can represent from what the local rule learns.

    python -m neuroedge.studies.avoidance_fit [SCENARIO] [--length L] [--seed S] [--gate]

(about a minute per scenario on this machine; ``docs/safety.md`` quotes its output).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from neuroedge.config.scenario import load_scenario
from neuroedge.control.cbf import CBFSafetyFilter
from neuroedge.control.sensor import obstacle_features
from neuroedge.sim.assembly import assemble
from neuroedge.sim.avoidance import augmented_params, random_obstacle
from neuroedge.sim.teaching import rehearsal_initial_states
from neuroedge.snn import EdgeNetwork


def _episodes(sysm, n_ep, seed, lf, obstacles=True, gate=False):
    """Rehearsal episodes as in rehearse_with_obstacles, at every control step: basis inputs
    z (x, features), the cloud's u, its nominal u and whether its filter acted."""
    pol, cloud, model, tp, dt = (sysm.policy, sysm.cloud, sysm.cloud_model, sysm.teaching,
                                 sysm.scenario.dt)
    rng, orng = np.random.default_rng([seed, 11]), np.random.default_rng([seed, 19])
    x0s = rehearsal_initial_states(dataclasses.replace(tp, episodes=n_ep), sysm.x0, rng)
    n = int(round(tp.episode_duration / dt))
    t = np.arange(n) * dt
    out = ([], [], [], [])
    for e in range(n_ep):
        kw = dict(margin=pol.margin, solver="closed-form")
        free = CBFSafetyFilter(pol.nominal, [], model.A, model.B, dt, pol.alpha1, pol.alpha2, **kw)
        xn, _ = free.rollout(x0s[e], cloud.Ad, cloud.Bd, n)
        ob = random_obstacle(orng, xn, dt)
        f = CBFSafetyFilter(pol.nominal, [ob] if obstacles else [], model.A, model.B, dt,
                            pol.alpha1, pol.alpha2, **kw)
        x, u = f.rollout(x0s[e], cloud.Ad, cloud.Bd, n)
        d = x[:n, :3] - (ob.center + np.outer(t, ob.velocity))
        phi = obstacle_features(d, x[:n, 3:6] - ob.velocity, ob.radius, *lf, gate=gate)
        out[0].append(np.hstack([x[:n], phi * obstacles]))
        out[1].append(u)
        out[2].append(x[:n] @ -pol.nominal.K.T)
        out[3].append(np.array(f.active_log, bool) if obstacles else np.zeros(n, bool))
    return [np.concatenate(a) for a in out]


def _fly(sysm, readout, lf, blind_after=None, duration=360.0, gate=False):
    """The readout on the live scenario: minimum clearance (m) and final distance (m)."""
    ob, cloud, dt = sysm.obstacles[0], sysm.cloud, sysm.scenario.dt
    x, clear = sysm.x0.copy(), np.inf
    for k in range(int(round(duration / dt))):
        t = k * dt
        d, w = x[:3] - (ob.center + ob.velocity * t), x[3:6] - ob.velocity
        clear = min(clear, float(np.linalg.norm(d)) - ob.radius)
        phi = obstacle_features(d[None], w[None], ob.radius, *lf, gate=gate)[0]
        if blind_after is not None and t > blind_after:
            phi[:] = 0.0
        x = cloud.Ad @ x + cloud.Bd @ readout(np.r_[x, phi])
    return clear, float(np.linalg.norm(x[:3]))


def _r2(y, yh):
    return 1.0 - float(np.sum((y - yh) ** 2) / np.sum((y - y.mean(0)) ** 2))


def main(argv=None) -> int:
    """``python -m neuroedge.studies.avoidance_fit``: print the fit and the flown results.

    Parameters
    ----------
    argv : list of str, optional
        ``[SCENARIO] [--length L] [--seed S]`` (default: ``sys.argv``).

    Returns
    -------
    int
        Always 0: the study reports, it does not judge.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="rendezvous-static-autonomy")
    ap.add_argument("--length", type=float, default=10.0, help="sensor.feature_length_m")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gate", action="store_true",
                    help="sensor.feature_gate: features only while closing (d.w < 0)")
    a = ap.parse_args(argv)
    scn = load_scenario(a.scenario).with_overrides(
        {"sensor.features": True, "sensor.feature_length_m": a.length, "network.seed": a.seed})
    sysm = assemble(scn)
    lf = (scn.sensor.feature_length_m, scn.sensor.feature_vel_mps)
    net = EdgeNetwork(augmented_params(sysm.network, 6), 3, 12, scn.dt)

    def basis(z):
        return np.tanh((z / net.x_scale) @ net.M + net.theta)

    def fit(z, u):
        p = basis(z)
        return np.linalg.solve(p.T @ p + 1e-6 * len(p) * np.eye(p.shape[1]), p.T @ u)

    z, u, un, act = _episodes(sysm, sysm.teaching.episodes, a.seed, lf, gate=a.gate)
    zv, uv, unv, actv = _episodes(sysm, 20, a.seed + 100, lf, gate=a.gate)
    z0, u0, _, _ = _episodes(sysm, sysm.teaching.episodes, a.seed, lf, obstacles=False)
    th, th0 = fit(z, u), fit(z0, u0)
    uh = basis(zv) @ th
    print(f"{a.scenario}, L = {a.length:g} m, seed {a.seed}{', gated' if a.gate else ''}: "
          f"{len(z)} rehearsal steps; the "
          f"cloud's filter active on {act.mean():.1%}, features > 0.1 on "
          f"{(np.abs(z[:, 6:]).max(1) > 0.1).mean():.1%}")
    print(f"  held-out R^2: u {_r2(uv, uh):.3f}; avoidance correction (active steps) "
          f"{_r2((uv - unv)[actv], (uh - unv)[actv]):.3f}")
    rows = (("blind readout (fitted without obstacles)",
             lambda q: basis(np.r_[q[:6], np.zeros(6)]) @ th0, None),
            ("readout fitted with obstacles", lambda q: basis(q) @ th, None),
            ("  the same, features off after t = 100 s", lambda q: basis(q) @ th, 100.0))
    for label, readout, after in rows:
        clear, final = _fly(sysm, readout, lf, blind_after=after, gate=a.gate)
        print(f"  {label}: min clearance {clear:.2f} m, final {final:.2f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
