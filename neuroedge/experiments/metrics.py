"""What every run reports (SPEC.md section 4)."""

from __future__ import annotations

import numpy as np

from neuroedge.energy import energy_report


def normalized_error(u: np.ndarray, u_hat: np.ndarray) -> float:
    """``||u - u_hat||_2 / ||u||_2`` over the stacked time series (nan if ``u`` is all zero)."""
    den = float(np.linalg.norm(u))
    return float(np.linalg.norm(u - u_hat)) / den if den > 0 else float("nan")


def count_windows(mask: np.ndarray) -> int:
    """Number of maximal runs of True in ``mask`` (learning windows)."""
    mask = np.asarray(mask, dtype=bool)
    if mask.size == 0:
        return 0
    return int(mask[0]) + int(np.sum(mask[1:] & ~mask[:-1]))


def summarize(*, scenario, rec, u_eval, x_ref, net, link, wall_s, energy_model) -> dict:
    """The summary of one run: control error, state deviation, spikes, energy, link."""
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
    s = {
        "scenario": scenario.name,
        "N": N,
        "n_basis": Nb,
        "seed": p.seed,
        "steps": n,
        "substeps": substeps,
        "dt": scenario.dt,
        "link_schedule": str(scenario.schedule),
        "eta": p.eta,
        "normalized_control_error": normalized_error(u_eval, rec.u_hat),
        "normalized_control_error_applied": normalized_error(u_eval, rec.u_applied),
        "control_mse": float(np.mean(err**2)),
        "control_rmse": float(np.sqrt(np.mean(err**2))),
        "normalized_control_error_taught": normalized_error(u_eval[taught], rec.u_hat[taught])
        if taught.any() else float("nan"),
        "normalized_control_error_untaught": normalized_error(
            u_eval[~taught], rec.u_hat[~taught]) if (~taught).any() else float("nan"),
        "state_deviation_rel": float(np.linalg.norm(rec.x - x_ref) / np.linalg.norm(x_ref)),
        "state_deviation_max": float(dev.max()),
        "state_deviation_max_rel_x0": float(dev.max() / x0n) if x0n > 0 else float("nan"),
        "state_deviation_final": float(dev[-1]),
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
        "link_duty_cycle": float(np.mean(rec.received > 0)),
        "taught_fraction": float(np.mean(taught)),
        "learning_windows": count_windows(taught),
        "checks": int(rec.checks.sum()),
        "weight_updates": net.learning_substeps,
        "synapse_updates": net.learning_substeps * N * Nb,
        "wall_s": wall_s,
    }
    s.update(energy_report(
        energy_model, spikes=spikes, N=N, Nb=Nb, m=m, nx=rec.x.shape[1], steps=n,
        substeps=substeps, learn_substeps=net.learning_substeps, basis_input=p.basis_input,
        bytes_total=stats.bytes_up + stats.bytes_down,
    ))
    s["radio_over_spike_energy"] = (
        s["energy_radio_pJ"] / s["energy_pJ"] if s["energy_pJ"] > 0 else float("inf")
    )
    cut = scenario.schedule.cut_step(scenario.dt)
    if cut is not None and cut < n:
        s["cut_time"] = scenario.schedule.cut_time
        s["normalized_control_error_after_cut"] = normalized_error(u_eval[cut:],
                                                                   rec.u_hat[cut:])
        s["state_deviation_max_after_cut"] = float(dev[cut:].max())
        s["state_deviation_rel_max_after_cut"] = (
            float(dev[cut:].max() / x0n) if x0n > 0 else float("nan"))
        s["control_rmse_after_cut"] = float(np.sqrt(np.mean(err[cut:] ** 2)))
    return s


def obstacle_metrics(obstacles, dt: float, x: np.ndarray, x_ref: np.ndarray):
    """Closest approach of the plant and of the cloud's path to the obstacles' centres.

    Returns the metrics and the obstacle positions (n+1, n_obstacles, 3).
    """
    t = np.arange(x.shape[0]) * dt
    pos = np.stack([np.array([ob.position(ti) for ti in t]) for ob in obstacles], axis=1)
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
