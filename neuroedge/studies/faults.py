"""Fault grids: a scenario under link loss, latency and outages, over seeds.

:func:`faults` runs the cartesian product of the fault settings given, each setting over the
seeds, through :func:`neuroedge.studies.sweep.sweep` (its parallel backends, its per-run
files, its resume), and gathers one row per run: the fault settings, the seed, the errors,
the link's counters and the run's verdict. :func:`write_faults` writes ``faults.json`` (the
rows) and ``faults.nc`` (the same, with dimensions ``(setting, seed)``).
"""

from __future__ import annotations

import itertools
import json
import math
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from neuroedge.config.scenario import Scenario, check_owned, load_scenario
from neuroedge.errors import NeuroedgeError
from neuroedge.io import atomic_write, write_json
from neuroedge.sim.link_setup import check_link_errors
from neuroedge.sim.runner import silence_time
from neuroedge.studies.sweep import parse_seeds, run_file_name, sweep

__all__ = ["FAULT_AXES", "ROW_KEYS", "faults", "parse_outage", "parse_silence", "setting_label",
           "write_faults"]

#: The fault axes: name -> the scenario key each sets.
FAULT_AXES = {"loss": "link.loss", "latency_steps": "link.latency_steps",
              "outage": "link.outages", "silence": "network.silence"}
#: What each row reports (where the run has it).
ROW_KEYS = ("normalized_control_error", "normalized_control_error_after_cut",
            "final_position_error_m", "min_obstacle_distance_plant", "keepout_radius",
            "taught_fraction", "messages_lost", "link_retries", "link_lost_events",
            "u_held_steps", "rehearsal_samples_delivered", "neurons_silenced",
            "silenced_at_s", "spikes", "verdict")


def parse_outage(text: str) -> tuple[float, float] | None:
    """``T0:T1`` (s) as a window, ``none`` as no outage.

    Parameters
    ----------
    text : str

    Returns
    -------
    tuple of float or None
    """
    s = str(text).strip()
    if s.lower() in ("none", "-", ""):
        return None
    a, sep, b = s.partition(":")
    try:
        t0, t1 = float(a), float(b)
    except ValueError:
        t0 = t1 = math.nan
    if not sep or not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise NeuroedgeError(f"--outage {s!r}: expected T0:T1 with T1 > T0 (seconds)")
    return t0, t1


def parse_silence(text: str) -> tuple[list[float], float | None]:
    """``F1,F2,...[@T]``: fractions of the neurons silenced (each in [0, 1]) and the time T
    (s) at which they fall silent (None: mid-run).

    Parameters
    ----------
    text : str

    Returns
    -------
    tuple
        The fractions and T.
    """
    s = str(text).strip()
    fr, sep, at = s.partition("@")
    try:
        vals = [float(v) for v in fr.split(",") if v.strip()]
        t = float(at) if sep else None
    except ValueError:
        vals, t = [], None
    if not vals or not all(0.0 <= v <= 1.0 for v in vals) or (
            t is not None and not (math.isfinite(t) and t >= 0)):
        raise NeuroedgeError(f"--silence {s!r}: expected fractions in [0, 1] separated by "
                             "commas, optionally @T (s, >= 0), e.g. 0,0.1,0.3@5")
    return vals, t


def setting_label(setting: dict, silence_at: float | None = None) -> str:
    """A short name of one fault setting (``loss=0.1,latency_steps=0,outage=none``).

    Parameters
    ----------
    setting : dict
    silence_at : float, optional
        When the silencing happens (s): a setting that silences neurons is then labelled
        ``silence=0.5@5``.

    Returns
    -------
    str
    """
    def fmt(v):
        if v is None:
            return "none"
        if isinstance(v, tuple):
            return f"{v[0]:g}:{v[1]:g}"
        return f"{v:g}"

    def at(k, v):
        return f"@{silence_at:g}" if k == "silence" and v and silence_at is not None else ""
    return ",".join(f"{k}={fmt(v)}{at(k, v)}" for k, v in setting.items())


def _overrides(setting: dict) -> dict:
    out = {}
    for k, v in setting.items():
        if k == "outage":
            out[FAULT_AXES[k]] = [] if v is None else [list(v)]
        else:
            out[FAULT_AXES[k]] = v
    return out


def faults(scenario: Scenario | str | Path, *, loss: Sequence[float] = (0.0,),
           latency_steps: Sequence[int] = (0,), outage: Sequence = (None,),
           silence: Sequence[float] = (0.0,), silence_at: float | None = None,
           seeds: int | Sequence[int] = 10, overrides: dict | None = None, jobs: int = 1,
           backend: str = "loky", out: str | Path | None = None, progress=None) -> list[dict]:
    """Run ``scenario`` under every combination of the fault settings, over the seeds.

    Parameters
    ----------
    scenario : Scenario, str or Path
    loss : sequence of float
        ``link.loss`` values, each in [0, 1).
    latency_steps : sequence of int
        ``link.latency_steps`` values (cloud -> edge delay in control steps).
    outage : sequence of (t0, t1) or None
        One outage window per setting (None: none).
    silence : sequence of float
        ``network.silence`` values: the fraction of the edge's neurons silenced (never to
        spike again) at ``silence_at``.
    silence_at : float, optional
        ``network.silence_at`` (s) for every run (None: mid-run).
    seeds : int or sequence of int
        ``network.seed`` values (an integer K: 0 .. K-1).
    overrides : dict, optional
        Dotted scenario keys applied to every run.
    jobs, backend : int, str
        As for :func:`neuroedge.studies.sweep.sweep`.
    out : str or Path, optional
        Folder: the runs of setting ``i`` are stored (and resumed) in ``out/settings/i/``.
    progress : callable, optional
        ``progress(n_done, n_total)`` over all runs.

    Returns
    -------
    list of dict
        One row per run.
    """
    owned = {"link.loss": "--loss", "link.latency_steps": "--latency",
             "link.outages": "--outage", "network.silence": "--silence",
             "network.seed": "--seeds"}
    if silence_at is not None:
        owned["network.silence_at"] = "--silence F@T"
    check_owned(overrides or {}, owned, "faults")
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if silence_at is not None:
        overrides = dict(overrides or {}, **{"network.silence_at": float(silence_at)})
    if overrides:
        scn = scn.with_overrides(overrides)
    seed_list = parse_seeds(seeds)
    axes = {"loss": list(loss), "latency_steps": [int(v) for v in latency_steps],
            "outage": list(outage), "silence": [float(v) for v in silence]}
    for name, vals in axes.items():
        if not vals:
            raise NeuroedgeError(f"faults: no values for {name}")
    settings = [dict(zip(axes, combo, strict=True)) for combo in itertools.product(*axes.values())]
    for st in settings:  # every setting validated before anything runs
        try:
            check_link_errors(scn.with_overrides(_overrides(st)))
        except NeuroedgeError as exc:
            raise NeuroedgeError(f"faults: the setting {setting_label(st)}: {exc}") from None
    total, done = len(settings) * len(seed_list), 0
    t_silence = silence_time(scn)  # when neurons are silenced: the same for every setting
    rows = []
    with tempfile.TemporaryDirectory(prefix="neuroedge-faults-") as tmp:
        base = Path(out) if out is not None else Path(tmp)
        for i, st in enumerate(settings):
            sub = base / "settings" / str(i)

            def prog(n_done, n_total, first=done):
                if progress is not None:
                    progress(first + n_done, total)

            sweep(scn, [scn.network.N], seed_list, overrides=_overrides(st), jobs=jobs,
                  backend=backend, out=sub, progress=prog)
            done += len(seed_list)
            for seed in seed_list:
                rec = json.loads((sub / "runs" / run_file_name(scn.network.N, seed)).read_text())
                s = rec["summary"]
                row = {"setting": i, "label": setting_label(st, t_silence),
                       "loss": st["loss"], "latency_steps": st["latency_steps"],
                       "outage": None if st["outage"] is None else list(st["outage"]),
                       "silence": st["silence"], "seed": int(seed)}
                if rec.get("error"):
                    row["error"] = rec["error"]
                    row["verdict"] = "error"
                row.update({k: s[k] for k in ROW_KEYS if k in s and s[k] is not None})
                rows.append(row)
    return rows


def write_faults(rows: list[dict], out: str | Path, scenario: str,
                 parameters: dict | None = None) -> Path:
    """Write ``faults.json`` (one row per run) and ``faults.nc`` (setting x seed).

    Parameters
    ----------
    rows : list of dict
        From :func:`faults`.
    out : str or Path
    scenario : str
        The scenario's name (an attribute of both files).
    parameters : dict, optional
        What else produced them (the scenario as run, the overrides, the grid): in
        ``faults.json`` as they are, in ``faults.nc`` as JSON attributes.

    Returns
    -------
    Path
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = sorted({r["setting"] for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    by = {(r["setting"], r["seed"]): r for r in rows}
    data = {}
    keys = [k for k in ROW_KEYS if k != "verdict" and any(k in r for r in rows)]
    for k in keys:
        a = np.full((len(settings), len(seeds)), np.nan)
        for i, s in enumerate(settings):
            for j, sd in enumerate(seeds):
                v = by.get((s, sd), {}).get(k)
                if isinstance(v, int | float) and not isinstance(v, bool):
                    a[i, j] = v
        data[k] = (("setting", "seed"), a)
    verdict = np.array([[str(by.get((s, sd), {}).get("verdict", "")) for sd in seeds]
                        for s in settings])
    first = {s: next(r for r in rows if r["setting"] == s) for s in settings}
    ds = xr.Dataset(
        {**data, "verdict": (("setting", "seed"), verdict)},
        coords={"setting": settings, "seed": seeds,
                "label": ("setting", [first[s]["label"] for s in settings]),
                "loss": ("setting", [first[s]["loss"] for s in settings]),
                "latency_steps": ("setting", [first[s]["latency_steps"] for s in settings]),
                "outage": ("setting", ["none" if first[s]["outage"] is None
                                       else json.dumps(first[s]["outage"]) for s in settings]),
                "silence": ("setting", [first[s].get("silence", 0.0) for s in settings])})
    ds.attrs["scenario"] = scenario
    for k, v in (parameters or {}).items():
        ds.attrs[k] = v if isinstance(v, str) else json.dumps(v, default=float)
    atomic_write(out / "faults.nc", lambda p: ds.to_netcdf(p, engine="h5netcdf"))
    write_json(out / "faults.json", {"scenario": scenario, **(parameters or {}), "rows": rows})
    return out


def median_table(rows: list[dict], metric: str) -> list[tuple[str, float, float, int]]:
    """Per setting: label, median and worst of ``metric`` over seeds, runs not ``ok``.

    Parameters
    ----------
    rows : list of dict
    metric : str

    Returns
    -------
    list of tuple
    """
    out = []
    for s in sorted({r["setting"] for r in rows}):
        rs = [r for r in rows if r["setting"] == s]
        v = np.array([r.get(metric, np.nan) for r in rs], dtype=float)
        bad = sum(r.get("verdict") != "ok" for r in rs)
        ok = v[np.isfinite(v)]
        out.append((rs[0]["label"], float(np.median(ok)) if ok.size else math.nan,
                    float(ok.max()) if ok.size else math.nan, bad))
    return out


def _register_section():
    from neuroedge.studies.frontpage import Section, register

    @register("faults", order=20)
    def faults_section(out: Path, quick: bool) -> Section:
        """The link under loss: linear-autonomy over a loss grid (3 seeds quick, 10 full).

        Parameters
        ----------
        out : Path
        quick : bool
        """
        from neuroedge.report.faults_figures import fault_figures

        seeds = 3 if quick else 10
        rows = faults("linear-autonomy", loss=(0.0, 0.1, 0.3, 0.5), seeds=seeds, out=out)
        write_faults(rows, out, "linear-autonomy")
        figs = fault_figures(rows, out, "linear-autonomy")
        metric = "normalized_control_error_after_cut"
        lost = {lab: med for lab, med, _, _ in median_table(rows, "messages_lost")}
        table = [{"setting": lab, "median error after cut": f"{med:.4f}",
                  "worst": f"{worst:.4f}", "median messages lost": f"{lost[lab]:.0f}",
                  "runs not ok": f"{bad} / {seeds}"}
                 for lab, med, worst, bad in median_table(rows, metric)]
        fig = next((p for p in figs if p.name == f"faults_{metric}_vs_loss.png"), None)
        return Section(
            title="A link that loses messages",
            text=("Every message is authenticated (HMAC-SHA256), sequence-numbered and checked; "
                  "requests are acknowledged and retried, the last u is held over gaps of up "
                  "to 30 ms. linear-autonomy (taught for 3 s, then the link is cut) with each "
                  f"message lost at random, over {seeds} seeds. The edge learns from fewer "
                  "steps as the loss grows; at 0.5 some runs end degraded (see runs not ok)."),
            columns=["setting", "median error after cut", "worst", "median messages lost",
                     "runs not ok"],
            rows=table,
            figures={"error after the cut against the loss": fig} if fig else {},
            command=f"neuroedge faults linear-autonomy --loss 0,0.1,0.3,0.5 --seeds {seeds}")


_register_section()
