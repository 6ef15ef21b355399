"""Configuration of the edge network by the cloud (``network.config = "auto"``).

The cloud chooses the edge network's hyperparameters from what it legitimately knows: its
model of the plant (``A``, ``B``), its policy, the closed loop's bandwidth and the ranges of
``x`` and ``u`` its policy produces on its model (over the nominal run and the rehearsal
box). The edge still sees only its measured state and the teacher's ``u``; the values are
sent to it in one set-up message. Every rule is written out, with its reason, in
``docs/autoconfig.md``; the constants were calibrated on the two hand-tuned scenarios
(``linear-autonomy``, ``rendezvous-autonomy``) and then tested,
unchanged, on the plant zoo (:mod:`neuroedge.plants.zoo`).

Symbols: ``K`` the policy's gain at the origin (``u ~ -K x``, by central differences),
``A_cl = A - B K``, ``w_max = max |eig(A_cl)|`` (the closed loop's bandwidth), ``rho_KB``
the spectral radius of ``K B`` (the loop's high-frequency gain), ``tau_slow = 1 / min
|Re eig(A_cl)|`` (its slowest time constant).
"""

from __future__ import annotations

import math

import numpy as np

from neuroedge.errors import NeuroedgeError
from neuroedge.link.cloud import controller_u, policy_loop
from neuroedge.plants.lti import zoh

# the rules' constants (docs/autoconfig.md says where each comes from)
LAM_OVER_BANDWIDTH = 8.0  # lam = 8 max(w_max, rho_KB), >= LAM_MIN
LAM_MIN = 1.0  # 1/s
K_OVER_LAM = 10.0  # feedback gain k = 10 lam
KH_MAX = 0.2  # sub-step h such that k h <= 0.2 (the explicit feedback stays stable)
SUBSTEPS_MIN = 10
U_STEPS = 5.0  # output scale u_s = max|u| / 5
DECODER_NORM = 0.1  # a spike moves u_hat by 0.1 u_s: max|u| / 50
BASIS_GAIN_VAR = 1.0 / 96.0  # W_x ~ N(0, 1/96): near-linear features over |z| <= 1
TEACH_TAU = 4.0  # live teaching length: 4 tau_slow (bounded by the deadline)
DEADLINE_SHARE = 1.0  # ... and by the deadline itself
LEARN_LIVE = 100.0  # learning rate: gamma T = 100 over live teaching
LEARN_REHEARSAL = 500.0  # ... and 500 over rehearsal (k = 0)
EXCITATION_COND = 100.0  # rehearse when the live data's scaled Gram matrix is worse
REHEARSAL_BOX = 1.2  # the rehearsal box: 1.2 x the nominal range of each state
REHEARSAL_EPISODES = 40
REHEARSAL_TAUS = 1.5  # episode length: 1.5 tau_slow
REHEARSAL_SAMPLES = 10.0  # samples per second: 10 w_max (10 per radian of the fastest mode)
N_MIN = 50  # neurons: 50, or 10 per (state + input) dimension when larger
GROWTH_MAX = 1e6  # a nominal run that grows beyond 1e6 |x0| is refused


def policy_gain(policy, n: int, m: int, x_scale: np.ndarray) -> np.ndarray:
    """``K = -du/dx`` at ``x = 0``, ``t = 0`` by central differences (step 1e-4 x_s).

    Parameters
    ----------
    policy : callable
        ``u = policy(x, t)``.
    n, m : int
        State and input dimensions.
    x_scale : ndarray (n,)
        Scale of each state (the finite-difference step is ``1e-4 x_s``).

    Returns
    -------
    ndarray (m, n)
    """
    K = np.zeros((m, n))
    for i in range(n):
        h = 1e-4 * x_scale[i]
        e = np.zeros(n)
        e[i] = h
        up, dn = controller_u(policy, e, 0.0, m), controller_u(policy, -e, 0.0, m)
        K[:, i] = -(up - dn) / (2 * h)
    return K


def nominal_run(Ad, Bd, policy, x0, dt: float, n_steps: int):
    """The cloud's closed loop on its model from ``x0``: ``x`` (n+1, nx), ``u`` (n, m).

    Parameters
    ----------
    Ad, Bd : ndarray
        The cloud's discrete model.
    policy : callable
        ``u = policy(x, t)``.
    x0 : ndarray
        Initial state.
    dt : float
        Control period (s).
    n_steps : int

    Returns
    -------
    x : ndarray, shape (n_steps + 1, nx)
    u : ndarray, shape (n_steps, m)
    """
    return policy_loop(policy, Ad, Bd, np.asarray(x0, dtype=float), dt, n_steps)


def autoconfigure(A, B, dt: float, policy, x0, *, duration: float, deadline: float,
                  seed: int = 0) -> dict:
    """The edge network's configuration chosen by the cloud.

    Parameters
    ----------
    A, B : array_like
        The cloud's continuous-time model ``dx/dt = A x + B u``.
    dt : float
        Control period (s).
    policy : callable
        The cloud's ``u = policy(x, t)``.
    x0 : array_like
        The initial state the cloud knows.
    duration : float
        Length of the run (s).
    deadline : float
        Time by which the edge must be on its own (the handover deadline or cut), s.
    seed : int
        The network's seed (passed through).

    Returns
    -------
    dict
        ``network`` (NetworkParams keys), ``teaching`` (TeachingParams keys), ``k_anneal``,
        and ``derived`` (the figures the rules used: ``K``, closed-loop eigenvalues,
        bandwidth, ranges, excitation), all plain numbers and lists.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    if x0.size != n:
        raise NeuroedgeError(f"x0 has {x0.size} entries, the cloud's model has {n} states")
    if not (math.isfinite(deadline) and deadline > 0):
        deadline = duration
    Ad, Bd = zoh(A, B, dt)
    n_steps = max(int(round(duration / dt)), 1)
    xs_nom, us_nom = nominal_run(Ad, Bd, policy, x0, dt, n_steps)
    if not (np.all(np.isfinite(xs_nom)) and np.all(np.isfinite(us_nom))):
        raise NeuroedgeError("the cloud's closed loop on its model is not finite: "
                             "no configuration can be derived")
    x0n = float(np.linalg.norm(x0))
    grown = float(np.max(np.linalg.norm(xs_nom, axis=1)))
    if x0n > 0 and grown > GROWTH_MAX * x0n:
        raise NeuroedgeError(
            f"the cloud's closed loop on its model grows from |x0| = {x0n:.4g} to {grown:.4g} "
            f"(> {GROWTH_MAX:g} x): its policy does not hold its own model at dt = {dt:g}, "
            "so no configuration can be derived")
    # -- state scale: the nominal range of each state
    xr = np.abs(xs_nom).max(axis=0)
    top = float(xr.max()) if xr.size else 1.0
    x_scale = np.where(xr > 1e-9 * max(top, 1e-300), xr, max(top, 1.0))
    # -- the closed loop
    K = policy_gain(policy, n, m, x_scale)
    Acl = A - B @ K
    ev = np.linalg.eigvals(Acl)
    if np.max(ev.real) >= 0:
        raise NeuroedgeError(
            "the cloud's policy does not stabilise its own model at the origin (closed-loop "
            f"eigenvalue {ev[np.argmax(ev.real)]:.3g}): the edge cannot be configured")
    w_max = float(np.max(np.abs(ev)))
    rho_kb = float(np.max(np.abs(np.linalg.eigvals(K @ B)))) if m else 0.0
    tau_slow = 1.0 / float(np.min(np.abs(ev.real)))
    # -- network dynamics
    lam = max(LAM_OVER_BANDWIDTH * max(w_max, rho_kb), LAM_MIN)
    k = K_OVER_LAM * lam
    substeps = max(SUBSTEPS_MIN, math.ceil(k * dt / KH_MAX))
    # -- output scale and decoder step
    umax = float(np.abs(us_nom).max())
    if umax <= 0:
        raise NeuroedgeError("the cloud's policy gives u = 0 on the whole nominal run: "
                             "nothing to teach")
    u_s = umax / U_STEPS
    N = max(N_MIN, 10 * (n + m))
    nb = N
    # -- teaching length, k anneal
    t_teach = min(TEACH_TAU * tau_slow, DEADLINE_SHARE * deadline)
    n_teach = max(int(round(t_teach / dt)), 2)
    # -- excitation of the live window: does it tell the gains apart?
    z = xs_nom[:n_teach] / x_scale
    gram = z.T @ z / n_teach
    sv = np.linalg.svd(gram, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    rehearse = cond > EXCITATION_COND
    # -- learning rate: gamma = eta E|psi|^2 N |D_i|^2 / (m lam), gamma T fixed
    psi2_live = nb * BASIS_GAIN_VAR * float(np.mean(np.sum(z * z, axis=1)))
    per_eta = psi2_live * N * DECODER_NORM ** 2 / (m * lam)
    if not (per_eta > 0 and math.isfinite(per_eta)):
        raise NeuroedgeError(
            f"the states of the cloud's nominal run over its first {t_teach:.3g} s (the live "
            f"teaching window) are negligible against their ranges {xr.tolist()}: the basis "
            "is silent there, so no learning rate can be set (a plant whose state grows or "
            "jumps by orders of magnitude over the run)")
    eta = LEARN_LIVE / t_teach / per_eta
    cap = 0.5 * (lam + k) / per_eta  # learning slower than the feedback it learns from
    eta = min(eta, cap)
    teaching = {"design": "live"}
    box = REHEARSAL_BOX * x_scale
    if rehearse:
        ep = REHEARSAL_TAUS * tau_slow
        psi2_box = nb * BASIS_GAIN_VAR * float(np.sum((box / x_scale) ** 2) / 3.0)
        per_eta_r = psi2_box * N * DECODER_NORM ** 2 / (m * lam)
        t_reh = REHEARSAL_EPISODES * ep
        teaching = {
            "design": "rehearsal", "episodes": REHEARSAL_EPISODES,
            "episode_duration": float(ep), "sample_hz": float(REHEARSAL_SAMPLES * w_max),
            "state_range": [float(v) for v in box], "pause_after_jump": float(0.05 * ep),
            "rehearsal_k": 0.0,
            "rehearsal_eta": float(min(LEARN_REHEARSAL / t_reh / per_eta_r,
                                       0.5 * lam / per_eta_r)),
        }
    network = {
        "N": int(N), "n_basis": int(nb), "lam": float(lam), "mu": 1e-3, "nu": 1e-3,
        "k": float(k), "k_anneal": [0.5 * t_teach, t_teach], "eta": float(eta),
        "decoder": "fixed-norm", "decoder_norm": DECODER_NORM, "spike_increment": 1.0,
        "substeps": int(substeps), "spike_rule": "one", "basis_input": "state",
        "basis_gain_var": BASIS_GAIN_VAR, "basis_bias_var": 0.0,
        "state_scale": [float(v) for v in x_scale], "output_scale": float(u_s),
        "seed": int(seed),
    }
    bad = [f"network.{k} = {v!r}" for k, v in network.items()
           if isinstance(v, float) and not math.isfinite(v)]
    bad += [f"teaching.{k} = {v!r}" for k, v in teaching.items()
            if isinstance(v, float) and not math.isfinite(v)]
    if bad:
        raise NeuroedgeError(
            f"the configuration rules give {', '.join(bad)} for this plant (closed-loop "
            f"bandwidth {w_max:.4g} rad/s, slowest time constant {tau_slow:.4g} s, dt = "
            f"{dt:g} s): the plant's modes are out of reach of the rules at this step")
    derived = {
        "K": K.tolist(), "open_loop_unstable": bool(np.max(np.linalg.eigvals(A).real) > 1e-9),
        "closed_loop_eigenvalues": [[float(e.real), float(e.imag)]
                                                     for e in ev],
        "bandwidth_rad_s": w_max, "rho_KB": rho_kb, "tau_slow_s": tau_slow,
        "max_abs_u": umax, "max_abs_x": xr.tolist(), "teaching_length_s": t_teach,
        "excitation_cond": cond, "rehearse": bool(rehearse), "learning_cap_hit": bool(
            eta >= cap),
    }
    return {"network": network, "teaching": teaching, "derived": derived}


def config_floats(cfg: dict) -> int:
    """Number of floats the set-up message carries (every chosen number, flattened).

    Parameters
    ----------
    cfg : dict
        What :func:`autoconfigure` returned.

    Returns
    -------
    int
    """
    count = 0
    for table in ("network", "teaching"):
        for v in cfg[table].values():
            count += len(v) if isinstance(v, list | tuple) else 1
    return count


