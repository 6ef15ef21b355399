"""The readiness check before the handover (schedule ``handover:T``; beyond the seed).

Design: *the cloud rehearses the handover on its model.* At a check the edge uploads what it
has learned and where it is (one READOUT message: the learned slow weights ``W`` (m x Nb, the
factored ``Omega_s = Omega_0 + D^T W`` the edge steps, with ``Omega_0`` only if one was set
from outside), ``V``, ``r`` (N each) and its measured state ``x``; the decoder, basis and
thresholds follow from the seed the cloud chose at set-up). The cloud rebuilds the network from
these numbers and lets it drive its model of the plant on its own (no teacher, ``k = 0``, no
learning) from ``x`` and from ``n_starts - 1`` other states of the same size (random directions
in the network's units ``x / x_s``), up to the end of the run, beside its own closed loop from
the same states. The edge is ready when every one of these simulated handovers stays finite and
within ``max_deviation_rel`` of the cloud's own path, per state in units of the verdict scale
(the verdict's target, :mod:`neuroedge.sim.verdict`). The answer
is one READY message. Compute is the cloud's, not the edge's: none of the simulated spikes
count in the edge's energy.
"""

from __future__ import annotations

import copy

import numpy as np


class ReadinessCheck:
    """The cloud's side of the readiness check.

    Parameters
    ----------
    Ad, Bd : ndarray
        The cloud's model (ZOH at ``dt``).
    policy : callable
        The cloud's ``u = policy(x, t)``.
    dt : float
    n_steps : int
        Length of the run in control steps (the simulated handovers run to its end).
    target : float
        Allowed deviation from the cloud's path: ``max_deviation_rel``, per state in units of
        ``scale`` (absolute, on the norm of the state, when ``scale`` is None).
    x0_norm : float
        ``|x0|``.
    n_starts : int
        Simulated handovers per check (the current state and ``n_starts - 1`` others).
    seed : int
    scale : ndarray (nx,), optional
        The verdict scale of each state.
    """

    def __init__(self, Ad, Bd, policy, dt: float, n_steps: int, target: float,
                 x0_norm: float, n_starts: int = 3, seed: int = 0, scale=None):
        self.scale = None if scale is None else np.asarray(scale, dtype=float)
        self.Ad, self.Bd, self.policy = Ad, Bd, policy
        self.dt, self.n_steps, self.target = float(dt), int(n_steps), float(target)
        self.x0_norm = float(x0_norm) if x0_norm > 0 else 1.0
        self.n_starts = int(n_starts)
        self.rng = np.random.default_rng([seed, 17])
        self.history: list[dict] = []

    def upload_floats(self, net) -> int:
        """Floats in the READOUT message (:meth:`upload`).

        Parameters
        ----------
        net : EdgeNetwork

        Returns
        -------
        int
        """
        return int(net.W.size + net.Omega_0.size + net.V.size + net.r.size + net.n_states)

    def upload(self, net, x_now) -> np.ndarray:
        """The READOUT payload: the slow weights in the factored form the edge steps,
        ``Omega_s = Omega_0 + D^T W`` (the cloud holds ``D``), so ``W`` (m x Nb, row-major),
        then ``Omega_0`` (N x Nb, row-major) only if the edge has one (set from outside; an
        edge taught from zero has none), then ``V``, ``r`` and the state.

        Parameters
        ----------
        net : EdgeNetwork
        x_now : ndarray
            The plant's measured state.

        Returns
        -------
        ndarray
            :meth:`upload_floats` floats: ``m Nb + 2 N + nx`` without ``Omega_0``
            (152 for N = Nb = 50, m = 1 and 2 states, against the dense ``Omega_s``'s 2,602).
        """
        return np.concatenate((net.W.reshape(-1), net.Omega_0.reshape(-1), net.V, net.r,
                               np.asarray(x_now, dtype=float).reshape(-1)))

    def from_upload(self, template, payload, n: int) -> bool:
        """The cloud's check at step ``n`` on what the edge uploaded: ``template`` (the
        cloud's copy of the edge's network, built from the configuration it chose: the same
        fixed matrices, ``D`` among them) with the uploaded ``W`` (and ``Omega_0`` if sent),
        ``V``, ``r``, at the uploaded state. The two layouts differ in length by ``N Nb``;
        any other length fails the check.

        Parameters
        ----------
        template : EdgeNetwork
        payload : ndarray
            A READOUT payload (:meth:`upload`).
        n : int

        Returns
        -------
        bool
        """
        p = np.asarray(payload, dtype=float)
        N, nb, m = template.params.N, template.params.nb, template.W.shape[0]
        base = m * nb + 2 * N + template.n_states
        if p.size not in (base, base + N * nb):
            return False
        net = copy.deepcopy(template)
        i = m * nb
        j = i + (p.size - base)  # end of Omega_0 (none: j = i)
        net.set_slow_weights(p[:i].reshape(m, nb),
                             p[i:j].reshape(N, nb) if j > i else None)
        net.V[:] = p[j:j + N]
        net.r[:] = p[j + N:j + 2 * N]
        return self(net, p[j + 2 * N:], n)

    def __call__(self, net, x_now: np.ndarray, n: int) -> bool:
        """Check at step ``n`` with the edge's network ``net`` (as uploaded) at ``x_now``."""
        from neuroedge.sim.records import allocate

        x_now = np.asarray(x_now, dtype=float)
        H = self.n_steps - n
        if H <= 0:
            return False  # the run is over: no handover to rehearse, none to pass
        starts = [x_now]
        z = x_now / net.x_scale
        zn = float(np.linalg.norm(z))
        for _ in range(self.n_starts - 1):
            d = self.rng.normal(size=z.size)
            starts.append(net.x_scale * d / np.linalg.norm(d) * zn)
        devs = []
        m, nx = net.m, net.n_states
        zeros_u = np.zeros((H, m))
        off = np.zeros(H, np.uint8)
        k0 = np.zeros(H)
        for x_start in starts:
            sim = copy.deepcopy(net)  # the network rebuilt from the upload
            rec = allocate(H, nx, m, sim.params.N, sim.params.nb, self.dt, x_start)
            with np.errstate(all="ignore"):
                sim.run(0, H, lti=True, Ad=self.Ad, Bd=self.Bd, u_teacher=zeros_u, taught=off,
                        k_step=k0, rec=rec.kernel_view())
                x_c = np.empty_like(rec.x)
                x_c[0] = x_start
                for i in range(H):
                    u = np.asarray(self.policy(x_c[i], (n + i) * self.dt), dtype=float)
                    x_c[i + 1] = self.Ad @ x_c[i] + self.Bd @ u.reshape(-1)
                d = (np.linalg.norm(rec.x - x_c, axis=1)
                     if self.scale is None or self.scale.size != rec.x.shape[1]
                     else np.max(np.abs(rec.x - x_c) / self.scale, axis=1))
            devs.append(float(np.max(d)) if np.all(np.isfinite(d)) else float("inf"))
        allowed = self.target  # the verdict's own target
        passed = all(d <= allowed for d in devs)
        self.history.append({
            "t": n * self.dt, "passed": bool(passed), "allowed": allowed,
            "max_deviation": [d if np.isfinite(d) else None for d in devs],
        })
        return passed
