"""The ``auto`` scenario on every zoo plant, over seeds (``neuroedge zoo``)."""

from __future__ import annotations

import copy
import math

import numpy as np

from neuroedge.config.scenario import check_owned
from neuroedge.control import lqr
from neuroedge.errors import NeuroedgeError
from neuroedge.plants import zoo as plant_zoo
from neuroedge.sim.runner import run
from neuroedge.studies.frontpage import Section, register

COLUMNS = ("verdict", "ready_at_s", "handover_at_s", "normalized_control_error_after_cut",
           "normalized_control_error_applied_after_cut",
           "state_deviation_rel_max_after_handover", "state_deviation_rel_max_after_cut",
           "spikes", "messages_down", "messages_up", "link_duty_cycle", "ended_at_s")


def run_plant(name: str, seed: int, overrides: dict | None = None) -> dict:
    """One ``auto`` run on the zoo plant ``name`` with network seed ``seed``.

    Parameters
    ----------
    name : str
        A zoo plant (:func:`neuroedge.plants.zoo.names`).
    seed : int
    overrides : dict, optional
        More scenario keys.

    Returns
    -------
    dict
        The plant, the seed and the :data:`COLUMNS` of its summary.
    """
    from neuroedge.control.lqr import LQRController
    from neuroedge.studies.suite import conventional_beside

    z = plant_zoo.get(name)
    K = lqr(z.cloud_model.A, z.cloud_model.B, z.Q, z.R)
    twin = copy.deepcopy(z.plant)  # the conventional edge's plant, as the spiking edge gets it
    # an LTI plant is its own exact model; a nonlinear one comes with its linearisation
    model = None if hasattr(z.plant, "Ad") else z.cloud_model
    res = run("auto", plant=z.plant, controller=lambda x, t: -K @ x, cloud_model=model,
              overrides={"network.seed": seed, "simulation.duration": z.duration,
                         "link.schedule": f"handover:{z.handover}", **(overrides or {})})
    s = res.summary
    scn = res.scenario  # the zoo's duration and deadline, or the overrides'
    cut = scn.schedule.cut_step(scn.dt)
    out = {"plant": name, "seed": seed, "duration": scn.duration,
           "deadline": None if cut is None else cut * scn.dt}
    for c in COLUMNS:
        out[c] = s.get(c)
    out["verdict_reasons"] = list(s.get("verdict_reasons") or [])
    # the conventional edge (the cloud's K in fp32) on the same plant, judged the same way
    conv = conventional_beside(LQRController(z.cloud_model.A, z.cloud_model.B, z.Q, z.R),
                               twin, z.cloud_model, np.asarray(twin.state, dtype=float),
                               scn.n_steps, cut if cut is not None else 0, model is None)
    conv.pop("state_norm")
    out.update(conv)
    out["teaching_design"] = s["teaching_design"]
    out["cloud"] = s["network_config"]["cloud"]
    if out["state_deviation_rel_max_after_handover"] is None:
        out["state_deviation_rel_max_after_handover"] = s.get(
            "state_deviation_rel_max_after_cut")
    return out


def zoo_study(seeds: int = 10, names=None, progress=None,
              overrides: dict | None = None) -> list[dict]:
    """Every zoo plant (or ``names``) with seeds ``0 .. seeds - 1``.

    Parameters
    ----------
    seeds : int
    names : list of str, optional
    progress : callable, optional
        ``progress(done, total, label)``.
    overrides : dict, optional
        More keys of the ``auto`` scenario for every run (:func:`run_plant`), e.g.
        ``{"link.loss": 0.3}``.

    Returns
    -------
    list of dict
        One record per run (:func:`run_plant`).
    """
    check_owned(overrides or {}, {"network.seed": "--seeds"}, "zoo")
    for key in overrides or {}:
        if key.split(".")[0] in ("plant", "controller"):
            raise NeuroedgeError(
                f"--set {key}: the zoo runs each plant of neuroedge.plants.zoo with its own "
                f"model, start state and LQR, not the scenario's [{key.split('.')[0]}]")
    names = list(names) if names else plant_zoo.names()
    total, out = len(names) * seeds, []
    for i, name in enumerate(names):
        for s in range(seeds):
            if progress is not None:
                progress(i * seeds + s, total, f"{name} seed {s}")
            out.append(run_plant(name, s, overrides))
    if progress is not None:
        progress(total, total, "done")
    return out


def _tally(vals) -> dict:
    out = {}
    for v in vals:
        if v is not None:
            out[v] = out.get(v, 0) + 1
    return out


def _med(vals):
    v = [x for x in vals if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return float(np.median(v)) if v else None


def _max(vals):
    v = [x for x in vals if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return float(np.max(v)) if v else None


def zoo_table(records: list[dict]) -> list[dict]:
    """One row per plant: verdict counts, medians, and the worst deviation over seeds.

    Parameters
    ----------
    records : list of dict
        From :func:`zoo_study`.

    Returns
    -------
    list of dict
    """
    rows = []
    for name in dict.fromkeys(r["plant"] for r in records):
        rs = [r for r in records if r["plant"] == name]
        counts = {}
        for r in rs:
            counts[r["verdict"]] = counts.get(r["verdict"], 0) + 1
        ready = [r["ready_at_s"] for r in rs]
        rows.append({
            "plant": name, "seeds": len(rs), "verdicts": counts,
            "all_ok": counts.get("ok", 0) == len(rs),
            "ready": sum(x is not None for x in ready),
            "ready_at_s_median": _med(ready),
            "handover_at_s_median": _med([r["handover_at_s"] for r in rs]),
            "deadline": rs[0]["deadline"],
            "error_after_cut_median": _med([r["normalized_control_error_after_cut"]
                                            for r in rs]),
            "error_after_cut_causal_median": _med(
                [r["normalized_control_error_applied_after_cut"] for r in rs]),
            "deviation_rel_after_handover_max": _max(
                [r["state_deviation_rel_max_after_handover"] for r in rs]),
            "deviation_rel_after_cut_max": _max([r["state_deviation_rel_max_after_cut"]
                                                 for r in rs]),
            "spikes_median": _med([r["spikes"] for r in rs]),
            "messages_down_median": _med([r["messages_down"] for r in rs]),
            "messages_up_median": _med([r["messages_up"] for r in rs]),
            "duty_median": _med([r["link_duty_cycle"] for r in rs]),
            "teaching_design": rs[0]["teaching_design"], "cloud": rs[0]["cloud"],
            "conventional": _tally(r.get("conv_verdict") for r in rs),
        })
    return rows


@register("zoo", order=40)
def zoo_section(out, quick: bool) -> Section:
    """Front-page section: the ``auto`` scenario on the zoo (quick: one seed, no CW plant,
    whose 360 s run takes ~15 s).

    Parameters
    ----------
    out : Path
        The section's folder.
    quick : bool

    Returns
    -------
    Section
    """
    from neuroedge.report.zoo_figures import fig_zoo

    names = [n for n in plant_zoo.names() if not (quick and n == "cw")]
    seeds = 1 if quick else 3
    rows = zoo_table(zoo_study(seeds, names))
    fig = fig_zoo(rows, out / "zoo.png")
    not_ok = [r["plant"] for r in rows if not r["all_ok"]]
    text = (f"The built-in scenario `auto` (the cloud configures the edge, checks it is ready, "
            f"hands over; the link is cut at the plant's deadline in any case) on "
            f"{len(names)} zoo plants, {seeds} seed(s) each. "
            + (f"Not ok in every seed: {', '.join(not_ok)} (see docs/autoconfig.md for why)."
               if not_ok else "Every plant ok in every seed."))
    cols = ["plant", "verdicts", "ready", "handover_at_s_median",
            "deviation_rel_after_handover_max", "spikes_median", "messages_down_median",
            "duty_median", "conventional"]
    table = [{**{c: r[c] for c in cols}, "verdicts": ", ".join(
        f"{k} {v}/{r['seeds']}" for k, v in r["verdicts"].items()), "conventional": ", ".join(
        f"{k} {v}/{r['seeds']}" for k, v in r["conventional"].items())} for r in rows]
    return Section(title="Plants nobody tuned the edge for (network.config = auto)", text=text,
                   columns=cols, rows=table, figures={"worst deviation after the handover":
                                                      fig},
                   command=f"neuroedge zoo --seeds {seeds}"
                   + ("".join(f" --plant {n}" for n in names) if quick else ""))
