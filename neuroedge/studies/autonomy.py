"""``neuroedge autonomy``: cut the link at T and compare who keeps the plant.

Controllers, on the same plant, teacher and cut:

(i)   ``cloud-only``: a plain cloud-controlled plant that holds the last u it received;
(ii)  ``seed-network``: the seed's network (rate basis, seed parameters), seed schedule until T;
(iii) ``state-network``: the state-input network (``{scenario}-autonomy``) with each teaching
      design (live, rehearsal, probe); with obstacles also ``state-network+shield``, the same
      network with the edge shield (:mod:`neuroedge.control.shield`) on its output;
(iv)  ``nengo-pes``: Nengo's PES-learned controller (optional extra ``neuroedge[peers]``).
"""

from __future__ import annotations

import numpy as np

from neuroedge.config.scenario import builtin_names, check_owned, load_scenario
from neuroedge.errors import NeuroedgeError
from neuroedge.sim import assemble, run
from neuroedge.sim.metrics import cut_metrics, obstacle_metrics
from neuroedge.studies.sweep.grid import parse_seeds

KEYS = (
    "controller", "design", "seed", "normalized_control_error_after_cut",
    "normalized_control_error_applied_after_cut", "state_deviation_max_after_cut",
    "state_deviation_rel_max_after_cut",
    "state_deviation_final", "final_position_error_m", "min_obstacle_distance_plant",
    "min_obstacle_clearance_plant", "keepout_entered_plant", "shield_interventions",
    "shield_energy_pJ", "keepout_radius", "spikes", "energy_pJ", "messages_down", "messages_up",
    "link_duty_cycle", "wall_s",
)


def _record(controller: str, design: str, seed: int, s: dict) -> dict:
    rec = {"controller": controller, "design": design, "seed": seed}
    for k in KEYS[3:]:
        v = s.get(k)
        v = float("nan") if v is None else v  # None: not defined for this run
        rec[k] = v if not isinstance(v, np.generic) else v.item()
    rec["verdict"] = s.get("verdict")  # None: no run of neuroedge's (the cloud alone)
    rec["verdict_reasons"] = list(s.get("verdict_reasons") or [])
    return rec


def cloud_only(base, cut: float) -> tuple[dict, dict]:
    """A plant driven by the cloud's u directly; after the cut it holds the last u received.

    Returns the metrics and the trajectories (for the figure).

    Parameters
    ----------
    base : Scenario
    cut : float
        Time of the cut (s).

    Returns
    -------
    dict, dict
        The metrics and the trajectories.
    """
    dt, n = base.dt, base.n_steps
    sysm = assemble(base)
    plant, cloud, obstacles, x0 = sysm.plant, sysm.cloud, sysm.obstacles, sysm.x0
    c = min(int(np.ceil(cut / dt - 1e-9)), n)
    u = cloud.u_ref.copy()
    if c > 0:
        u[c:] = u[c - 1]
    else:
        u[:] = 0.0
    x = np.empty_like(cloud.x_ref)
    x[0] = x0
    for i in range(n):
        x[i + 1] = plant.Ad @ x[i] + plant.Bd @ u[i]
    s = {
        **cut_metrics(x, cloud.x_ref, cloud.u_ref, u, c),
        "spikes": 0, "energy_pJ": 0.0, "messages_down": c, "messages_up": 0,
        "link_duty_cycle": c / n, "wall_s": 0.0,
    }
    if obstacles:
        om, _ = obstacle_metrics(obstacles, dt, x, cloud.x_ref)
        s.update(om)
    return s, {"t": np.arange(n) * dt, "x": x[:-1], "x_ref": cloud.x_ref[:-1], "u": cloud.u_ref,
               "u_hat": u}


#: the scenario keys that define the task every row of :func:`compare` is judged on
SHARED_SECTIONS = ("plant", "controller", "obstacles", "simulation")
SHARED_KEYS = ("link.loss", "link.latency_steps", "link.outages")


def shared_overrides(overrides: dict) -> dict:
    """The overrides that define the task (:data:`SHARED_SECTIONS`, :data:`SHARED_KEYS`):
    dotted keys under those sections, those keys, or those sections given as tables.

    Parameters
    ----------
    overrides : dict

    Returns
    -------
    dict
    """
    return {k: v for k, v in overrides.items()
            if k in SHARED_KEYS or k in SHARED_SECTIONS or k.split(".")[0] in SHARED_SECTIONS}


def compare(scenario: str, cut: float, *, designs=("live", "rehearsal", "probe"), seeds=10,
            schedule: str = "teach", nengo: bool = True, progress=None,
            overrides: dict | None = None, shield: bool | None = None) -> tuple[list, dict]:
    """Run every controller and design over ``seeds`` seeds with the link cut at ``cut`` s.

    Parameters
    ----------
    scenario : str
        A base scenario (``linear``, ``rendezvous``, ``rendezvous-static``); its state-input
        companion is ``{scenario}-autonomy``.
    schedule : {"teach", "cut"}
        Before the cut the state network is taught at every step (``teach``) or with the
        seed's periodic checks (``cut``).
    cut : float
        Time (s) at which the link is cut, within the run.
    designs : sequence of str
        Teaching designs of the state network (``live``, ``rehearsal``, ``probe``).
    seeds : int or sequence of int
        ``range(seeds)`` for an integer (>= 1), else the seeds themselves (not empty).
    nengo : bool
        Include Nengo PES when the ``peers`` extra is installed.
    progress : callable, optional
        ``progress(n_done, n_total, what)``.
    overrides : dict, optional
        Scenario keys to change (e.g. ``network.N``). Those that define the task
        (:func:`shared_overrides`: the plant, the cloud's controller, the obstacles, the
        simulation, the link's faults) change every row, so the rows stay comparable; the
        others (the network, its teaching, the edge's safety ...) only the state network's.
    shield : bool, optional
        Also run every state-network design with the edge shield on (``state-network+shield``).
        None (default): when the scenario has obstacles.

    Returns
    -------
    records : list of dict
        One per controller, design and seed.
    examples : dict
        Example trajectories (the first seed) for the figure.
    """
    if schedule not in ("teach", "cut"):
        raise NeuroedgeError(f"--schedule must be 'teach' or 'cut', got {schedule!r}")
    check_owned(overrides or {}, {"link.schedule": "--cut and --schedule",
                                  "network.seed": "--seeds", "teaching.design": "--design"},
                "autonomy")
    shared_ov = shared_overrides(overrides or {})
    base = load_scenario(scenario, shared_ov or None)
    companion = f"{scenario}-autonomy"
    if companion not in builtin_names():
        raise NeuroedgeError(f"scenario {scenario!r} has no state-input companion "
                             f"{companion!r}; built-in: {', '.join(builtin_names())}")
    if not (0 < cut < base.duration):  # at 0 nothing is taught, at the end nothing is left
        raise NeuroedgeError(f"--cut must lie inside the run, 0 < T < {base.duration:g} s "
                             f"(before it the edge is taught, after it it is alone), got {cut:g}")
    designs = tuple(dict.fromkeys(designs))  # a design given twice is run once
    for d in designs:
        if d not in ("live", "rehearsal", "probe"):
            raise NeuroedgeError(f"unknown design {d!r}; expected live, rehearsal or probe")
    seed_list = parse_seeds(seeds)
    records, examples = [], {}
    s, tr = cloud_only(base, cut)
    for seed in seed_list:
        records.append(_record("cloud-only", "hold-last-u", seed, s))
    examples["cloud-only"] = tr
    jobs = [("seed-network", "live", scenario, {**shared_ov, "link.schedule": f"cut:{cut}"})]
    k_ramp = [cut / 2, cut]
    for d in designs:
        ov = {"teaching.design": d, "link.schedule": f"{schedule}:{cut}",
              "network.k_anneal": k_ramp, **(overrides or {})}
        if d == "probe":
            ov["simulation.cloud"] = "measured"
        jobs.append(("state-network", d, companion, ov))
    if shield is None:
        shield = bool(base.obstacles)
    if base.obstacles:  # the scenarios' shield is on by default: the plain rows go without
        jobs = [(c, d, name, {**ov, "shield.enabled": False}) for c, d, name, ov in jobs]
    if shield:
        jobs += [("state-network+shield", d, name, {**ov, "shield.enabled": True})
                 for c, d, name, ov in jobs if c == "state-network"]
    total = len(jobs) * len(seed_list) + (len(seed_list) if nengo else 0)
    done = 0
    shared = None  # the cloud's reference of the last run: reused where its digest matches
    for controller, design, name, ov in jobs:
        for seed in seed_list:
            res = run(name, overrides={**ov, "network.seed": seed}, compare_free=False,
                      cloud_reference=shared)
            shared = res.cloud_reference or shared
            records.append(_record(controller, design, seed, res.summary))
            if seed == seed_list[0]:
                ds = res.dataset
                examples[f"{controller}:{design}"] = {
                    "t": ds.time.values, "x": ds.x.values, "x_ref": ds.x_ref.values,
                    "u": ds.u.values, "u_hat": ds.u_hat.values}
            done += 1
            if progress:
                progress(done, total, f"{controller} {design} seed {seed}")
    if nengo:
        from neuroedge.peers import nengo_pes

        if not nengo_pes.available():
            # the table says so: a row with no numbers instead of a silently missing one
            records.append({"controller": "nengo-pes", "design": NENGO_SKIPPED, "seed": None})
            if progress:
                progress(done, total - len(seed_list), "nengo not installed: skipped")
        else:
            for seed in seed_list:
                out = nengo_pes.run_pes(base, seed=seed, cut_time=cut)
                records.append(_record("nengo-pes", "live", seed, out["metrics"]))
                if seed == seed_list[0]:
                    examples["nengo-pes:live"] = {k: out[k] for k in
                                                  ("t", "x", "x_ref", "u_teacher", "u_hat")}
                    examples["nengo-pes:live"]["u"] = examples["nengo-pes:live"].pop(
                        "u_teacher")
                done += 1
                if progress:
                    progress(done, total, f"nengo-pes seed {seed}")
    return records, examples


#: the design column of the Nengo row when the ``peers`` extra is not installed
NENGO_SKIPPED = "not run: the peers extra (Nengo) is not installed"

# the worst seed is the smallest of these (closest approach), the largest of the others
WORST_IS_MIN = {"min_obstacle_distance_plant", "min_obstacle_clearance_plant"}


def table(records: list[dict]) -> list[dict]:
    """Median and worst over seeds per controller and design (``{key}_median``,
    ``{key}_worst``): the worst is the minimum over seeds for a closest approach
    (``min_obstacle_distance_plant``, ``min_obstacle_clearance_plant``), the maximum for every
    other key (errors, deviations, counts; ``keepout_entered_plant``: 1 if any seed entered),
    and ``keepout_entered_seeds``, how many seeds entered.

    Parameters
    ----------
    records : list of dict
        What :func:`compare` returned.

    Returns
    -------
    list of dict
    """
    groups: dict[tuple, list] = {}
    for r in records:
        groups.setdefault((r["controller"], r["design"]), []).append(r)
    rows = []
    for (c, d), rs in groups.items():
        row = {"controller": c, "design": d, "seeds": sum(r.get("seed") is not None for r in rs),
               "keepout_entered_seeds": sum(r.get("keepout_entered_plant") is True
                                            or r.get("keepout_entered_plant") == 1 for r in rs)}
        for k in KEYS[3:]:
            v = np.array([r.get(k, np.nan) for r in rs], dtype=float)
            row[f"{k}_median"] = float(np.nanmedian(v)) if np.isfinite(v).any() else float("nan")
            worst = np.nanmin if k in WORST_IS_MIN else np.nanmax
            row[f"{k}_worst"] = float(worst(v)) if np.isfinite(v).any() else float("nan")
        rows.append(row)
    return rows
