"""The plant suite (``neuroedge suite``): every suite plant under every condition, the spiking
edge (``network.config = "auto"``, ``handover:T``) and the conventional edge side by side.

A measurement of what the edge holds, not a target: every plant and condition runs the same
built-in ``auto`` scenario; nothing is tuned per plant.

Conditions (:data:`CONDITIONS`), each applied to the plant the edge drives while the cloud's
model stays the nominal linearisation:

* ``nominal``;
* ``noise-1%``, ``noise-3%``: Gaussian noise on every measured state, std 1 % (3 %) of that
  state's range over the cloud's nominal closed loop (a state that never moves gets none);
  the edge, the cloud's checks and the verdict see the measured state (the verdict's reference,
  the cloud's policy on a copy of the plant, sees the same noise draws);
* ``delay-50ms``, ``delay-100ms``: the input reaches the plant 5 (10) control steps late;
* ``mismatch+25%``, ``mismatch-25%``: the true plant's physical parameters (masses, inertias,
  stiffnesses, ``mu``: :mod:`neuroedge.plants.suite`) times 1.25 (0.75);
* ``actuator-30%``: the actuator gain drops by 30 % at mid-run;
* ``track-step``, ``track-sine``: the plant starts at rest and the cloud tracks a reference on
  the first state, ``r = a`` (step) or ``r = a sin(0.5 t)`` with ``a = |x0[0]|`` of the nominal
  entry, through ``u = -K (x - x_r) + u_ff``, ``x_r = r e_0``, ``u_ff = -B^+ A x_r`` (the
  model's static inversion);
* ``disturbance``: a constant input disturbance of 10 % of each input's peak ``|u|`` on the
  nominal run, unknown to the cloud.

The conventional edge is flown on an identical copy of each cell's plant: the cloud sends ``K``
(and, when tracking, the reference's amplitude and frequency) once, the edge computes the
policy in fp32 (:class:`neuroedge.studies.compare.ConventionalEdge`, :class:`TrackingEdge`),
and it is judged by the same rule from the same handover step.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from neuroedge.control import lqr
from neuroedge.control.lqr import LQRController
from neuroedge.energy import EnergyModel, OpCount, conventional_edge_energy, lqr_ops
from neuroedge.errors import NeuroedgeError
from neuroedge.link.wire import message_bytes
from neuroedge.plants import suite as ps
from neuroedge.plants.lti import LTIPlant
from neuroedge.plants.zoo import DT
from neuroedge.sim.runner import run
from neuroedge.studies.compare import (
    F32,
    SETUP_BYTES,
    ConventionalEdge,
    fly,
    judge_row,
)
from neuroedge.studies.frontpage import Section, register

CONDITIONS = ("nominal", "noise-1%", "noise-3%", "delay-50ms", "delay-100ms", "mismatch+25%",
              "mismatch-25%", "actuator-30%", "track-step", "track-sine", "disturbance")

SINE_RAD_S = 0.5
DISTURBANCE_SHARE = 0.1
CHANGE_GAIN = 0.7


class TrackingPolicy:
    """The cloud's tracking policy ``u = -K (x - r(t) e_0) + u_ff(t)``, ``u_ff = -B^+ A e_0 r``.

    Parameters
    ----------
    K : ndarray (m, nx)
    A, B : ndarray
        The cloud's model.
    amplitude : float
    kind : {"step", "sine"}
    """

    def __init__(self, K, A, B, amplitude: float, kind: str):
        self.K = np.asarray(K, dtype=float)
        nx = self.K.shape[1]
        e0 = np.zeros(nx)
        e0[0] = 1.0
        self.e0 = e0
        self.ff = -np.linalg.pinv(np.asarray(B, dtype=float)) @ (np.asarray(A) @ e0)
        self.amplitude, self.kind = float(amplitude), kind

    def r(self, t: float) -> float:
        """The reference at ``t``.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        float
        """
        return self.amplitude * (1.0 if self.kind == "step" else math.sin(SINE_RAD_S * t))

    def __call__(self, x, t: float = 0.0) -> np.ndarray:
        """``u`` at the measured state ``x`` and time ``t``.

        Parameters
        ----------
        x : array_like (nx,)
        t : float

        Returns
        -------
        ndarray (m,)
        """
        r = self.r(t)
        return -self.K @ (np.asarray(x, dtype=float) - r * self.e0) + r * self.ff


class TrackingEdge:
    """:class:`TrackingPolicy` computed on the edge in fp32 from ``K``, ``u_ff`` per unit
    reference, the amplitude and (sine) the frequency, sent once.

    Parameters
    ----------
    policy : TrackingPolicy
    """

    def __init__(self, policy: TrackingPolicy):
        self.p = policy
        m, nx = policy.K.shape
        self._K = (-policy.K).astype(F32)
        self._Ke0 = (policy.K @ policy.e0 + policy.ff).astype(F32)  # u = -K x + r (K e0 + ff)
        self.config = np.concatenate([policy.K.ravel(), policy.ff, [policy.amplitude,
                                                                     SINE_RAD_S]])
        # -K x (m nx MAC), r (K e0 + ff) added (m MAC); the sine: one mult (w t), the sine
        # counted as tanh_macs MACs, one mult by the amplitude
        sine = policy.kind == "sine"
        self.sine_macs = EnergyModel().tanh_macs if sine else 0
        self.ops = lqr_ops(m, nx) + OpCount(mac=m + int(self.sine_macs), mult=2 if sine else 0)

    def __call__(self, x, t: float = 0.0) -> np.ndarray:
        """``u`` at ``x`` and ``t``, computed in fp32 (returned as float64).

        Parameters
        ----------
        x : array_like (nx,)
        t : float

        Returns
        -------
        ndarray (m,)
        """
        x32 = np.asarray(x, dtype=F32)
        if self.p.kind == "step":
            r = F32(self.p.amplitude)
        else:
            r = F32(self.p.amplitude) * np.sin(F32(SINE_RAD_S) * F32(t), dtype=F32)
        return (self._K @ x32 + r * self._Ke0).astype(float)


def cell(name: str, condition: str, seed: int = 0) -> dict:
    """What one (plant, condition, seed) cell runs: the plant, its model, the cloud's policy.

    Parameters
    ----------
    name : str
        A suite plant (:func:`neuroedge.plants.suite.names`).
    condition : str
        One of :data:`CONDITIONS`.
    seed : int
        The network seed (also the noise's).

    Returns
    -------
    dict
        ``plant``, ``model`` (LTIPlant), ``exact`` (the plant is the cloud's model), ``policy``,
        ``x0``, ``duration``, ``handover``.
    """
    if condition not in CONDITIONS:
        raise NeuroedgeError(f"unknown suite condition {condition!r}; the suite has "
                             f"{', '.join(CONDITIONS)}")
    scale = {"mismatch+25%": 1.25, "mismatch-25%": 0.75}.get(condition, 1.0)
    z = ps.plant(name, scale)
    nominal = ps.plant(name)
    A, B = nominal.cloud_model.A, nominal.cloud_model.B
    K = lqr(A, B, z.Q, z.R)
    x0 = np.asarray(nominal.plant.state, dtype=float).copy()
    policy = LQRController(A, B, z.Q, z.R)
    n = int(round(z.duration / DT))
    # the cloud's nominal closed loop on its model: the noise's range, the disturbance's size
    xs_nom, us_nom = fly(policy, nominal.cloud_model, x0, n, DT)
    plant = z.plant
    if condition.startswith("track"):
        x0 = np.zeros_like(x0)
        policy = TrackingPolicy(K, A, B, abs(nominal.plant.state[0]), condition.split("-")[1])
        plant.reset(x0)
    if condition.startswith("noise"):
        share = 0.01 if condition == "noise-1%" else 0.03
        std = share * (xs_nom.max(axis=0) - xs_nom.min(axis=0))
        plant = ps.ConditionedPlant(plant, noise_std=std, seed=seed)
    elif condition.startswith("delay"):
        plant = ps.ConditionedPlant(plant, delay_steps=5 if condition == "delay-50ms" else 10)
    elif condition == "actuator-30%":
        plant = ps.ConditionedPlant(plant, change_at=n // 2, gain_after=CHANGE_GAIN)
    elif condition == "disturbance":
        plant = ps.ConditionedPlant(
            plant, disturbance=DISTURBANCE_SHARE * np.abs(us_nom).max(axis=0))
    model = LTIPlant(A, B, DT, x0)
    exact = isinstance(plant, LTIPlant) and scale == 1.0
    return {"plant": plant, "model": model, "exact": exact, "policy": policy, "x0": x0,
            "duration": z.duration, "handover": z.handover, "n_steps": n}


def conventional_beside(policy, plant, model, x0, n_steps: int, handover_step: int,
                        exact: bool, energy: EnergyModel | None = None) -> dict:
    """The conventional edge flown on a copy of ``plant``, judged as the spiking edge is: its
    divergence against the cloud's path on its model, its target (from ``handover_step``)
    against the cloud's own policy on the plant when the plant is not the model.

    Parameters
    ----------
    policy : LQRController or TrackingPolicy
        The cloud's policy.
    plant : Plant
        The plant the spiking edge will drive (copied, not stepped).
    model : LTIPlant
        The cloud's model.
    x0 : ndarray
    n_steps, handover_step : int
    exact : bool
        The plant is the cloud's model.
    energy : EnergyModel, optional

    Returns
    -------
    dict
        ``conv_*`` (verdict, reasons, error after the cut, final ``|x| / |x0|``, energy,
        messages), ``cloud_holds`` (the cloud's own policy keeps the plant within the
        divergence band), ``cloud_final_rel`` and ``state_norm`` (the ``|x0|`` of the relative
        figures; the largest ``|x|`` of the cloud's path when ``x0 = 0``).
    """
    energy = energy or EnergyModel()
    n = n_steps
    edge = TrackingEdge(policy) if isinstance(policy, TrackingPolicy) else ConventionalEdge(
        policy, DT)
    x_ref, u_ref = fly(policy, model, x0, n, DT)
    target, cloud_holds = None, True
    x0n = float(np.linalg.norm(x_ref[0])) or 1.0
    scn = _auto_scenario()
    if not exact:  # judged against the cloud's own policy on this plant, as the spiking edge
        # is (unless that diverged: then against the model's path, as it is then)
        xt, ut = fly(policy, plant, x0, n, DT)
        if len(ut) == n:
            target, u_ref = xt, ut
        # the project's divergence rule applied to the cloud's own policy on this plant
        cloud_holds = len(ut) == n and bool(
            np.linalg.norm(xt - x_ref, axis=1).max() <= scn.safety.divergence_factor * x0n)
    xc, uc = fly(edge, plant, x0, n, DT)
    j = judge_row(scn, xc, uc, x_ref, u_ref, handover_step, target_ref=target)
    e = conventional_edge_energy(energy, edge.ops, len(uc),
                                 SETUP_BYTES + message_bytes(edge.config.size))
    ref = x_ref if target is None else target
    xn = float(np.linalg.norm(x_ref[0])) or float(np.linalg.norm(x_ref, axis=1).max())
    return {"cloud_holds": cloud_holds, "conv_verdict": j["verdict"],
            "conv_verdict_reasons": j["verdict_reasons"],
            "conv_error_after_cut": j["normalized_control_error_after_cut"],
            "conv_final_rel": float(np.linalg.norm(xc[-1]) / xn),
            "conv_energy_compute_pJ": e["energy_compute_pJ"],
            "conv_energy_radio_pJ": e["energy_radio_pJ"], "conv_messages": 3,
            "cloud_final_rel": float(np.linalg.norm(ref[-1]) / xn), "state_norm": xn}


def run_cell(name: str, condition: str, seed: int = 0, energy: EnergyModel | None = None
             ) -> dict:
    """One cell: the spiking edge under ``auto`` and the conventional edge on the same plant.

    Parameters
    ----------
    name, condition : str
    seed : int
    energy : EnergyModel, optional
        The conventional edge's figures (default: the scenario's defaults).

    Returns
    -------
    dict
        The cell, the spiking edge's verdict, reasons and figures, and the conventional edge's
        (keys ``conv_*``).
    """
    c = cell(name, condition, seed)
    plant, model, policy, x0, n = c["plant"], c["model"], c["policy"], c["x0"], c["n_steps"]
    ho = int(round(c["handover"] / DT))
    out = {"plant": name, "condition": condition, "seed": seed, "duration": c["duration"],
           "handover_deadline": c["handover"]}
    # --- the conventional edge, on a copy of the plant as the spiking edge gets it
    conv = conventional_beside(policy, plant, model, x0, n, ho, c["exact"], energy)
    xn = conv.pop("state_norm")
    out.update(conv)
    # --- the spiking edge
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = run("auto", plant=plant, controller=policy,
                      cloud_model=None if c["exact"] else model,
                      overrides={"network.seed": seed, "simulation.duration": c["duration"],
                                 "link.schedule": f"handover:{c['handover']}"})
    except NeuroedgeError as exc:
        out.update({"verdict": "refused", "verdict_reasons": [f"refused: {exc}"]})
        return out
    s = res.summary
    xe = res.records.x
    out.update({
        "verdict": s["verdict"], "verdict_reasons": list(s.get("verdict_reasons") or []),
        "ready_at_s": s.get("ready_at_s"), "handover_at_s": s.get("handover_at_s"),
        "error_after_cut": s.get("normalized_control_error_after_cut"),
        "deviation_rel_after_handover": s.get("state_deviation_rel_max_vs_cloud_on_plant",
                                              s.get("state_deviation_rel_max_after_handover")),
        "final_rel": float(np.linalg.norm(xe[-1]) / xn),
        "ended_at_s": s.get("ended_at_s"), "spikes": s.get("spikes"),
        "energy_spikes_pJ": s.get("energy_pJ"), "energy_loihi_pJ": s.get("energy_loihi_ops_pJ"),
        "energy_radio_pJ": s.get("energy_radio_pJ"),
        "messages": int(s.get("messages_down", 0) + s.get("messages_up", 0)),
        "teaching_design": s.get("teaching_design")})
    return out


_AUTO = {}


def _auto_scenario():
    if "scn" not in _AUTO:
        from neuroedge.config.scenario import load_scenario

        _AUTO["scn"] = load_scenario("auto")
    return _AUTO["scn"]


def suite_study(seeds: int = 3, names=None, conditions=None, progress=None) -> list[dict]:
    """Every suite plant (or ``names``) under every condition (or ``conditions``), seeds
    ``0 .. seeds - 1``.

    Parameters
    ----------
    seeds : int
    names, conditions : list of str, optional
    progress : callable, optional
        ``progress(done, total, label)``.

    Returns
    -------
    list of dict
        One :func:`run_cell` record per run.
    """
    if seeds < 1:
        raise NeuroedgeError(f"seeds must be >= 1, got {seeds}")
    names = list(names) if names else ps.names()
    conditions = list(conditions) if conditions else list(CONDITIONS)
    for nm in names:
        if nm not in ps.names():
            raise NeuroedgeError(f"unknown suite plant {nm!r}; the suite has "
                                 f"{', '.join(ps.names())}")
    for cnd in conditions:
        if cnd not in CONDITIONS:
            raise NeuroedgeError(f"unknown suite condition {cnd!r}; the suite has "
                                 f"{', '.join(CONDITIONS)}")
    total = len(names) * len(conditions) * seeds
    out, done = [], 0
    for nm in names:
        for cnd in conditions:
            for s in range(seeds):
                if progress is not None:
                    progress(done, total, f"{nm} {cnd} seed {s}")
                out.append(run_cell(nm, cnd, s))
                done += 1
    if progress is not None:
        progress(total, total, "done")
    return out


def suite_table(records: list[dict]) -> list[dict]:
    """One row per (plant, condition): verdict counts over seeds for both edges, the most
    common reason, medians.

    Parameters
    ----------
    records : list of dict
        From :func:`suite_study`.

    Returns
    -------
    list of dict
    """
    rows = []
    keys = list(dict.fromkeys((r["plant"], r["condition"]) for r in records))
    for nm, cnd in keys:
        rs = [r for r in records if r["plant"] == nm and r["condition"] == cnd]
        rows.append({
            "plant": nm, "condition": cnd, "seeds": len(rs),
            "spiking": _counts(r["verdict"] for r in rs),
            "spiking_ok": sum(r["verdict"] == "ok" for r in rs),
            "reason": _common([_short(r["verdict_reasons"]) for r in rs]),
            "conventional": _counts(r["conv_verdict"] for r in rs),
            "conventional_ok": sum(r["conv_verdict"] == "ok" for r in rs),
            "conventional_reason": _common([_short(r["conv_verdict_reasons"]) for r in rs]),
            "deviation_rel_median": _med(r.get("deviation_rel_after_handover") for r in rs),
            "final_rel_median": _med(r.get("final_rel") for r in rs),
            "conv_final_rel_median": _med(r.get("conv_final_rel") for r in rs),
            "cloud_final_rel": rs[0]["cloud_final_rel"],
            "cloud_holds": all(r.get("cloud_holds", True) for r in rs),
            "error_after_cut_median": _med(r.get("error_after_cut") for r in rs),
            "spikes_median": _med(r.get("spikes") for r in rs),
            "ready": sum(r.get("ready_at_s") is not None for r in rs),
        })
    return rows


def _counts(vs) -> dict:
    out = {}
    for v in vs:
        out[v] = out.get(v, 0) + 1
    return out


def _short(reasons) -> str:
    return "; ".join(reasons)[:160] if reasons else ""


def _common(vals) -> str:
    vals = [v for v in vals if v]
    return max(set(vals), key=vals.count) if vals else ""


def _med(vals):
    v = [x for x in vals if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return float(np.median(v)) if v else None


def share_ok(rows: list[dict], need: float = 0.9) -> dict:
    """How many cells are ``ok`` in at least ``need`` of their seeds, for each edge.

    Parameters
    ----------
    rows : list of dict
        From :func:`suite_table`.
    need : float

    Returns
    -------
    dict
        ``cells``, ``spiking_ok_cells``, ``conventional_ok_cells``.
    """
    return {"cells": len(rows),
            "spiking_ok_cells": sum(r["spiking_ok"] >= need * r["seeds"] for r in rows),
            "conventional_ok_cells": sum(r["conventional_ok"] >= need * r["seeds"]
                                         for r in rows)}


@register("suite", order=46)
def suite_section(out, quick: bool) -> Section:
    """Front-page section: the plant suite (quick: the nominal condition, one seed; else every
    condition, three seeds).

    Parameters
    ----------
    out : Path
    quick : bool

    Returns
    -------
    Section
    """
    conditions = ["nominal"] if quick else list(CONDITIONS)
    seeds = 1 if quick else 3
    rows = suite_table(suite_study(seeds, conditions=conditions))
    tally = share_ok(rows)
    text = (f"Every suite plant under {len(conditions)} condition(s), {seeds} seed(s) each, "
            f"the built-in scenario `auto` (handover at the plant's deadline) beside the "
            f"conventional edge (the cloud's gain in fp32) on the same plant. Cells ok in at "
            f"least 90 % of their seeds: spiking edge {tally['spiking_ok_cells']} of "
            f"{tally['cells']}, conventional edge {tally['conventional_ok_cells']} of "
            f"{tally['cells']}. A measurement of what the edge holds, nothing tuned per plant.")
    cols = ["plant", "condition", "spiking", "conventional", "final_rel_median",
            "conv_final_rel_median", "reason"]
    table = [{"plant": r["plant"], "condition": r["condition"],
              "spiking": ", ".join(f"{k} {v}/{r['seeds']}" for k, v in r["spiking"].items()),
              "conventional": ", ".join(f"{k} {v}/{r['seeds']}"
                                        for k, v in r["conventional"].items()),
              "final_rel_median": _fmt3(r["final_rel_median"]),
              "conv_final_rel_median": _fmt3(r["conv_final_rel_median"]),
              "reason": r["reason"][:120]} for r in rows]
    return Section(title="The plant suite: what the edge holds, beside a conventional edge",
                   text=text, columns=cols, rows=table,
                   command=f"neuroedge suite --seeds {seeds}"
                   + (" --condition nominal" if quick else ""))


def _fmt3(v):
    return "-" if v is None else f"{v:.3g}"


__all__ = ["CONDITIONS", "TrackingEdge", "TrackingPolicy", "cell", "conventional_beside",
           "run_cell",
           "share_ok", "suite_section", "suite_study", "suite_table"]
