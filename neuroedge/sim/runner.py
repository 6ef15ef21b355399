"""``neuroedge.run``: one scenario, end to end. The CLI and the studies call exactly this."""

from __future__ import annotations

import copy
import dataclasses
import math
import time
import types
import warnings
import weakref
from pathlib import Path

import numpy as np

from neuroedge.config.readings import reading_overrides
from neuroedge.config.scenario import Scenario, from_dict, load_scenario
from neuroedge.errors import NeuroedgeError
from neuroedge.link import InProcessLink
from neuroedge.sim import verdict
from neuroedge.sim.assembly import (
    assemble,
    obstacle_warnings,
    params_from_config,
    with_edge_keys,
)
from neuroedge.sim.avoidance import augmented_params, rehearse_with_obstacles
from neuroedge.sim.link_setup import (
    check_link_settings,
    cloud_side,
    decode_config,
    fallback_gain,
    link_problems,
    link_setup,
    open_step,
)
from neuroedge.sim.loop import closed_loop, fallback_summary
from neuroedge.sim.metrics import normalized_error, summarize
from neuroedge.sim.monitor import Monitor
from neuroedge.sim.records import check_memory
from neuroedge.sim.result import RunResult, dataset_builder
from neuroedge.sim.teaching import probe_signal, rehearsal_table, rehearse
from neuroedge.snn import EdgeNetwork

__all__ = ["ConfigWarning", "PlantWarning", "free_scenario", "run", "silence_step",
           "silence_time"]


class PlantWarning(UserWarning):
    """Your plant object starts this run where an earlier run left it (not reset)."""


class ConfigWarning(UserWarning):
    """A key of your scenario that the run does not use (``network.config = "auto"``)."""


#: your plant objects, and the state each run left them in (a plant run again without
#: ``reset()`` starts there: as documented, and warned about)
_LEFT_AT: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _left_at(plant) -> np.ndarray | None:
    try:
        return _LEFT_AT.get(plant)
    except TypeError:  # not hashable or not weakly referenceable: not followed
        return None


def _remember(plant) -> None:
    try:
        _LEFT_AT[plant] = np.array(plant.state, dtype=float, copy=True)
    except TypeError:
        pass


def uneven_duration(scn: Scenario) -> str | None:
    """The warning for a duration that is not a whole number of control steps (the run is
    rounded to the nearest: ``duration = 1.005`` at ``dt = 0.01`` runs 100 steps, 1.009 runs
    101); None when it is one.

    Parameters
    ----------
    scn : Scenario

    Returns
    -------
    str or None
    """
    steps = scn.duration / scn.dt
    if abs(steps - round(steps)) <= 1e-9 * max(1.0, steps):
        return None
    return (f"simulation.duration = {scn.duration:g} s is not a whole number of control steps "
            f"(dt = {scn.dt:g} s): the run is {scn.n_steps} steps, {scn.n_steps * scn.dt:g} s")


def stiff_feedback(params, dt: float) -> str | None:
    """The warning for a feedback gain too stiff for the network's sub-step: ``k h >= 1``
    (``h = dt / substeps``), where the sub-stepped feedback loop is unstable (the parameter's
    own documentation says it must stay well below 1); None when it is below, or under the
    event integrator (exact, no sub-step).

    Parameters
    ----------
    params : NetworkParams
    dt : float
        Control period (s).

    Returns
    -------
    str or None
    """
    if params.integrator == "event":
        return None
    kh = params.k * dt / params.effective_substeps
    if kh < 1.0:
        return None
    need = math.ceil(2.0 * params.k * dt)  # k h = 0.5
    return (f"network.k x h = {kh:.3g} >= 1 (k = {params.k:g}, h = dt / substeps = "
            f"{dt / params.effective_substeps:g} s): the network's feedback loop is unstable "
            f"at this sub-step (expect a run of many spikes and a large error); use "
            f"network.substeps >= {need} or a smaller network.k")


#: a run shorter than this share of its closed loop's slowest time scale (``1 / |lambda|`` of
#: its slowest mode, the oscillation counted) is warned: the plant moves less than about a
#: tenth of the way there
SHORT_RUN = 0.1
#: a rehearsal beyond this many control steps, and ``REHEARSAL_RATIO`` x the run's, is warned
REHEARSAL_WARN_STEPS = 1_000_000
REHEARSAL_RATIO = 10.0


def cost_warnings(scn: Scenario, system, tp) -> list[str]:
    """Warnings before a run starts: a run short against its closed loop's slowest mode (the
    plant hardly moves: its verdict says little about the edge), and a rehearsal that would
    be huge, with an estimate of its cost against the run's.

    Parameters
    ----------
    scn : Scenario
    system : System
    tp : TeachingParams
        The teaching that runs (the cloud's under ``network.config = "auto"``).

    Returns
    -------
    list of str
    """
    from neuroedge.control.autoconfig import policy_gain

    out = []
    c = system.cloud
    n, m = np.shape(c.Bd)
    with np.errstate(all="ignore"):
        K = policy_gain(system.policy, n, m, np.ones(n))
        z = np.linalg.eigvals(c.Ad - c.Bd @ K) if n else np.zeros(0, complex)
        # each mode's continuous rate log(z) / dt: its modulus counts the oscillation too (an
        # undamped or lightly damped mode moves the plant within a period, however slowly it
        # decays); unstable modes and pure integrators (z = 1) set no time scale here
        z = z[np.isfinite(z) & (np.abs(z) > 0) & (np.abs(z) <= 1.0 + 1e-12)]
        rate = np.abs(np.log(z.astype(complex)))
    rate = rate[rate > 1e-12] if n else rate
    if rate.size:
        tau = scn.dt / float(rate.min())  # the slowest mode of the sampled loop
        if scn.duration < SHORT_RUN * tau:
            out.append(f"simulation.duration = {scn.duration:g} s is {scn.duration / tau:.2g} x "
                       f"the closed loop's slowest time constant ({tau:.4g} s): the plant hardly "
                       "moves in the run, so its verdict says little about the edge (run longer, "
                       "or judge the edge over several time constants)")
    if tp.design == "rehearsal":
        steps = int(tp.episodes) * int(round(tp.episode_duration / scn.dt))
        ratio = steps / max(scn.n_steps, 1)
        if steps > REHEARSAL_WARN_STEPS and ratio > REHEARSAL_RATIO:
            out.append(f"the rehearsal is {steps:,} control steps ({tp.episodes} episodes of "
                       f"{tp.episode_duration:.4g} s), {ratio:,.0f} x the run's {scn.n_steps:,}: "
                       f"expect it to take about {ratio:,.0f} x as long as the run itself "
                       "(fewer teaching.episodes or a shorter teaching.episode_duration cut it)")
    return out


def reused_plant_warning(plant) -> str | None:
    """The warning for your ``plant`` object when it is still where an earlier run left it.

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    str or None
    """
    left = _left_at(plant)
    state = np.asarray(plant.state, dtype=float)
    if left is None or left.shape != state.shape or not np.array_equal(left, state):
        return None
    return (f"your plant object starts where an earlier run left it, x = "
            f"{np.array2string(state, precision=4, separator=', ')}: call plant.reset() "
            "before running it again to start from its initial state")


def silence_step(scn: Scenario, net_params) -> int | None:
    """The control step at which ``network.silence`` strikes (None: no silencing).

    The fault is the scenario's (``scn.network``), also when the cloud chose the edge's
    network (``network.config = "auto"``: ``net_params`` then come from its CONFIG).

    Parameters
    ----------
    scn : Scenario
    net_params : NetworkParams
        The edge's network (its ``N``).

    Returns
    -------
    int or None
    """
    fault = scn.network
    if fault.silence <= 0 or round(fault.silence * net_params.N) == 0:
        return None
    return int(round(silence_time(scn) / scn.dt))


def silence_time(scn: Scenario) -> float:
    """When ``network.silence`` strikes (s): ``network.silence_at`` (within the run, checked
    when the scenario loads), else mid-run (step ``n_steps // 2``).

    Parameters
    ----------
    scn : Scenario

    Returns
    -------
    float
    """
    at = scn.network.silence_at
    return at if at is not None else (scn.n_steps // 2) * scn.dt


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
    free_summary: dict | None = None,
    cloud_reference=None,
    reading="text",
) -> RunResult:
    """Run one scenario: the cloud teaches the edge network, which drives the plant.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A scenario, a built-in name (``"linear"``) or a TOML file.
    plant : Plant, optional
        Your own plant (default: the scenario's ``[plant]``). Plants exposing exact ``Ad``,
        ``Bd`` are stepped inside the compiled kernel; others from Python through ``step``.
        The run starts from the plant's current ``state`` and leaves it at the last state:
        call ``plant.reset()`` before running the same plant object again (a plant still where
        an earlier run left it is run from there, with a :class:`PlantWarning`, also in the
        summary's ``warnings``).
    controller : callable, optional
        Your own cloud controller ``u = policy(x, t)`` (default: the scenario's).
    cloud_model : LTIPlant, optional
        The cloud's model of the plant, used for its reference trajectory (default: ``plant``
        when it is LTI; a plant that is not LTI needs one).
    overrides : dict, optional
        Dotted scenario keys to replace (``{"network.N": 50}``).
    link : callable, optional
        ``link(cloud, faults, seed) -> Link``; default: :class:`~neuroedge.link.InProcessLink`.
    progress : callable, optional
        ``progress(n_done, n_total)``: ``(0, n_total)`` once the run is checked and built
        (before the rehearsal, if any), then as the steps are run.
    compare_free : bool
        With obstacles: also run the same scenario without them (same seed and N) and report
        ``energy_increase_vs_free``.
    free_summary : dict, optional
        The summary of that obstacle-free twin (:func:`free_scenario`) when the caller has
        already run it: it is then not run again (the caller vouches it is the same scenario).
    cloud_reference : CloudReference, optional
        The cloud's reference (its closed loop on its model) from another run's
        ``RunResult.cloud_reference``: used instead of computing it when this run's cloud is
        the same (checked by digest, :class:`~neuroedge.link.cloud.CloudService`), computed
        otherwise. The summary is the same either way.
    reading : str or dict
        ``"text"`` (default: the scenario as written) or ``"figures"`` (the reading that
        reproduces the seed's figures), or a dict axis -> value
        (:mod:`neuroedge.config.readings`): an overlay applied under ``overrides``.

    Returns
    -------
    RunResult
        The dataset, the summary (with its ``verdict``) and the records.
    """
    check_run_arguments(overrides=overrides, link=link, progress=progress,
                        free_summary=free_summary, cloud_reference=cloud_reference)
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    for own, section in ((plant, "plant"), (controller, "controller")):
        key = next((k for k in overrides or {} if k.split(".")[0] == section), None)
        if own is not None and key is not None:  # it was validated, recorded and ignored
            raise NeuroedgeError(f"overrides set {key}, but the run's {section} is your own "
                                 f"({section}=): the scenario's [{section}] is not used")
    overrides = {**reading_overrides(reading, scn), **(overrides or {})}
    if overrides:
        scn = scn.with_overrides(overrides)
    dt, n_steps = scn.dt, scn.n_steps
    # before anything is built (the cloud's reference alone is as long as the run): the run's
    # records at the least, one state and one input (the estimate is refined below)
    check_memory(n_steps, getattr(plant, "n_states", 1), getattr(plant, "n_inputs", 1),
                 scn.network.N, scn.network.nb)
    said: list[str] = []  # the run's warnings, in the order given (summary["warnings"])

    def warn(msg: str | None, category) -> None:
        if msg:
            warnings.warn(msg, category, stacklevel=3)
            said.append(msg)

    user_plant = plant
    system = assemble(scn, plant=plant, controller=controller, cloud_model=cloud_model,
                      cloud_reference=cloud_reference)  # checks the plant object first
    if user_plant is not None:
        warn(reused_plant_warning(user_plant), PlantWarning)
    plant, obstacles, cloud, policy = system.plant, system.obstacles, system.cloud, system.policy
    x0, e_th, m = system.x0, system.e_th, system.n_inputs
    for msg in obstacle_warnings(obstacles, x0):
        warn(msg, ConfigWarning)
    net_params, tp, net_config, cloud_mode = (system.network, system.teaching,
                                              system.network_config, system.cloud_mode)
    sensing = system.sensing
    for msg in cost_warnings(scn, system, tp):  # before the rehearsal's table is built
        warn(msg, ConfigWarning)
    ts_rehearsal = None
    if tp.design == "rehearsal":  # the cloud's table, served over the link before t = 0
        ts_rehearsal, cloud.rehearsal_table = rehearsal_table(cloud, tp, x0, net_params.seed)
    cloud.link_setup = link_setup(scn, plant.n_states, m, net_params.output_scale,
                                  cloud_mode == "measured",
                                  getattr(cloud, "rehearsal_table", None))
    start_step = open_step(scn, ts_rehearsal)
    said += check_link_settings(scn, start_step)  # issued there
    # beyond u, the cloud sends the configuration it chose (CONFIG) and answers readiness
    # checks on the edge's uploads (READOUT -> READY)
    cloud.link_config, cloud.readiness, check = cloud_side(scn, system)
    gain = fallback_gain(scn, system)  # a hand-configured edge is given it at set-up
    make_link = link or (lambda c, f, s: InProcessLink(c, f, seed=s))
    lk = make_link(cloud, scn.faults, scn.network.seed)
    if start_step is not None:
        lk.open(start_step)  # the session opens before the manoeuvre, on the same clock
    if net_config is not None and start_step is not None:
        # the edge is configured from the CONFIG datagram alone: every number the cloud chose
        got = lk.configuration(0)
        if got is None:
            lk.close()
            raise NeuroedgeError("the edge received no configuration (CONFIG) from the cloud "
                                 "before t = 0: it cannot run (link.loss or outages too high "
                                 "at the start)")
        decoded = decode_config(got, plant.n_states, None if gain is None else m)
        if gain is not None:  # the edge's fallback gain: the one CONFIG carried
            gain = decoded.pop("fallback")["gain"]
        net_params, tp_edge = params_from_config(decoded)
        net_params = with_edge_keys(net_params, scn)
        if sensing is not None and sensing.n_features:
            net_params = augmented_params(net_params, plant.n_states)
        if tp_edge != tp or net_params != system.network:
            raise NeuroedgeError("the CONFIG datagram does not carry the cloud's configuration")
    n_feat = 0 if sensing is None else sensing.n_features
    check_memory(n_steps, plant.n_states + n_feat, m, net_params.N, net_params.nb)
    warn(stiff_feedback(net_params, dt), ConfigWarning)
    warn(uneven_duration(scn), ConfigWarning)
    net = EdgeNetwork(net_params, m, plant.n_states + n_feat, dt)
    if progress is not None:  # the run is checked and built: it starts (the CLI says so now)
        progress(0, n_steps)
    silenced_step = silence_step(scn, net_params)
    safety = scn.safety
    monitor = Monitor(safety, net.x_scale[:plant.n_states])
    if tp.design == "rehearsal":  # the edge was taught in the rehearsal box too
        monitor.widen(tp.state_range if tp.state_range is not None else np.abs(x0) * 1.2)
    x0n = float(np.linalg.norm(x0))
    # the verdict's references on the plant that runs (a copy of it, before the run) and its
    # per-state scale (neuroedge.sim.verdict)
    plant0 = verdict.copy_plant(plant) if system.cloud_model is not plant else None
    x_cloud_plant = verdict.cloud_on_plant(plant0, policy, n_steps, dt, m) if (
        plant0 is not None) else None
    scale = verdict.scale_for(scn, system)
    stopped = {}  # the state that ended the run: its step and deviation (the records end before)
    stop = verdict.stop_rule(x_cloud_plant if x_cloud_plant is not None else cloud.x_ref,
                             scale, safety.divergence_factor, stopped)

    if tp.design == "probe" and cloud_mode != "measured":
        raise NeuroedgeError("teaching.design = 'probe' needs simulation.cloud = 'measured' "
                             "(only then does the cloud's u react to the probed state)")
    phase = {}
    t0 = time.perf_counter()
    try:
        if tp.design == "rehearsal" and n_feat:
            # learned avoidance: episodes with random obstacles, features in the basis
            sp = scn.sensor
            phase = rehearse_with_obstacles(net, lk, cloud, tp, x0, net_params.seed,
                                            system.cloud_model, sp.feature_length_m,
                                            sp.feature_vel_mps, gate=sp.feature_gate)
        elif tp.design == "rehearsal":
            phase = rehearse(net, lk, tp, ts_rehearsal, plant.n_states, dt, start_step)
        spikes_rehearsal = net.spike_count
        # the network's counters run on through the live run: they count everything the edge
        # did; the summary splits them into rehearsal and live (metrics.summarize)
        probe = (probe_signal(tp, n_steps, dt, cloud.u_ref, net_params.seed)
                 if tp.design == "probe" else None)
        if silenced_step is not None:  # a fault of the edge's own: neurons that fall silent
            net.silence_at_step(silenced_step, scn.network.silence, net_params.seed)
        t_live = time.perf_counter()
        rec = closed_loop(
            net, plant, lk, scn.schedule, n_steps=n_steps, dt=dt, e_th=e_th,
            cloud_mode=cloud_mode, k_anneal=net_params.k_anneal, progress=progress,
            u_probe=probe, monitor=monitor, safe_mode=safety.safe_mode, stop=stop,
            fallback_gain=gain,
            sensing=sensing, readiness=check,
        )
    finally:
        lk.close()
    wall = time.perf_counter() - t_live
    wall_total = time.perf_counter() - t0
    ended_early = rec.n_end >= 0
    if rec.n_end == 0:  # the first step failed: keep it, the metrics need one step
        rec.n_end = 1
    rec = rec.truncated()  # a failed run ends at its last good state: no NaN reaches a metric
    n_run = rec.n_run
    x_ref = cloud.x_ref[:n_run + 1]
    # what the cloud would have sent at every step: the error reference for the metrics
    if cloud_mode == "model":
        u_eval = cloud.u_ref[:n_run]
    else:
        u_eval = np.array([cloud.control(i, rec.x[i]) for i in range(n_run)]).reshape(
            n_run, m)
    free = None
    if obstacles and compare_free and controller is None:
        if free_summary is not None:
            free = free_summary
        else:  # its warnings are its own cloud's (another configuration): not this run's
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                free = run(free_scenario(scn), compare_free=False).summary
    summary, obst_pos = summarize(
        system=system, rec=rec, u_eval=u_eval, x_ref=x_ref, net=net, link=lk, wall_s=wall,
        wall_total_s=wall_total, phase=phase, spikes_rehearsal=spikes_rehearsal, free=free)
    if rec.handover_at is not None and rec.handover_at < n_run:
        # the edge is on its own from the handover: judge it from there
        dev_ho = np.linalg.norm(rec.x[rec.handover_at:] - x_ref[rec.handover_at:], axis=1)
        summary["state_deviation_max_after_handover"] = float(dev_ho.max())
        summary["state_deviation_rel_max_after_handover"] = (
            float(dev_ho.max() / x0n) if x0n > 0 else float("nan"))
        summary["normalized_control_error_after_handover"] = normalized_error(
            u_eval[rec.handover_at:], rec.u_hat[rec.handover_at:])
    if x_cloud_plant is not None:
        # the plant is not the cloud's model: part of any deviation from the model's path is
        # the model's error, which the cloud's own policy on this plant makes too. The verdict
        # judges the edge against that (simulation only: a copy of the plant, driven by the
        # cloud's policy from the same x0)
        h0 = rec.handover_at if rec.handover_at is not None else (
            scn.schedule.cut_step(dt) or 0)
        h0 = min(h0, n_run)
        with np.errstate(all="ignore"):
            dcp = np.linalg.norm(rec.x[h0:] - x_cloud_plant[h0:n_run + 1], axis=1)
        if dcp.size and np.all(np.isfinite(dcp)):
            summary["state_deviation_max_vs_cloud_on_plant"] = float(dcp.max())
            summary["state_deviation_rel_max_vs_cloud_on_plant"] = (
                float(dcp.max() / x0n) if x0n > 0 else float("nan"))
            summary["cloud_on_plant_deviation_rel_max_from_model"] = float(np.max(
                np.linalg.norm(x_cloud_plant[h0:n_run + 1] - x_ref[h0:], axis=1)) / x0n) \
                if x0n > 0 else float("nan")
    summary["ready_at_s"] = None if rec.ready_at is None else rec.ready_at * dt
    summary["handover_at_s"] = None if rec.handover_at is None else rec.handover_at * dt
    summary["readiness"] = None if check is None else {
        "design": "the cloud simulates the edge's uploaded network on its model",
        "starts": check.n_starts, "allowed_deviation": check.target,
        # as the edge saw them (the same over zenoh, where the cloud's check runs in its own
        # process and its deviations stay there)
        "checks": len(rec.ready_checks),
        "answered": sum(ok is not None for _, ok in rec.ready_checks),
        "passed": sum(ok is True for _, ok in rec.ready_checks),
        "last": check.history[-1] if check.history else next(
            ({"t": n * dt, "passed": ok} for n, ok in reversed(rec.ready_checks)
             if ok is not None), None),
        "upload_floats": check.upload_floats(net)}
    summary["network_config"] = net_config if net_config is not None else {"mode": "manual"}
    ignored = (net_config or {}).get("ignored_network_keys")
    if ignored:  # the cloud chose the network: the user's own network keys are not used
        warn(f"network.config = 'auto': the cloud chose the network, so "
             f"{', '.join('network.' + k for k in ignored)} "
             f"{'is' if len(ignored) == 1 else 'are'} not used (the network run: N = "
             f"{net_params.N}, eta = {net_params.eta:.4g}); set network.config = 'manual' "
             "to choose them yourself", ConfigWarning)
    if gain is not None:
        summary.update(fallback_summary(rec, gain, scn.energy))
    if sensing is not None:
        if sensing.shield is not None:
            summary.update(sensing.shield.summary(scn.energy))
        summary["sensor_detections"] = sensing.sensor.detections
        summary["obstacle_features"] = sensing.n_features > 0
    summary.update(lk.summary())
    # which link carried the run (a zenoh run's files looked like an in-process run's)
    summary["link_transport"] = ("in-process" if link is None
                                 else getattr(link, "transport", type(link).__name__))
    if silenced_step is not None:  # what the network did, not what was asked
        summary["neurons_silenced"] = int(net.silenced.size)
        summary["silenced_at_s"] = silenced_step * dt
    if said:
        summary["warnings"] = said
    if user_plant is not None:
        _remember(user_plant)
    # the verdict and every reason for it (untaught, off the path, the link lost at the end,
    # an edge no better than none ...): neuroedge.sim.verdict
    summary.update(verdict.judge(
        scn, summary, rec, scale=scale, x_ref=x_ref, u_eval=u_eval, x_cloud_plant=x_cloud_plant,
        plant0=plant0, Ad=system.cloud_model.Ad, monitor_events=monitor.events,
        ended_early=ended_early, ready=None if check is None else rec.ready_at is not None,
        stopped=stopped, link_reasons=link_problems(scn, summary)))
    verdict.drop_nonfinite(summary)
    extra = None if obst_pos is None else {
        "obstacle_position": (("time", "obstacle", "axis"), obst_pos[:-1]),
        "obstacle_radius": (("obstacle",), np.array([o.radius for o in obstacles]))}
    recorded = as_run(scn, user_plant, controller, cloud_model, rec.x[0])
    build = dataset_builder(recorded, rec, u_eval, x_ref, net, lk, summary, extra)
    return RunResult(scn, build, summary, rec, cloud.shared)


def check_run_arguments(*, overrides, link, progress, free_summary, cloud_reference) -> None:
    """:func:`run`'s arguments of the wrong kind, as one-line errors, before anything
    runs (the plant and the cloud model are checked where they are assembled).

    Parameters
    ----------
    overrides, link, progress, free_summary, cloud_reference
        As :func:`run` was given them.
    """
    from neuroedge.link.cloud import CloudReference

    for name, v, kind in (("overrides", overrides, "a dict of dotted keys"),
                          ("free_summary", free_summary, "a run's summary (a dict)")):
        if v is not None and not isinstance(v, dict):
            raise NeuroedgeError(f"{name} must be {kind}, got {type(v).__name__}")
    for name, v in (("link", link), ("progress", progress)):
        if v is not None and not callable(v):
            raise NeuroedgeError(f"{name} must be callable, got {type(v).__name__}")
    if cloud_reference is not None and not isinstance(cloud_reference, CloudReference):
        raise NeuroedgeError(f"cloud_reference must be a RunResult's cloud_reference, got "
                             f"{type(cloud_reference).__name__}")


def _own(obj, **known) -> dict:
    """What a dataset records of an object of yours that replaced a scenario table: its type,
    and the matrices it exposes (an LTI plant's ``A``, ``B``, ``dt``; an LQR's ``K``)."""
    named = obj if isinstance(obj, types.FunctionType | types.MethodType) else type(obj)
    out = {"kind": "python",
           "type": f"{named.__module__}.{getattr(named, '__qualname__', type(obj).__name__)}",
           **known}
    for attr in ("A", "B", "dt", "K"):
        v = getattr(obj, attr, None)
        if isinstance(v, np.ndarray | float | int) and not isinstance(v, bool):
            out[attr] = np.asarray(v, dtype=float).tolist()
    return out


def as_run(scn: Scenario, plant, controller, cloud_model, x0) -> Scenario:
    """``scn`` as it ran, for the dataset's ``scenario_toml_json``: a plant, a controller or a
    cloud model of yours replaces the scenario's table it stood in for (the dataset recorded
    the workbench's ``[plant]`` for a pendulum of yours).

    Parameters
    ----------
    scn : Scenario
    plant, controller, cloud_model : object or None
        What :func:`run` was given (None: the scenario's).
    x0 : ndarray
        The state the run started from.

    Returns
    -------
    Scenario
        ``scn`` itself when nothing of yours ran.
    """
    if plant is None and controller is None and cloud_model is None:
        return scn
    raw = copy.deepcopy(scn.raw)
    if plant is not None:
        raw["plant"] = _own(plant, n_states=int(np.size(x0)),
                            n_inputs=int(getattr(plant, "n_inputs", 0)) or None,
                            x0=np.asarray(x0, dtype=float).tolist())
    if cloud_model is not None:
        raw["cloud_model"] = _own(cloud_model)
    if controller is not None:
        raw["controller"] = _own(controller)
    return dataclasses.replace(scn, raw=raw)


def free_scenario(scn: Scenario) -> Scenario:
    """The same scenario without obstacles, its cloud the nominal LQR.

    Parameters
    ----------
    scn : Scenario

    Returns
    -------
    Scenario
    """
    raw = dict(scn.raw)
    raw.pop("obstacles", None)
    raw.pop("shield", None)
    raw.pop("sensor", None)
    ctl = scn.controller
    raw["controller"] = {"kind": "lqr", **{k: ctl[k] for k in ("Q", "R") if k in ctl}}
    raw["name"] = f"{scn.name}-free"
    return from_dict(raw)


