"""``neuroedge.run``: one scenario, end to end. The CLI calls exactly this."""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from neuroedge.control.autoconfig import autoconfigure, config_floats
from neuroedge.errors import NeuroedgeError
from neuroedge.experiments.build import (
    build_controller,
    build_obstacles,
    build_plant,
    build_sensing,
)
from neuroedge.experiments.loop import Records, closed_loop
from neuroedge.experiments.metrics import normalized_error, obstacle_metrics, summarize
from neuroedge.experiments.monitor import Monitor, verdict
from neuroedge.experiments.readiness import ReadinessCheck
from neuroedge.experiments.scenario import Scenario, from_dict, load_scenario
from neuroedge.experiments.teaching import TeachingParams, probe_signal, rehearse
from neuroedge.io import atomic_write, write_json
from neuroedge.link import CloudService, InProcessLink
from neuroedge.link.messages import UP_KINDS, Kind
from neuroedge.plants.lti import as_vector
from neuroedge.snn import EdgeNetwork, NetworkParams


@dataclass
class RunResult:
    """What one run produced: the labelled dataset and its summary."""

    scenario: Scenario
    dataset: xr.Dataset
    summary: dict
    records: Records

    def write(self, out: str | Path, figures: bool = True) -> Path:
        """Write ``result.nc``, the figures and, last, ``summary.json`` into ``out``."""
        return write_result(self, out, figures=figures)


def run(
    scenario: Scenario | str | Path,
    *,
    plant=None,
    controller=None,
    cloud_model=None,
    overrides: dict | None = None,
    link=None,
    progress=None,
    compare_free: bool = True,
) -> RunResult:
    """Run one scenario: the cloud teaches the edge network, which drives the plant.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A scenario, a built-in name (``"linear"``) or a TOML file.
    plant : Plant, optional
        Your own plant (default: the scenario's ``[plant]``). Plants exposing exact ``Ad``,
        ``Bd`` are stepped inside the compiled kernel; others from Python through ``step``.
    controller : callable, optional
        Your own cloud controller ``u = policy(x, t)`` (default: the scenario's).
    cloud_model : LTIPlant, optional
        The cloud's model of the plant, used for its reference trajectory (default: ``plant``
        when it is LTI, else the scenario's ``[plant]``).
    overrides : dict, optional
        Dotted scenario keys to replace (``{"network.N": 50}``).
    link : callable, optional
        ``link(cloud, faults, seed) -> Link``; default: :class:`~neuroedge.link.InProcessLink`.
    progress : callable, optional
        ``progress(n_done, n_total)``.
    compare_free : bool
        With obstacles: also run the same scenario without them (same seed and N) and report
        ``energy_increase_vs_free``.
    """
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if overrides:
        scn = scn.with_overrides(overrides)
    dt, n_steps = scn.dt, scn.n_steps
    if plant is None:
        plant = build_plant(scn.plant, dt)
    if not np.all(np.isfinite(np.asarray(plant.state, dtype=float))):
        raise NeuroedgeError("the plant's initial state contains NaN or inf")
    if abs(float(plant.dt) - dt) > 1e-12:
        raise NeuroedgeError(f"plant.dt ({plant.dt}) differs from simulation.dt ({dt})")
    if cloud_model is None:
        if not hasattr(plant, "Ad"):
            raise NeuroedgeError(
                "your plant is not LTI (no Ad, Bd): pass cloud_model=, the cloud's model of it "
                "(an LTIPlant, e.g. its linearisation); the cloud cannot compute u without one")
        cloud_model = plant
    obstacles = build_obstacles(scn.obstacles, cloud_model)
    policy = controller if controller is not None else build_controller(
        scn.controller, cloud_model, obstacles)
    x0 = as_vector("x0", plant.state, plant.n_states).copy()
    m = plant.n_inputs
    e_th = np.asarray(scn.e_th if len(scn.e_th) == m else scn.e_th * m, dtype=float)
    if e_th.size != m:
        raise NeuroedgeError(f"link.e_th has {len(scn.e_th)} entries, the plant has {m} inputs")

    net_params, tp, net_config, cloud_mode = scn.network, scn.teaching, None, scn.cloud
    if scn.network_config == "auto":
        net_params, tp, net_config = auto_params(scn, cloud_model, policy, x0)
        cloud_mode = net_config["cloud"]
    cloud = CloudService(policy, cloud_model.Ad, cloud_model.Bd, x0, dt, n_steps, cloud_mode)
    if not np.all(np.isfinite(cloud.x_ref)):
        bad = int(np.argmax(~np.all(np.isfinite(cloud.x_ref), axis=1)))
        raise NeuroedgeError(
            f"the cloud's own closed loop on its model becomes NaN or inf at t={bad * dt:g}: "
            "the controller does not keep the cloud's model finite")
    window = policy.interaction_window() if hasattr(policy, "interaction_window") else None
    make_link = link or (lambda c, f, s: InProcessLink(c, f, seed=s))
    lk = make_link(cloud, scn.faults, scn.network.seed)
    sensing = build_sensing(scn, cloud_model, obstacles, scn.network.seed)
    if net_config is not None:
        # the one set-up message: every number the cloud chose, sent down before the run
        lk.send_blob(Kind.CONFIG, 0, 0.0, net_config["setup_floats"])
    net = EdgeNetwork(net_params, m, plant.n_states, dt)
    safety = scn.safety
    monitor = Monitor(safety, net.x_scale)
    if tp.design == "rehearsal":  # the edge was taught in the rehearsal box too
        monitor.widen(tp.state_range if tp.state_range is not None else np.abs(x0) * 1.2)
    x0n = float(np.linalg.norm(x0))
    bound = safety.divergence_factor * (x0n if x0n > 0 else 1.0)

    def stop(xb, n0):
        """The run has failed: a non-finite state, or too far from the cloud's path."""
        with np.errstate(all="ignore"):
            d = np.linalg.norm(xb - cloud.x_ref[n0:n0 + len(xb)], axis=1)
        bad = ~np.isfinite(d) | (d > bound)
        return int(np.argmax(bad)) if bad.any() else None
    if tp.design == "probe" and cloud_mode != "measured":
        raise NeuroedgeError("teaching.design = 'probe' needs simulation.cloud = 'measured' "
                             "(only then does the cloud's u react to the probed state)")
    check = None
    if scn.schedule.kind == "handover":
        check = ReadinessCheck(cloud.Ad, cloud.Bd, policy, dt, n_steps,
                               safety.max_deviation_rel * (x0n if x0n > 0 else 1.0), x0n,
                               seed=net_params.seed)
    phase = {}
    t0 = time.perf_counter()
    try:
        if tp.design == "rehearsal":
            phase = rehearse(net, lk, cloud, tp, x0, net_params.seed)
        spikes_rehearsal = net.spike_count
        net.counters[:] = 0  # the live run's counts start here
        probe = (probe_signal(tp, n_steps, dt, cloud.u_ref, net_params.seed)
                 if tp.design == "probe" else None)
        t_live = time.perf_counter()
        rec = closed_loop(
            net, plant, lk, scn.schedule, n_steps=n_steps, dt=dt, e_th=e_th,
            cloud_mode=cloud_mode, k_anneal=net_params.k_anneal, progress=progress,
            u_probe=probe, monitor=monitor, safe_mode=safety.safe_mode, stop=stop,
            sensing=sensing, readiness=check,
        )
    finally:
        lk.close()
    wall = time.perf_counter() - t_live
    wall_total = time.perf_counter() - t0
    ended_early = rec.n_end >= 0
    rec = rec.truncated()  # a failed run ends at its last good state: no NaN reaches a metric
    n_run = rec.n_run
    x_ref = cloud.x_ref[:n_run + 1]
    # what the cloud would have sent at every step: the error reference for the metrics
    if cloud_mode == "model":
        u_eval = cloud.u_ref[:n_run]
    else:
        u_eval = np.array([cloud.control(i, rec.x[i]) for i in range(n_run)]).reshape(
            n_run, m)
    summary = summarize(scenario=scn, rec=rec, u_eval=u_eval, x_ref=x_ref, net=net,
                        link=lk, wall_s=wall, energy_model=scn.energy)
    if rec.handover_at is not None and rec.handover_at < n_run:
        # the edge is on its own from the handover: judge it from there
        dev_ho = np.linalg.norm(rec.x[rec.handover_at:] - x_ref[rec.handover_at:], axis=1)
        summary["state_deviation_max_after_handover"] = float(dev_ho.max())
        summary["state_deviation_rel_max_after_handover"] = (
            float(dev_ho.max() / x0n) if x0n > 0 else float("nan"))
        summary["normalized_control_error_after_handover"] = normalized_error(
            u_eval[rec.handover_at:], rec.u_hat[rec.handover_at:])
    summary.update(judge(scn, summary, rec, monitor, ended_early, x0n,
                         ready=None if check is None else rec.ready_at is not None))
    summary["ready_at_s"] = None if rec.ready_at is None else rec.ready_at * dt
    summary["handover_at_s"] = None if rec.handover_at is None else rec.handover_at * dt
    summary["readiness"] = None if check is None else {
        "design": "the cloud simulates the edge's uploaded network on its model",
        "starts": check.n_starts, "allowed_deviation": check.target,
        "checks": len(check.history), "passed": sum(c["passed"] for c in check.history),
        "last": check.history[-1] if check.history else None,
        "upload_floats": check.upload_floats(net)}
    summary["teaching_design"] = tp.design
    summary["network_config"] = net_config if net_config is not None else {"mode": "manual"}
    if phase:
        # the rehearsal's spikes cost energy too: count them in the totals
        summary.update(phase)
        summary["spikes_live"] = summary["spikes"]
        summary["energy_pJ_live"] = summary["energy_pJ"]
        summary["spikes"] = summary["spikes_live"] + spikes_rehearsal
        summary["energy_pJ"] = summary["spikes"] * scn.energy.pJ_per_spike
        summary["wall_s_total"] = wall_total
        summary["radio_over_spike_energy"] = (
            summary["energy_radio_pJ"] / summary["energy_pJ"] if summary["energy_pJ"] > 0
            else float("inf"))
    if sensing is not None:
        summary.update(sensing.shield.summary(scn.energy))
        summary["sensor_detections"] = sensing.sensor.detections
    obst_pos = None
    if obstacles:
        om, obst_pos = obstacle_metrics(obstacles, dt, rec.x, x_ref)
        summary.update(om)
        summary["interaction_start_s"] = window[0] if window else float("nan")
        summary["interaction_end_s"] = window[1] if window else float("nan")
        # the run's verdict: entering a keep-out sphere is a failure whatever else went well
        # (only "diverged" says more)
        if summary["keepout_entered_plant"] and summary["verdict"] != "diverged":
            summary["verdict"] = "keepout-entered"
        summary["qp_failures"] = int(getattr(policy, "qp_failures", 0))
        summary["qp_mean_solve_time_s"] = float(getattr(policy, "mean_solve_time_s", 0.0)
                                                or 0.0)
        if compare_free and controller is None:
            free = run(free_scenario(scn), compare_free=False)
            summary["energy_pJ_free"] = free.summary["energy_pJ"]
            summary["spikes_free"] = free.summary["spikes"]
            summary["energy_increase_vs_free"] = (
                summary["energy_pJ"] / free.summary["energy_pJ"] - 1.0
                if free.summary["energy_pJ"] > 0 else float("nan"))
    if rec.x.shape[1] == 6:
        summary["final_position_error_m"] = float(np.linalg.norm(rec.x[-1, :3]))
        summary["final_position_error_cloud_m"] = float(np.linalg.norm(x_ref[-1, :3]))
    ds = to_dataset(scn, rec, u_eval, x_ref, net, lk, summary)
    if obst_pos is not None:
        ds["obstacle_position"] = (("time", "obstacle", "axis"), obst_pos[:-1])
        ds["obstacle_radius"] = (("obstacle",), np.array([o.radius for o in obstacles]))
    return RunResult(scn, ds, summary, rec)


def auto_params(scn: Scenario, cloud_model, policy, x0):
    """``network.config = "auto"``: the network and teaching parameters chosen by the cloud.

    Parameters
    ----------
    scn : Scenario
    cloud_model : LTIPlant
        The cloud's model (continuous ``A``, ``B``).
    policy : callable
        The cloud's ``u = policy(x, t)``.
    x0 : ndarray
        The initial state.

    Returns
    -------
    NetworkParams, TeachingParams, dict
        The parameters and the ``network_config`` record for ``summary.json``.
    """
    deadline = scn.schedule.cut_time if math.isfinite(scn.schedule.cut_time) else scn.duration
    cfg = autoconfigure(cloud_model.A, cloud_model.B, scn.dt, policy, x0,
                        duration=scn.duration, deadline=deadline, seed=scn.network.seed)
    net = cfg["network"]
    params = NetworkParams(**{**net, "k_anneal": tuple(net["k_anneal"]),
                              "state_scale": tuple(net["state_scale"])})
    teach = dict(cfg["teaching"])
    if "state_range" in teach:
        teach["state_range"] = tuple(teach["state_range"])
    tp = TeachingParams(**teach)
    given = set(scn.raw.get("network", {})) - {"config", "seed"}
    # an open-loop teacher cannot hold an unstable plant: the cloud then computes u from the
    # measured state sent up (simulation.cloud = "measured")
    cloud = "measured" if cfg["derived"]["open_loop_unstable"] else scn.cloud
    record = {"mode": "auto", "cloud": cloud, **cfg, "setup_floats": config_floats(cfg),
              "ignored_network_keys": sorted(given)}
    if scn.raw.get("teaching"):
        record["ignored_teaching_keys"] = sorted(scn.raw["teaching"])
    return params, tp, record


def judge(scn: Scenario, summary: dict, rec: Records, monitor: Monitor, ended_early: bool,
          x0_norm: float, ready: bool | None) -> dict:
    """The verdict of a run and what the monitor saw (see :mod:`neuroedge.experiments.monitor`).

    Parameters
    ----------
    scn : Scenario
    summary : dict
        The metrics of the (truncated) run.
    rec : Records
        The steps actually run.
    monitor : Monitor
    ended_early : bool
        The run ended before its duration (non-finite state or divergence).
    x0_norm : float
        ``|x0|``.
    ready : bool or None
        Whether the readiness check passed before the cut (None: no check).

    Returns
    -------
    dict
        ``verdict``, ``monitor_events``, ``safe_mode``, ``safe_mode_entered_at_s``,
        ``ended_at_s``.
    """
    max_dev = summary["state_deviation_max"]
    target = summary.get("state_deviation_max_after_handover",
                         summary.get("state_deviation_max_after_cut", max_dev))
    cut = scn.schedule.cut_step(scn.dt)
    v = verdict(finite=not ended_early, max_dev=max_dev, max_dev_target=target,
                x0_norm=x0_norm, params=scn.safety, safe_mode_entered=rec.safe_from is not None,
                cut=cut is not None and cut < scn.n_steps, ready=ready)
    return {
        "verdict": v,
        "monitor_events": list(monitor.events),
        "safe_mode": scn.safety.safe_mode,
        "safe_mode_entered_at_s": None if rec.safe_from is None else rec.safe_from * scn.dt,
        "ended_at_s": rec.n_run * scn.dt,
    }


def free_scenario(scn: Scenario) -> Scenario:
    """The same scenario without obstacles, its cloud the nominal LQR."""
    raw = dict(scn.raw)
    raw.pop("obstacles", None)
    raw.pop("shield", None)
    raw.pop("sensor", None)
    ctl = scn.controller
    raw["controller"] = {"kind": "lqr", **{k: ctl[k] for k in ("Q", "R") if k in ctl}}
    raw["name"] = f"{scn.name}-free"
    return from_dict(raw)


def _attr(v):
    """netCDF attributes hold numbers and strings; everything else goes as JSON."""
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, int | float | str):
        return v
    return json.dumps(v, default=float)


def to_dataset(scn, rec, u_eval, x_ref, net, link, summary) -> xr.Dataset:
    """The run as a labelled dataset, every parameter in its attributes."""
    n = rec.t.size
    p = net.params
    e_step = rec.spikes.sum(axis=1) * scn.energy.pJ_per_spike
    log = link.log.table()
    up = np.isin(log["kind"], [int(k) for k in UP_KINDS])
    msg_up = np.bincount(log["step"][up], minlength=n)[:n]
    msg_down = np.bincount(log["step"][~up], minlength=n)[:n]
    ds = xr.Dataset(
        {
            "x": (("time", "state"), rec.x[:-1], {"long_name": "plant state"}),
            "x_ref": (("time", "state"), x_ref[:-1], {"long_name": "cloud reference state"}),
            "x_final": (("state",), rec.x[-1]),
            "x_ref_final": (("state",), x_ref[-1]),
            "u": (("time", "input"), u_eval, {"long_name": "cloud control u"}),
            "u_hat": (("time", "input"), rec.u_hat,
                      {"long_name": "edge output u_hat (eq. 1) at the end of each step"}),
            "u_applied": (("time", "input"), rec.u_applied,
                          {"long_name": "edge output held on the plant over each step"}),
            "u_received": (("time", "input"), rec.u_teacher),
            "u_plant": (("time", "input"), rec.u_plant,
                        {"long_name": "u held on the plant (u_applied after the edge shield)"}),
            "taught": (("time",), rec.taught, {"long_name": "feedback and learning on"}),
            "received": (("time",), rec.received, {"long_name": "u arrived from the cloud"}),
            "checks": (("time",), rec.checks),
            "k": (("time",), rec.k, {"long_name": "feedback gain k (eq. 9)"}),
            "spikes": (("time", "neuron"), rec.spikes),
            "energy_per_step_pJ": (("time",), e_step),
            "energy_cumulative_pJ": (("time",), np.cumsum(e_step)),
            "omega_s_row0": (("time", "basis"), rec.omega_row,
                             {"long_name": "first row of Omega_s (eq. 10)"}),
            "omega_s": (("neuron", "basis"), net.Omega_s.copy()),
            "decoder": (("input", "neuron"), net.D),
            "threshold": (("neuron",), net.T),
            "messages_up": (("time",), msg_up.astype(np.int32)),
            "messages_down": (("time",), msg_down.astype(np.int32)),
        },
        coords={
            "time": ("time", rec.t, {"units": "s"}),
            "neuron": np.arange(p.N),
            "basis": np.arange(p.nb),
            "input": np.arange(rec.u_hat.shape[1]),
            "state": np.arange(rec.x.shape[1]),
        },
    )
    ds.attrs["scenario"] = scn.name
    ds.attrs["scenario_toml_json"] = json.dumps(scn.raw, default=float)
    for k, v in p.to_dict().items():
        ds.attrs[f"network.{k}"] = _attr(v)
    ds.attrs["link.schedule"] = str(scn.schedule)
    ds.attrs["simulation.cloud"] = summary.get("network_config", {}).get("cloud", scn.cloud)
    for k, v in summary.items():
        ds.attrs[f"summary.{k}"] = _attr(v)
    return ds


def write_result(res: RunResult, out: str | Path, figures: bool = True) -> Path:
    """Write a run: ``result.nc`` and figures first, ``summary.json`` last (its presence
    marks a complete result). A stale ``summary.json`` is removed before anything is written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary_path = out / "summary.json"
    if summary_path.exists():
        summary_path.unlink()
    atomic_write(out / "result.nc", lambda p: res.dataset.to_netcdf(p, engine="h5netcdf"))
    if figures:
        from neuroedge.report.figures import run_figures

        run_figures(res.dataset, out)
    write_json(summary_path, res.summary)
    return out
