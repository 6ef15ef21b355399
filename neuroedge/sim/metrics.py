"""What every run reports: the metrics of a run's summary."""

from __future__ import annotations

import numpy as np

from neuroedge.energy import energy_report

#: the energy report's keys that add up over phases (rehearsal + live)
ENERGY_COUNTS = ("energy_pJ", "energy_loihi_ops_pJ", "loihi_synaptic_ops",
                 "loihi_synaptic_updates", "energy_conventional_pJ", "conventional_macs")


def normalized_error(u: np.ndarray, u_hat: np.ndarray) -> float:
    """``||u - u_hat||_2 / ||u||_2`` over the stacked time series (nan if ``u`` is all zero).

    Parameters
    ----------
    u, u_hat : ndarray, shape (n, m)
        The reference and its reproduction.

    Returns
    -------
    float
    """
    den = float(np.linalg.norm(u))
    return float(np.linalg.norm(u - u_hat)) / den if den > 0 else float("nan")


def count_windows(mask: np.ndarray) -> int:
    """Number of maximal runs of True in ``mask`` (learning windows).

    Parameters
    ----------
    mask : ndarray of bool

    Returns
    -------
    int
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.size == 0:
        return 0
    return int(mask[0]) + int(np.sum(mask[1:] & ~mask[:-1]))


def cut_metrics(x: np.ndarray, x_ref: np.ndarray, u: np.ndarray, u_hat: np.ndarray,
                cut: int | None, u_applied: np.ndarray | None = None) -> dict:
    """After-cut and final metrics of one run, shared by the engine, the studies and the peers.

    Parameters
    ----------
    x, x_ref : ndarray (n+1, nx)
        The plant's and the cloud's reference states.
    u, u_hat : ndarray (n, m)
        The cloud's u and the controller's output.
    cut : int or None
        Control step at which the link is cut (None or >= n: no cut).
    u_applied : ndarray (n, m), optional
        The u the plant held over each step (the network's output at the start of the step,
        before any feedback sub-step of that step). None: ``u_hat`` is what the plant held
        (a controller without sub-steps, e.g. the cloud-only plant or Nengo's).

    Returns
    -------
    dict
        ``state_deviation_final``; after a cut ``normalized_control_error_after_cut`` (of
        ``u_hat``, the end-of-step output), ``normalized_control_error_applied_after_cut``
        (of ``u_applied``, the causal error: what the plant felt),
        ``state_deviation_max_after_cut``, ``state_deviation_rel_max_after_cut`` (relative to
        ``|x_ref[0]|``), ``control_rmse_after_cut``; for a 6-state plant (the rendezvous)
        ``final_position_error_m`` and ``final_position_error_cloud_m``.
    """
    n = u.shape[0]
    dev = np.linalg.norm(x - x_ref, axis=1)
    x0n = float(np.linalg.norm(x_ref[0]))
    s = {"state_deviation_final": float(dev[-1])}
    if cut is not None and cut < n:
        err = u[cut:] - u_hat[cut:]
        s["normalized_control_error_after_cut"] = normalized_error(u[cut:], u_hat[cut:])
        held = u_hat if u_applied is None else u_applied
        s["normalized_control_error_applied_after_cut"] = normalized_error(u[cut:], held[cut:])
        s["state_deviation_max_after_cut"] = float(dev[cut:].max())
        s["state_deviation_rel_max_after_cut"] = (
            float(dev[cut:].max() / x0n) if x0n > 0 else float("nan"))
        s["control_rmse_after_cut"] = float(np.sqrt(np.mean(err**2)))
    if x.shape[1] == 6:
        s["final_position_error_m"] = float(np.linalg.norm(x[-1, :3]))
        s["final_position_error_cloud_m"] = float(np.linalg.norm(x_ref[-1, :3]))
    return s


def summarize(*, system, rec, u_eval, x_ref, net, link, wall_s, wall_total_s=None,
              phase=None, spikes_rehearsal=0, free=None):
    """The summary of one run: control error, state deviation, spikes, energy, link, and
    (where they apply) rehearsal, obstacles, the cut and the obstacle-free twin.

    Parameters
    ----------
    system : System
        The run's wiring (:func:`neuroedge.sim.assembly`).
    rec : Records
        The closed loop's records.
    u_eval : ndarray (n, m)
        What the cloud would have sent at every step: the reference of the error metrics.
    x_ref : ndarray (n+1, nx)
        The cloud's reference over the steps run.
    net : EdgeNetwork
    link : Link
    wall_s : float
        Wall time of the live closed loop (s).
    wall_total_s : float, optional
        Wall time including the rehearsal (s).
    phase : dict, optional
        The rehearsal's counters (:func:`neuroedge.sim.teaching.rehearse`).
    spikes_rehearsal : int
        Spikes emitted during the rehearsal (counted in the totals).
    free : dict, optional
        Summary of the same run without obstacles (``energy_increase_vs_free``).

    Returns
    -------
    summary : dict
    obstacle_positions : ndarray (n+1, n_obstacles, 3) or None
    """
    scenario = system.scenario
    energy_model = scenario.energy
    p = net.params
    n, m = rec.u_hat.shape
    N, Nb = p.N, p.nb
    substeps = p.effective_substeps
    err = u_eval - rec.u_hat
    dev = np.linalg.norm(rec.x - x_ref, axis=1)
    x0n = float(np.linalg.norm(x_ref[0]))
    spikes = int(rec.spikes.sum())
    stats = link.stats
    taught = rec.taught.astype(bool)
    phase = phase or {}
    learn_rehearsal = int(phase.get("rehearsal_weight_updates", 0))
    learn_live = net.learning_substeps - learn_rehearsal  # the counters include the rehearsal
    steps_rehearsal = int(phase.get("rehearsal_steps", 0))
    duty_live = float(np.mean(rec.received > 0)) if n else float("nan")
    s = {
        "scenario": scenario.name,
        "N": N,
        "n_basis": Nb,
        "seed": p.seed,
        "steps": n,
        "substeps": substeps,
        "dt": scenario.dt,
        "link_schedule": str(scenario.schedule),
        "link_check": scenario.schedule.check,
        "eta": p.eta,
        "rehearsal_eta": (system.teaching.rehearsal_eta if system.teaching.rehearsal_eta
                          is not None else p.eta) if steps_rehearsal else None,
        "normalized_control_error": normalized_error(u_eval, rec.u_hat),
        "normalized_control_error_applied": normalized_error(u_eval, rec.u_applied),
        "control_mse": float(np.mean(err**2)),
        "control_rmse": float(np.sqrt(np.mean(err**2))),
        "normalized_control_error_taught": normalized_error(u_eval[taught], rec.u_hat[taught])
        if taught.any() else float("nan"),
        "normalized_control_error_untaught": normalized_error(
            u_eval[~taught], rec.u_hat[~taught]) if (~taught).any() else float("nan"),
        "state_deviation_rel": normalized_error(x_ref, rec.x),  # nan if x_ref is all zero
        "state_deviation_max": float(dev.max()),
        "state_deviation_max_rel_x0": float(dev.max() / x0n) if x0n > 0 else float("nan"),
        "spikes": spikes,
        "spikes_per_neuron_max": int(rec.spikes.sum(axis=0).max()),
        "spikes_per_neuron_min": int(rec.spikes.sum(axis=0).min()),
        "silent_neurons": int(np.sum(rec.spikes.sum(axis=0) == 0)),
        "spike_fraction": spikes / (N * n),
        "spike_fraction_substeps": spikes / (N * n * substeps),
        "messages_down": stats.messages_down,
        "messages_up": stats.messages_up,
        "bytes_down": stats.bytes_down,
        "bytes_up": stats.bytes_up,
        "messages_lost": stats.lost_up + stats.lost_down,
        # copies and hold-backs of the fault model (not traffic): only where it makes them
        **({"messages_duplicated": stats.duplicated_up + stats.duplicated_down}
           if stats.duplicated_up + stats.duplicated_down else {}),
        **({"messages_reordered": stats.reordered_up + stats.reordered_down}
           if stats.reordered_up + stats.reordered_down else {}),
        # the fraction of control steps at which the edge needed the cloud's u: over the live
        # run, and over one timeline that also holds the rehearsal's steps (each of them driven
        # by the cloud's streamed (state, u) samples)
        "link_duty_cycle": duty_live,
        "link_duty_cycle_live": duty_live,
        "link_duty_cycle_total": (float(np.sum(rec.received > 0)) + steps_rehearsal)
        / (n + steps_rehearsal) if n + steps_rehearsal else float("nan"),
        "taught_fraction": float(np.mean(taught)),
        "learning_windows": count_windows(taught),
        "checks": int(rec.checks.sum()),
        # learning sub-steps of the rehearsal and of the live run
        "weight_updates": learn_live + learn_rehearsal,
        "weight_updates_live": learn_live,
        "synapse_updates": (learn_live + learn_rehearsal) * N * Nb,
        "wall_s": wall_s,
    }
    # nx: the basis input (the plant state, and the 6 obstacle features of learned avoidance)
    common = dict(N=N, Nb=Nb, m=m, nx=int(np.size(net.x_scale)), substeps=substeps,
                  basis_input=p.basis_input)
    live = energy_report(energy_model, spikes=spikes, steps=n, learn_substeps=learn_live,
                         bytes_total=stats.bytes_up + stats.bytes_down, **common)
    s.update(live)
    if phase:
        # every energy model with and without the rehearsal: the plain keys are the totals
        reh = energy_report(energy_model, spikes=int(phase.get("rehearsal_spikes",
                                                               spikes_rehearsal)),
                            steps=steps_rehearsal, learn_substeps=learn_rehearsal,
                            bytes_total=0, **common)
        for k in ENERGY_COUNTS:
            s[f"{k}_live"] = live[k]
            s[f"{k}_rehearsal"] = reh[k]
            s[k] = live[k] + reh[k]
        s["spike_energy_over_conventional"] = s["energy_pJ"] / s["energy_conventional_pJ"]
    cut = scenario.schedule.cut_step(scenario.dt)
    if cut is not None and cut < n:
        s["cut_time"] = scenario.schedule.cut_time
    s.update(cut_metrics(rec.x, x_ref, u_eval, rec.u_hat, cut, u_applied=rec.u_applied))
    s["teaching_design"] = system.teaching.design
    if phase:
        s.update(phase)
        s["spikes_live"] = spikes
        s["spikes"] = spikes + int(phase.get("rehearsal_spikes", spikes_rehearsal))
        s["wall_s_total"] = wall_total_s
    s["radio_over_spike_energy"] = (
        s["energy_radio_pJ"] / s["energy_pJ"] if s["energy_pJ"] > 0 else float("inf")
    )
    pos = None
    if system.obstacles:
        policy = system.policy
        window = system.interaction_window
        om, pos = obstacle_metrics(system.obstacles, scenario.dt, rec.x, x_ref)
        s.update(om)
        s["interaction_start_s"] = window[0] if window else float("nan")
        s["interaction_end_s"] = window[1] if window else float("nan")
        s["qp_failures"] = int(getattr(policy, "qp_failures", 0))
        s["qp_mean_solve_time_s"] = float(getattr(policy, "mean_solve_time_s", 0.0) or 0.0)
        if free is not None:
            s["energy_pJ_free"] = free["energy_pJ"]
            s["spikes_free"] = free["spikes"]
            s["energy_increase_vs_free"] = (
                s["energy_pJ"] / free["energy_pJ"] - 1.0 if free["energy_pJ"] > 0
                else float("nan"))
    return s, pos


def obstacle_metrics(obstacles, dt: float, x: np.ndarray, x_ref: np.ndarray):
    """Closest approach of the plant and of the cloud's path to the obstacles' centres.

    Returns the metrics and the obstacle positions (n+1, n_obstacles, 3).

    Parameters
    ----------
    obstacles : list of SphereObstacle
    dt : float
        Control period (s).
    x : ndarray, shape (n + 1, nx)
        The plant's states.
    x_ref : ndarray, shape (n + 1, nx)
        The cloud's states.

    Returns
    -------
    dict, ndarray
        The metrics (``min_obstacle_distance_plant``, ...) and the obstacles' positions
        over time ``(n + 1, k, 3)``.
    """
    t = np.arange(x.shape[0]) * dt
    pos = np.stack([ob.positions(t) for ob in obstacles], axis=1)
    d_plant = np.linalg.norm(x[:, None, :3] - pos, axis=2)
    d_cloud = np.linalg.norm(x_ref[:, None, :3] - pos, axis=2)
    radius = np.array([ob.radius for ob in obstacles])
    j = int(np.argmin(d_plant.min(axis=0) - radius))  # the obstacle approached most closely
    return {
        "keepout_radius": float(radius[j]),
        "min_obstacle_distance_plant": float(d_plant[:, j].min()),
        "min_obstacle_distance_cloud": float(d_cloud[:, j].min()),
        "min_obstacle_clearance_plant": float((d_plant - radius).min()),
        "min_obstacle_clearance_cloud": float((d_cloud - radius).min()),
        "keepout_entered_plant": bool(np.any(d_plant < radius)),
        "keepout_entered_cloud": bool(np.any(d_cloud < radius)),
    }, pos
