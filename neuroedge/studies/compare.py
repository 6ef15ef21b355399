"""The alternatives side by side (``neuroedge compare``): the cloud alone, a conventional edge,
the spiking edge.

A control engineer's first question to a spiking edge is: the cloud already sends the edge its
configuration, why not send the gain ``K`` and run ``u = -K x`` there? This study answers it
with measurements, per scenario:

* **cloud alone**: no computation on the edge; every control step the edge sends its measured
  state (a STATE datagram) and the cloud answers with ``u`` (a CONTROL datagram). With the link
  up for the whole run; and, for a scenario that cuts the link, cut at the same time as the
  spiking edge's link, after which the plant gets ``u = 0`` (the project's safe mode "zero").
* **conventional edge** (:class:`ConventionalEdge`): the cloud sends its policy's parameters
  once, in the CONFIG datagram of the session's set-up (HELLO -> WELCOME -> CONFIG), and the
  edge computes the policy in fp32 every step: ``u = -K x`` for an LQR cloud; for the obstacle
  scenarios the one-sphere CBF filter of :mod:`neuroedge.control.cbf` in closed form (nominal
  gain, the sphere's centre, velocity and radius plus margin, the HOCBF rates and the model rows
  ``A_p``, ``A_p A``, ``A_p B``). Its energy is the operation count of one step
  (:func:`neuroedge.energy.lqr_ops`, :func:`neuroedge.energy.cbf_sphere_ops`) at Horowitz's
  45 nm fp32 figures; its radio the bytes of those three datagrams at the scenario's
  ``energy.radio_J_per_bit``. It is flown on the same plant, so its error, final distance and
  clearance are measured.
* **spiking edge**: the scenario run as it is (:func:`neuroedge.run`), with the two energies the
  project computes for it (:func:`neuroedge.energy.energy_report`): spikes only (23.6 pJ per
  spike) and Loihi's op level (synaptic ops and updates, neuron updates).

Every row is judged by the same rule (:func:`neuroedge.sim.verdict.assess`: the deviation from
the cloud's path against ``safety.max_deviation_rel |x0|``, after the cut when there is one;
entering a keep-out sphere is a failure whatever else went well).
"""

from __future__ import annotations

import copy
import math
import warnings

import numpy as np

from neuroedge.config.scenario import Scenario, load_scenario
from neuroedge.control.cbf import CBFSafetyFilter
from neuroedge.control.lqr import LQRController
from neuroedge.energy import (
    cbf_sphere_ops,
    conventional_edge_energy,
    lqr_ops,
)
from neuroedge.errors import NeuroedgeError
from neuroedge.link.wire import message_bytes
from neuroedge.sim.assembly import assemble
from neuroedge.sim.metrics import normalized_error, obstacle_metrics
from neuroedge.sim.runner import run
from neuroedge.sim.verdict import assess, scaled_deviation, verdict_scale
from neuroedge.studies.frontpage import Section, register

F32 = np.float32

#: the scenarios of the comparison: the workbench, the rendezvous, the two obstacle scenarios
DEFAULT_SCENARIOS = ("linear", "linear-autonomy", "rendezvous", "rendezvous-autonomy",
                     "rendezvous-static-autonomy", "rendezvous-moving-autonomy")

#: bytes of the set-up both edges share before the CONFIG: HELLO up, WELCOME down (no payload)
SETUP_BYTES = 2 * message_bytes(0)


class ConventionalEdge:
    """The cloud's policy computed on the edge in fp32, from parameters sent once.

    Parameters
    ----------
    policy : LQRController or CBFSafetyFilter
        The cloud's policy: an LQR, or an LQR nominal through the CBF filter with one sphere
        moving linearly and no box on ``u`` (the closed form the edge computes).
    dt : float
        Control period (s): the edge's clock is ``t = k dt``.

    Attributes
    ----------
    kind : {"lqr", "cbf"}
    config : ndarray
        The floats the CONFIG datagram carries (what the edge is told, in float64 on the wire).
    ops : OpCount
        fp32 operations of one control step.
    """

    def __init__(self, policy, dt: float):
        self.dt = float(dt)
        if isinstance(policy, LQRController):
            self.kind = "lqr"
            K = np.asarray(policy.K, dtype=float)
            self._K = (-K).astype(F32)  # the sign folded into the stored gain
            self.m, self.nx = K.shape
            self.config = K.ravel().copy()
            self.ops = lqr_ops(self.m, self.nx)
            return
        if not isinstance(policy, CBFSafetyFilter) or not isinstance(policy.nominal,
                                                                     LQRController):
            raise NeuroedgeError(
                f"the conventional edge computes an LQR or an LQR through the one-sphere CBF "
                f"filter; this cloud's policy is a {type(policy).__name__}")
        if len(policy.obstacles) != 1 or policy.obstacles[0].motion != "linear":
            raise NeuroedgeError(
                f"the conventional edge's CBF filter is the closed form for one sphere moving "
                f"linearly; this cloud has {len(policy.obstacles)} obstacle(s)"
                + ("" if len(policy.obstacles) != 1 else
                   f" with motion {policy.obstacles[0].motion!r}"))
        if policy.u_max is not None:
            raise NeuroedgeError("the conventional edge's CBF filter is the closed form without "
                                 "a box on u; this cloud has u_max set")
        self.kind = "cbf"
        K = np.asarray(policy.nominal.K, dtype=float)
        self.m, self.nx = K.shape
        ob = policy.obstacles[0]
        R = ob.radius + policy.margin
        self._K = (-K).astype(F32)
        self._Ap, self._ApA, self._ApB = (np.asarray(a, dtype=F32) for a in (
            policy._Ap, policy._ApA, policy._ApB))
        self._c0 = ob.center.astype(F32)
        self._cv = ob.velocity.astype(F32)
        self._R2 = F32(R) * F32(R)
        self._c1 = F32(policy.alpha1) + F32(policy.alpha2)
        self._c2 = F32(policy.alpha1) * F32(policy.alpha2)
        moving = bool(np.any(ob.velocity))
        self.config = np.concatenate([K.ravel(), ob.center, ob.velocity, [R, policy.alpha1,
                                      policy.alpha2], policy._Ap.ravel(), policy._ApA.ravel(),
                                      policy._ApB.ravel()])
        self.ops = cbf_sphere_ops(self.m, self.nx, moving)

    @property
    def config_bytes(self) -> int:
        """Bytes of the CONFIG datagram (the wire's 48-byte overhead, 8 bytes a float)."""
        return message_bytes(self.config.size)

    def __call__(self, x, t: float = 0.0) -> np.ndarray:
        """``u`` at the measured state ``x`` and time ``t``, computed in fp32 (returned as
        float64 holding the fp32 values).

        Parameters
        ----------
        x : array_like (nx,)
        t : float

        Returns
        -------
        ndarray (m,)
        """
        x32 = np.asarray(x, dtype=F32)
        u_nom = self._K @ x32
        if self.kind == "lqr":
            return u_nom.astype(float)
        # the barrier terms of neuroedge.control.cbf.barrier_terms, in fp32
        c = self._c0 + self._cv * F32(t)
        d = x32[:3] - c
        w = self._Ap @ x32 - self._cv
        pa = self._ApA @ x32
        g = F32(2.0) * (self._ApB.T @ d)
        h = d @ d - self._R2
        hdot = F32(2.0) * (d @ w)
        f = F32(2.0) * (w @ w + d @ pa) + self._c1 * hdot + self._c2 * h
        nrm = np.sqrt(g @ g)
        if not nrm > F32(1e-12):  # unactuated row (d = 0): nothing to project on
            return u_nom.astype(float)
        inv = F32(1.0) / nrm
        g = g * inv
        lam = -f * inv - g @ u_nom
        if lam > F32(0.0):
            u_nom = u_nom + lam * g
        return u_nom.astype(float)


def fly(policy, plant, x0, n_steps: int, dt: float, cut_step: int | None = None):
    """The closed loop of ``policy`` on a copy of ``plant`` from ``x0``; from ``cut_step`` on
    the plant gets ``u = 0`` (the link is cut and nothing computes ``u`` on the edge).

    Parameters
    ----------
    policy : callable
        ``u = policy(x, t)``.
    plant : Plant
        Stepped exactly (``Ad``, ``Bd``) when it exposes them, else through ``step``.
    x0 : array_like
    n_steps : int
    dt : float
    cut_step : int, optional

    Returns
    -------
    x : ndarray (n_run + 1, nx)
    u : ndarray (n_run, m)
        ``n_run < n_steps`` when the state became non-finite (the records end at the last
        finite state).
    """
    x = np.asarray(x0, dtype=float).copy()
    m = int(plant.n_inputs)
    xs, us = [x.copy()], []
    exact = hasattr(plant, "Ad") and hasattr(plant, "Bd")
    if exact:
        Ad, Bd = np.asarray(plant.Ad), np.asarray(plant.Bd)
    else:
        p = copy.deepcopy(plant)
        p.reset(x)
    zero = np.zeros(m)
    with np.errstate(all="ignore"):
        for k in range(n_steps):
            u = zero if cut_step is not None and k >= cut_step else np.asarray(
                policy(x, k * dt), dtype=float).reshape(m)
            x = Ad @ x + Bd @ u if exact else np.asarray(p.step(u), dtype=float).copy()
            if not np.all(np.isfinite(x)):
                break
            us.append(u.copy())
            xs.append(x.copy())
    return np.array(xs), np.array(us).reshape(-1, m)


def judge_row(scn: Scenario, x, u, x_ref, u_ref, cut: int | None, obstacles=(),
              target_ref=None) -> dict:
    """The metrics and verdict of one flown alternative, by the rule of the spiking edge.

    Parameters
    ----------
    scn : Scenario
    x, u : ndarray
        What :func:`fly` returned.
    x_ref, u_ref : ndarray
        The cloud's closed loop on its model (the reference of the error and the deviation).
    cut : int or None
        The scenario's cut step (the error and the target after it).
    obstacles : list of SphereObstacle
    target_ref : ndarray, optional
        The path the verdict's target is measured against (default ``x_ref``): the cloud's
        policy on the plant when the plant is not the cloud's model.

    Returns
    -------
    dict
    """
    n_run = len(u)
    n = len(u_ref)
    finite = n_run == n
    x0n = float(np.linalg.norm(x_ref[0]))
    dev = np.linalg.norm(x - x_ref[:n_run + 1], axis=1)
    ref = x_ref if target_ref is None else target_ref
    c = cut if cut is not None and cut < n_run else 0
    out = {
        "normalized_control_error": normalized_error(u_ref[:n_run], u),
        "normalized_control_error_after_cut": (normalized_error(u_ref[c:n_run], u[c:])
                                               if cut is not None and cut < n_run else None),
        "state_deviation_max": float(dev.max()),
        "state_deviation_rel_max": float(dev.max() / x0n) if x0n > 0 else float("nan"),
        "final_state_norm": float(np.linalg.norm(x[-1])),
        "final_state_rel": float(np.linalg.norm(x[-1]) / x0n) if x0n > 0 else float("nan"),
        "ended_at_s": n_run * scn.dt,
    }
    if x.shape[1] == 6:
        out["final_position_error_m"] = float(np.linalg.norm(x[-1, :3]))
    # the verdict's per-state scale: the cloud's nominal range of each state (or
    # safety.state_scale), as the spiking edge's verdict without its reach floor
    scale = verdict_scale(x_ref, u_ref, None, None, None, scn.safety.state_scale)
    sdev = scaled_deviation(x, x_ref[:n_run + 1], scale)
    sdev_t = scaled_deviation(x, ref[:n_run + 1], scale)
    v, why = assess(finite=finite, dev_max=float(sdev.max()), dev_target=float(sdev_t[c:].max()),
                    params=scn.safety, safe_mode_entered=False,
                    cut=cut is not None and cut < n, ready=None)
    if obstacles:
        om, _ = obstacle_metrics(obstacles, scn.dt, x, x_ref[:n_run + 1])
        out["min_obstacle_clearance_m"] = om["min_obstacle_clearance_plant"]
        out["keepout_entered"] = om["keepout_entered_plant"]
        if om["keepout_entered_plant"] and v != "diverged":
            v = "keepout-entered"
            why = ["keepout-entered: the plant entered a keep-out sphere"] + why
    out["verdict"], out["verdict_reasons"] = v, why
    return out


def _radio(model, nbytes: int) -> dict:
    J = nbytes * 8 * model.radio_J_per_bit
    return {"energy_radio_pJ": J * 1e12, "energy_radio_J": J}


def compare_scenario(scenario: str | Scenario, seed: int = 0, overrides: dict | None = None,
                     osqp_every: int = 10) -> dict:
    """The three alternatives on one scenario.

    Parameters
    ----------
    scenario : str or Scenario
        A built-in name or a scenario.
    seed : int
        The spiking edge's network seed.
    overrides : dict, optional
        Scenario keys (``{"link.schedule": "teach:20"}``) for every alternative.
    osqp_every : int
        For a CBF cloud: every ``osqp_every``-th state the conventional edge visited is solved
        again with OSQP (float64), the cross-check of its closed form
        (``cbf_osqp_max_abs_du``).

    Returns
    -------
    dict
        ``scenario``, ``parameters`` and ``rows`` (one per alternative).
    """
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if overrides:
        scn = scn.with_overrides(overrides)
    scn = scn.with_overrides({"network.seed": seed})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        system = assemble(scn)
    dt, n = scn.dt, scn.n_steps
    cut = scn.schedule.cut_step(dt)
    cut = cut if cut is not None and cut < n else None
    plant, x0, cloud = system.plant, system.x0, system.cloud
    x_ref, u_ref = cloud.x_ref, cloud.u_ref
    nx, m = plant.n_states, plant.n_inputs
    obs = system.obstacles
    model = scn.energy
    rows = []
    # --- the cloud alone
    x, u = fly(system.policy, plant, x0, n, dt)
    step_bytes = message_bytes(nx) + message_bytes(m)
    r = {"alternative": "cloud alone, link up", "messages_down": n + 1, "messages_up": n + 1,
         "bytes": SETUP_BYTES + n * step_bytes, "energy_compute_pJ": 0.0,
         "energy_spikes_pJ": None, "energy_loihi_pJ": None}
    r.update(_radio(model, r["bytes"]))
    r.update(judge_row(scn, x, u, x_ref, u_ref, cut, obs))
    rows.append(r)
    if cut is not None:
        x, u = fly(system.policy, plant, x0, n, dt, cut_step=cut)
        r = {"alternative": f"cloud alone, link cut at {cut * dt:g} s",
             "messages_down": cut + 1, "messages_up": cut + 1,
             "bytes": SETUP_BYTES + cut * step_bytes, "energy_compute_pJ": 0.0,
             "energy_spikes_pJ": None, "energy_loihi_pJ": None}
        r.update(_radio(model, r["bytes"]))
        r.update(judge_row(scn, x, u, x_ref, u_ref, cut, obs))
        rows.append(r)
    # --- the conventional edge
    edge = ConventionalEdge(system.policy, dt)
    x, u = fly(edge, plant, x0, n, dt)
    nbytes = SETUP_BYTES + edge.config_bytes
    e = conventional_edge_energy(model, edge.ops, len(u), nbytes)
    r = {"alternative": f"conventional edge (fp32 {edge.kind.upper()})", "messages_down": 2,
         "messages_up": 1, "bytes": nbytes, "config_floats": int(edge.config.size),
         "energy_compute_pJ": e["energy_compute_pJ"], "energy_per_step_pJ":
         e["energy_per_step_pJ"], "ops_per_step": e["ops_per_step"],
         "energy_spikes_pJ": None, "energy_loihi_pJ": None,
         "energy_radio_pJ": e["energy_radio_pJ"], "energy_radio_J": e["energy_radio_J"]}
    r.update(judge_row(scn, x, u, x_ref, u_ref, cut, obs))
    r["max_abs_x_minus_cloud"] = float(np.max(np.abs(x - x_ref[:len(x)])))
    if edge.kind == "cbf":
        r.update(osqp_check(system.policy, x, u, dt, osqp_every))
    rows.append(r)
    # --- the spiking edge
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run(scn, compare_free=False)
    s, x_end = res.summary, res.records.x[-1]
    x0n = float(np.linalg.norm(x0))
    nb = int(s["bytes_down"] + s["bytes_up"])
    r = {"alternative": "spiking edge", "messages_down": s["messages_down"],
         "messages_up": s["messages_up"], "bytes": nb,
         "energy_compute_pJ": s["energy_loihi_ops_pJ"],
         "energy_spikes_pJ": s["energy_pJ"], "energy_loihi_pJ": s["energy_loihi_ops_pJ"],
         "spikes": s["spikes"], "energy_radio_pJ": s["energy_radio_pJ"],
         "energy_radio_J": s["energy_radio_J"],
         "normalized_control_error": s["normalized_control_error"],
         "normalized_control_error_after_cut": s.get("normalized_control_error_after_cut"),
         "state_deviation_max": s["state_deviation_max"],
         "state_deviation_rel_max": s["state_deviation_max_rel_x0"],
         "final_state_norm": float(np.linalg.norm(x_end)),
         "final_state_rel": float(np.linalg.norm(x_end) / x0n) if x0n > 0 else float("nan"),
         "final_position_error_m": s.get("final_position_error_m"),
         "min_obstacle_clearance_m": s.get("min_obstacle_clearance_plant"),
         "keepout_entered": s.get("keepout_entered_plant"),
         "verdict": s["verdict"], "verdict_reasons": list(s["verdict_reasons"]),
         "ended_at_s": s["ended_at_s"]}
    rows.append(r)
    return {"scenario": scn.name, "seed": seed, "overrides": dict(overrides or {}),
            "cut_s": None if cut is None else cut * dt, "steps": n, "n_states": nx,
            "n_inputs": m, "radio_J_per_bit": model.radio_J_per_bit,
            "energy_model": model.as_dict(), "rows": rows,
            "findings": findings(rows)}


def osqp_check(policy: CBFSafetyFilter, x, u, dt: float, every: int = 10) -> dict:
    """The conventional edge's fp32 closed form against OSQP (float64) at the states it
    visited (every ``every``-th step).

    Parameters
    ----------
    policy : CBFSafetyFilter
        The cloud's filter (its nominal, sphere, rates and margin are reused).
    x, u : ndarray
        The conventional edge's states and inputs.
    dt : float
    every : int

    Returns
    -------
    dict
        ``cbf_osqp_max_abs_du`` (over the checked states), ``cbf_osqp_checked``,
        ``cbf_osqp_active`` (how many of them had the filter active in OSQP's answer).
    """
    ref = CBFSafetyFilter(policy.nominal, policy.obstacles, policy.A, policy.B, dt,
                          policy.alpha1, policy.alpha2, policy.u_max, solver="osqp",
                          margin=policy.margin)
    ks = range(0, len(u), max(1, int(every)))
    du = [float(np.max(np.abs(ref(x[k], k * dt) - u[k]))) for k in ks]
    return {"cbf_osqp_max_abs_du": max(du), "cbf_osqp_checked": len(du),
            "cbf_osqp_active": int(sum(ref.active_log)),
            "u_max_abs": float(np.max(np.abs(u)))}


def findings(rows: list[dict]) -> list[str]:
    """Plain sentences: which alternative is cheaper on the edge, which holds the plant, what
    the spiking edge buys over the conventional one.

    Parameters
    ----------
    rows : list of dict
        The rows of :func:`compare_scenario`.

    Returns
    -------
    list of str
    """
    by = {r["alternative"].split(" (")[0].split(",")[0]: r for r in rows}
    conv, snn = by["conventional edge"], by["spiking edge"]
    cloud = [r for r in rows if r["alternative"].startswith("cloud alone")]
    out = []

    def total(r, compute):
        return (compute or 0.0) + r["energy_radio_pJ"]

    ce = total(conv, conv["energy_compute_pJ"])
    out.append(
        f"energy on the edge (compute + radio): conventional {ce:.3g} pJ; spiking "
        f"{total(snn, snn['energy_spikes_pJ']):.3g} pJ counting spikes only, "
        f"{total(snn, snn['energy_loihi_pJ']):.3g} pJ at Loihi's op level; cloud alone "
        + ", ".join(f"{total(r, 0.0):.3g} pJ ({r['alternative'][13:]})" for r in cloud) + ".")
    out.append(f"compute alone: conventional {conv['energy_compute_pJ']:.3g} pJ against "
               f"{snn['energy_spikes_pJ']:.3g} pJ (spikes) and {snn['energy_loihi_pJ']:.3g} pJ "
               f"(Loihi ops): the spiking edge's compute is "
               f"{snn['energy_spikes_pJ'] / conv['energy_compute_pJ']:.3g}x (spikes) and "
               f"{snn['energy_loihi_pJ'] / conv['energy_compute_pJ']:.3g}x (Loihi) the "
               f"conventional edge's; its radio is "
               f"{snn['energy_radio_pJ'] / conv['energy_radio_pJ']:.3g}x.")
    held = [r["alternative"] for r in rows if r["verdict"] == "ok"]
    out.append("holds the plant (verdict ok): " + (", ".join(held) if held else "none") + ".")
    s_tot = total(snn, snn["energy_spikes_pJ"])
    cheaper = ("the conventional edge is cheaper on the edge, counted in full (compute + "
               f"radio): {s_tot / ce:.3g}x less than the spiking edge even counting its spikes "
               "alone" if ce < s_tot else
               f"the spiking edge (spikes only) is cheaper in full: {ce / s_tot:.3g}x")
    if snn["energy_spikes_pJ"] < conv["energy_compute_pJ"]:
        cheaper += (" (the spikes alone cost less than the fp32 operations, but the radio the "
                    "spiking edge needs outweighs it)")
    if conv["verdict"] == "ok" and snn["verdict"] == "ok":
        out.append(f"both edges hold the plant; {cheaper}; the conventional edge follows the "
                   "cloud to fp32 rounding: the network buys nothing measurable here.")
    elif conv["verdict"] == "ok":
        out.append(f"the conventional edge holds the plant and the spiking edge does not "
                   f"({snn['verdict']}); {cheaper}: the network buys nothing here.")
    elif snn["verdict"] == "ok":
        out.append(f"the spiking edge holds the plant and the conventional edge does not "
                   f"({conv['verdict']}); {cheaper}.")
    else:
        out.append(f"neither edge holds the plant (conventional {conv['verdict']}, spiking "
                   f"{snn['verdict']}); {cheaper}.")
    return out


def compare(scenarios=DEFAULT_SCENARIOS, seed: int = 0, overrides: dict | None = None,
            progress=None) -> dict:
    """:func:`compare_scenario` on each scenario (what ``neuroedge compare`` writes).

    Parameters
    ----------
    scenarios : sequence of str
    seed : int
    overrides : dict, optional
    progress : callable, optional
        ``progress(done, total, label)``.

    Returns
    -------
    dict
        ``parameters`` and ``scenarios`` (one :func:`compare_scenario` each).
    """
    scenarios = list(scenarios)
    if not scenarios:
        raise NeuroedgeError("compare: give at least one scenario")
    for name in scenarios:  # every scenario is checked before anything runs
        scn = name if isinstance(name, Scenario) else load_scenario(name)
        if overrides:
            scn = scn.with_overrides(overrides)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ConventionalEdge(assemble(scn).policy, scn.dt)
    out = []
    for i, name in enumerate(scenarios):
        if progress is not None:
            progress(i, len(scenarios), str(name))
        out.append(compare_scenario(name, seed, overrides))
    if progress is not None:
        progress(len(scenarios), len(scenarios), "done")
    return {"parameters": {"seed": seed, "overrides": dict(overrides or {}),
                           "setup_bytes": SETUP_BYTES,
                           "cloud_alone": "STATE up and CONTROL down every control step; after "
                                          "a cut the plant gets u = 0",
                           "conventional_edge": "HELLO, WELCOME, CONFIG (the policy's "
                                                "parameters) once; the policy in fp32 each "
                                                "step"},
            "scenarios": out}


TABLE_COLUMNS = ("scenario", "alternative", "verdict", "energy_compute_pJ", "energy_spikes_pJ",
                 "energy_radio_pJ", "messages", "error_after_cut", "final", "min_clearance_m")


def compare_table(result: dict) -> list[dict]:
    """The flat table of a :func:`compare` result: one row per scenario and alternative.

    Parameters
    ----------
    result : dict

    Returns
    -------
    list of dict
        :data:`TABLE_COLUMNS`; ``final`` is the final distance to the target (m) on the
        rendezvous, ``|x_final| / |x0|`` elsewhere; ``energy_compute_pJ`` of the spiking edge is
        Loihi's op level, ``energy_spikes_pJ`` its spikes alone.
    """
    rows = []
    for sc in result["scenarios"]:
        for r in sc["rows"]:
            final = r.get("final_position_error_m")
            if final is None and r.get("final_state_rel") is not None:
                final = r["final_state_rel"]
            err = r.get("normalized_control_error_after_cut")
            if err is None:
                err = r.get("normalized_control_error")
            rows.append({
                "scenario": sc["scenario"], "alternative": r["alternative"],
                "verdict": r["verdict"], "energy_compute_pJ": r["energy_compute_pJ"],
                "energy_spikes_pJ": r.get("energy_spikes_pJ"),
                "energy_radio_pJ": r["energy_radio_pJ"],
                "messages": int(r["messages_down"] + r["messages_up"]),
                "error_after_cut": err, "final": final,
                "min_clearance_m": r.get("min_obstacle_clearance_m")})
    return rows


def _fmt(v, fmt="{:.3g}"):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return fmt.format(v)


@register("compare", order=45)
def compare_section(out, quick: bool) -> Section:
    """Front-page section: the three alternatives side by side (quick: the workbench only).

    Parameters
    ----------
    out : Path
    quick : bool

    Returns
    -------
    Section
    """
    from neuroedge.report.compare_figures import fig_compare

    names = ("linear", "linear-autonomy") if quick else DEFAULT_SCENARIOS
    res = compare(names)
    fig = fig_compare(res["scenarios"], out / "compare.png")
    rows = [{k: (_fmt(v) if isinstance(v, float) else v) for k, v in r.items()}
            for r in compare_table(res)]
    text = ("The cloud alone (every step over the link), a conventional edge (the cloud sends "
            "its policy's parameters once; the edge computes it in fp32) and the spiking edge, "
            "on the same plant. Energy on the edge: compute (the conventional edge's operation "
            "count at 45 nm fp32; the spiking edge at Loihi's op level, its spikes alone "
            "beside it) and radio. " + " ".join(
                f"**{sc['scenario']}**: " + " ".join(sc["findings"][1:])
                for sc in res["scenarios"]))
    return Section(title="The alternatives side by side: cloud alone, conventional edge, "
                         "spiking edge", text=text, columns=list(TABLE_COLUMNS), rows=rows,
                   figures={"energy on the edge, compute and radio": fig},
                   command="neuroedge compare " + " ".join(names))
