"""``neuroedge reproduce``: every experiment of the seed in one command, and a claims table.

The seed's experiments live here, in one place, like a "from papers" example: the linear
workbench (section 4.1, Fig. 3-6), the N-sweep (Fig. 5b, 5c), the three rendezvous scenarios
(sections 4.2-4.4, Fig. 8-19) and the moving-obstacle video. Every claim the seed makes with a
number is set beside the number we measure, with a verdict and the cause of any difference,
under two readings of the seed side by side: ``text`` (the seed as written) and ``figures``
(the reading that reproduces its figures, found by :mod:`neuroedge.studies.readings`); a claim
that differs under both has its cause in one of three classes (:data:`CLASSES`).
"""

from __future__ import annotations

import os
import time
from concurrent.futures import Future
from pathlib import Path

import numpy as np

from neuroedge.config.readings import reading_overrides
from neuroedge.config.scenario import load_scenario
from neuroedge.errors import NeuroedgeError
from neuroedge.io import vector_figures, write_json
from neuroedge.report import write_run
from neuroedge.sim import run
from neuroedge.sim.assembly import assemble
from neuroedge.sim.runner import free_scenario
from neuroedge.studies.frontpage import build_sections

#: the reproduction runs the seed's own periodic check (the package's default is "predictive",
#: see neuroedge.link.schedule.CHECKS)
SEED_CHECK = {"link.check": "seed"}
# run plans: (label, scenario, overrides)
WORKBENCH_N_FIG34 = (5, 15, 30)
WORKBENCH_N_FIG6 = (10, 50)
RENDEZVOUS = ("rendezvous", "rendezvous-static", "rendezvous-moving")
SEED_SPIKES = {"rendezvous": 3434, "rendezvous-static": 4382, "rendezvous-moving": 4704}
SEED_FRACTION = {"rendezvous": 0.19, "rendezvous-static": 0.24, "rendezvous-moving": 0.26}
# the seed's printed energies (Fig. 11c, 15c, 19c); Fig. 15c's 8.1e4 pJ contradicts its own
# 4,382 spikes x 23.6 pJ = 1.03e5 pJ (the report says so)
SEED_ENERGY = {"rendezvous": 8.1e4, "rendezvous-static": 8.1e4, "rendezvous-moving": 11.1e4}
SEED_CONVERGENCE = {"rendezvous": ("around 2 s", 2.0, ("abs", 0.5)),
                    "rendezvous-static": ("2.2 s (u1), 2.5 s (u2, u3)", (2.2, 2.5, 2.5),
                                          ("abs", 0.5)),
                    "rendezvous-moving": ("under 2 s", 2.0, ("max", 2.0))}
K_C_SEED = (0.2361, 1.2133)
SEED_WINDOW = {"rendezvous-static": (22.5, 62.0), "rendezvous-moving": (19.0, 72.0)}
SEED_INCREASE = {"rendezvous-static": 0.272, "rendezvous-moving": 0.37}


def convergence_time(ds, horizon: float = 5.0, frac: float = 0.1, window: float = 0.2):
    """Seed Fig. 10/14/18 d-f: the time after which the error has converged, per input.

    The first t such that, over the rest of the first ``horizon`` s, the moving rms of
    ``e_j`` over ``window`` s stays below ``frac`` times ``|u_j(0)|``.

    Parameters
    ----------
    ds : xarray.Dataset
        A run (:func:`neuroedge.sim.result.to_dataset`) with ``u`` and ``u_hat`` of shape
        (time, input).
    horizon : float
        Length (s) of the start of the run that is looked at.
    frac : float
        Tolerance as a fraction of ``|u_j(0)|`` (of ``max |u_j|`` when ``u_j(0) = 0``).
    window : float
        Length (s) of the moving rms window.

    Returns
    -------
    list of float
        One time (s) per input; 0.0 when the error is within tolerance from the start.
    """
    t = ds.time.values
    sel = t <= horizon
    e = (ds.u.values - ds.u_hat.values)[sel]
    dt = float(t[1] - t[0])
    w = max(int(round(window / dt)), 1)
    out = []
    for j in range(e.shape[1]):
        tol = frac * abs(float(ds.u.values[0, j])) or frac * float(np.abs(ds.u.values[:, j]).max())
        ms = np.convolve(e[:, j] ** 2, np.ones(w) / w, mode="same") ** 0.5
        bad = np.flatnonzero(ms > tol)
        out.append(float(t[sel][bad[-1]] + dt) if bad.size else 0.0)
    return out


#: a claim's tolerance: ("rel", f) |ours - seed| <= f |seed|; ("abs", d) |ours - seed| <= d;
#: ("max", v) ours <= v; ("min", v) ours >= v; ("range", lo, hi) lo <= ours <= hi. A sequence
#: of values is judged element by element (every element within).
Tolerance = tuple


def tolerance_text(tol: Tolerance) -> str:
    """The tolerance as the report shows it (``"±10 %"``, ``"±0.5"``, ``"<= 2"``).

    Parameters
    ----------
    tol : tuple
        A claim's tolerance (:data:`Tolerance`): ``("rel", f)``, ``("abs", d)``,
        ``("max", v)``, ``("min", v)`` or ``("range", lo, hi)``.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        An unknown kind of tolerance.
    """
    kind = tol[0]
    if kind == "rel":
        return f"±{100 * tol[1]:g} %"
    if kind == "abs":
        return f"±{tol[1]:g}"
    if kind == "max":
        return f"<= {tol[1]:g}"
    if kind == "min":
        return f">= {tol[1]:g}"
    if kind == "range":
        return f"in [{tol[1]:g}, {tol[2]:g}]"
    raise ValueError(f"unknown tolerance {tol!r}")


def within(measured, seed_value, tol: Tolerance) -> bool | None:
    """Whether ``measured`` is within ``tol`` of ``seed_value`` (None: nothing measured).

    Parameters
    ----------
    measured : float or sequence of float
    seed_value : float or sequence of float
        Ignored by ``max``, ``min`` and ``range`` tolerances.
    tol : tuple
        See :data:`Tolerance`.

    Returns
    -------
    bool or None
    """
    m = np.atleast_1d(np.asarray(measured if measured is not None else np.nan, dtype=float))
    if m.size == 0 or not np.all(np.isfinite(m)):
        return None
    kind = tol[0]
    if kind in ("rel", "abs"):
        sv = np.broadcast_to(np.asarray(seed_value, dtype=float), m.shape)
        bound = tol[1] * np.abs(sv) if kind == "rel" else tol[1]
        return bool(np.all(np.abs(m - sv) <= bound + 1e-12 * np.abs(sv)))
    if kind == "max":
        return bool(np.all(m <= tol[1]))
    if kind == "min":
        return bool(np.all(m >= tol[1]))
    if kind == "range":
        return bool(np.all((m >= tol[1]) & (m <= tol[2])))
    raise ValueError(f"unknown tolerance {tol!r}")


def claim(claim: str, seed_value, measured, tol: Tolerance, cause: str, **extra) -> dict:
    """One row of the claims table: the verdict comes from the tolerance alone.

    Parameters
    ----------
    claim : str
        What the seed says, in a few words.
    seed_value : float, str or sequence
        The seed's printed number(s).
    measured : float or sequence of float
        Ours.
    tol : tuple
        Its tolerance (:data:`Tolerance`), shown in the table.
    cause : str
        How we measured it, and the cause of any difference.
    **extra
        Context columns (duty cycle, both errors, the same run with eta = 0).

    Returns
    -------
    dict
    """
    ok = within(measured, seed_value, tol)
    verdict = ("not reproducible as stated" if ok is None
               else "reproduced" if ok else "differs")
    if isinstance(measured, tuple | list | np.ndarray):
        measured = [float(v) for v in measured]
    elif isinstance(measured, np.generic):
        measured = measured.item()
    return {"claim": claim, "seed_value": seed_value, "measured_value": measured,
            "tolerance": tolerance_text(tol), "verdict": verdict, "cause": cause, **extra}


def _context(s: dict, s_eta0: dict | None) -> dict:
    """What every row also shows: the link duty cycle, both errors, the run with eta = 0
    (when it was run)."""
    out = {"link_duty_cycle": s["link_duty_cycle"],
           "normalized_control_error": s["normalized_control_error"],
           "normalized_control_error_applied": s["normalized_control_error_applied"]}
    if s_eta0 is not None:
        out.update({"normalized_control_error_eta0": s_eta0["normalized_control_error"],
                    "spikes_eta0": s_eta0["spikes"], "energy_pJ_eta0": s_eta0["energy_pJ"]})
    return out


def first_time_within(t: np.ndarray, y: np.ndarray, frac: float = 0.05) -> float:
    """The first time after which ``y`` (time x k) stays within ``frac`` of its final value
    (relative to the largest final entry): when the slow weights have converged (Fig. 6).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times (s).
    y : ndarray, shape (n,) or (n, k)
        The series (e.g. the first row of Omega_s over time).
    frac : float
        Tolerance as a fraction of the largest ``|y[-1]|`` (of the largest ``|y|`` when the
        final values are all zero).

    Returns
    -------
    float
        The time (s); ``t[0]`` when ``y`` is within tolerance throughout, nan when it leaves
        the tolerance at the last sample.
    """
    y = np.asarray(y, dtype=float).reshape(len(t), -1)
    ref = y[-1]
    scale = float(np.abs(ref).max()) or float(np.abs(y).max()) or 1.0
    bad = np.flatnonzero(np.abs(y - ref).max(axis=1) > frac * scale)
    return float(t[bad[-1] + 1]) if bad.size and bad[-1] + 1 < len(t) else (
        float(t[0]) if not bad.size else float("nan"))


def fluctuation_domain(ds, t0: float, t1: float) -> float:
    """Peak-to-peak of ``e = u - u_hat`` (first input) over ``[t0, t1)`` (Fig. 4's insets).

    Parameters
    ----------
    ds : xarray.Dataset
        A run with ``u`` and ``u_hat`` (time, input).
    t0, t1 : float
        The window (s), ``t0`` included, ``t1`` not.

    Returns
    -------
    float
        ``max e - min e`` in the units of u; nan when the window holds no step.
    """
    t = ds.time.values
    sel = (t >= t0) & (t < t1)
    e = (ds.u.values[:, 0] - ds.u_hat.values[:, 0])[sel]
    return float(np.ptp(e)) if e.size else float("nan")


def turning_point(ds) -> float:
    """The time at which u (first input) turns from rising to declining (or back): the seed's
    "most nonlinear region" of Fig. 4, the first extremum after the first step.

    Parameters
    ----------
    ds : xarray.Dataset
        A run with ``u`` (time, input).

    Returns
    -------
    float
        The time (s) of the first sign change of ``du/dt``; nan when u is monotonic.
    """
    u = ds.u.values[:, 0]
    du = np.diff(u)
    flips = np.flatnonzero(np.sign(du[1:]) != np.sign(du[:-1]))
    return float(ds.time.values[flips[0] + 1]) if flips.size else float("nan")


def window_values(ds, a: float, b: float, var: str):
    """``ds[var]`` over ``[a, b)`` in s.

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    a, b : float
        The window (s), ``a`` included, ``b`` not.
    var : str
        A variable of ``ds`` with ``time`` as its first dimension (e.g.
        ``energy_per_step_pJ``).

    Returns
    -------
    ndarray
        Its values at the steps in the window (time first).
    """
    t = ds.time.values
    return ds[var].values[(t >= a) & (t < b)]


def time_settled(t: np.ndarray, y: np.ndarray, frac: float) -> float:
    """First time after which ``|y|`` (any column) stays below ``frac`` times its maximum.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times (s).
    y : ndarray, shape (n,) or (n, k)
        The series (e.g. u of a run).
    frac : float
        Threshold as a fraction of ``max |y|`` over all columns and times.

    Returns
    -------
    float
        The time (s); ``t[-1]`` when the last sample is still above, ``t[0]`` when no sample
        is.
    """
    a = np.abs(np.asarray(y, dtype=float)).reshape(len(t), -1)
    bad = np.flatnonzero(a.max(axis=1) > frac * a.max())
    return float(t[min(bad[-1] + 1, len(t) - 1)]) if bad.size else float(t[0])


#: the rendezvous runs behind the claims, per scenario: the seed schedule (written with its
#: figures), the same with eta = 0 (the context columns; not written) and the teacher at every
#: step (its spike count; written without figures)
RENDEZVOUS_PLANS = {"seed": {}, "seed-eta0": {"network.eta": 0.0},
                    "always": {"link.schedule": "always"}}


def _same_run(a, b) -> bool:
    """Whether two scenarios differ only in their name and description."""
    def strip(raw):
        return {k: v for k, v in raw.items() if k not in ("name", "description")}

    return strip(a.raw) == strip(b.raw)


def _plan_overrides(name: str, label: str) -> dict:
    """The overrides of a rendezvous plan: a label of :data:`RENDEZVOUS_PLANS` (the text
    reading) or ``"figures"`` (the figures reading, its own schedule), with the seed's check."""
    if label == "figures":
        return {**reading_overrides("figures", load_scenario(name)), **SEED_CHECK}
    return {**SEED_CHECK, **RENDEZVOUS_PLANS[label]}


def _rendezvous_job(name: str, label: str, out: Path, free_summary: dict | None,
                    cloud_reference=None):
    """One run of :data:`RENDEZVOUS_PLANS` (or ``"figures"``): ``(summary, dataset or None,
    cloud reference or None)``, written to ``out / name / label`` (eta = 0: not written; it
    hands on its cloud reference, which the other plans of its scenario have the same)."""
    r = run(name, overrides=_plan_overrides(name, label), compare_free=label != "seed-eta0",
            free_summary=free_summary, cloud_reference=cloud_reference)
    if label == "seed":
        write_run(r, out / name / label)
    elif label == "figures":  # the report shows its control window only: PNGs suffice
        with vector_figures(False):
            write_run(r, out / name / label)
    elif label == "always":
        r.write(out / name / label)
    return (r.summary, (r.dataset if label in ("seed", "figures") else None),
            r.cloud_reference if label == "seed-eta0" else None)


class _InProcess:
    """An executor that runs each call when it is submitted (``jobs = 1``)."""

    def submit(self, fn, *args) -> Future:
        """Run ``fn(*args)`` now; its result (or exception) in a done future."""
        fut = Future()
        try:
            fut.set_result(fn(*args))
        except Exception as exc:  # noqa: BLE001 - raised again by fut.result()
            fut.set_exception(exc)
        return fut

    def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
        """Nothing to stop."""


def _executor(jobs: int):
    """``jobs`` worker processes (:func:`~neuroedge.studies.sweep.backends.process_pool`:
    forked where this process can fork and runs no other thread, so they start with
    everything imported and every compiled kernel loaded, a fresh interpreter spending about
    2.5 s of CPU on that per worker, and compute exactly as this process would; else fresh
    interpreters), or :class:`_InProcess` for ``jobs = 1``.
    """
    if jobs == 1:
        return _InProcess()
    from neuroedge.studies.sweep.backends import process_pool

    return process_pool(jobs)


class RendezvousRuns:
    """The rendezvous runs of the claims (:data:`RENDEZVOUS_PLANS`), submitted to ``pool``.

    Each distinct run is computed once: the obstacle-free twin that an obstacle run compares
    its energy with (``energy_increase_vs_free``) is the ``rendezvous`` run of the same plan
    when the two scenarios are the same run (checked), so its summary is passed in, not run
    again. The cloud's reference of an obstacle scenario (its OSQP closed loop, the slow part)
    is computed once, by its eta = 0 run, and handed to its other two plans (used when their
    cloud is the same, which :class:`~neuroedge.link.cloud.CloudService` checks). The twins
    and the eta = 0 runs are submitted first (:meth:`__init__`), the other obstacle runs by
    :meth:`submit_obstacle_runs` once those are done.

    Parameters
    ----------
    out : Path
        The report's folder.
    pool : executor
        From :func:`_executor`.
    figures : bool
        Also run each scenario under the figures reading (its own schedule, label
        ``"figures"``; the cloud's reference is the text reading's, the cloud being the same).
    """

    def __init__(self, out: Path, pool, figures: bool = False):
        self.out, self.pool = Path(out), pool
        self.free_name, self.obstacle_names = RENDEZVOUS[0], RENDEZVOUS[1:]
        self.labels = ("seed", "always") + (("figures",) if figures else ())
        # what the moving obstacle's runs need first (its video is the last job)
        moving, static = self.obstacle_names[::-1]
        first = [(moving, "seed-eta0"), (self.free_name, "seed"), (self.free_name, "always"),
                 (static, "seed-eta0"), (self.free_name, "seed-eta0")]
        if figures:
            first.insert(3, (self.free_name, "figures"))
        self.futures = {key: pool.submit(_rendezvous_job, *key, self.out, None)
                        for key in first}

    def submit_obstacle_runs(self, wait: bool = True) -> None:
        """Submit the obstacle runs with their twins' summaries and their eta = 0 run's cloud
        reference.

        Parameters
        ----------
        wait : bool
            Wait for those runs; False: submit only the runs whose twin and eta = 0 run are
            done (call again later for the others), so the caller can go on meanwhile.

        Returns
        -------
        None
        """
        for n in reversed(self.obstacle_names):  # the moving obstacle first: it is animated
            for label in self.labels:
                if (n, label) in self.futures:
                    continue
                twin = _same_run(
                    free_scenario(load_scenario(n).with_overrides(_plan_overrides(n, label))),
                    load_scenario(self.free_name).with_overrides(
                        _plan_overrides(self.free_name, label)))
                needs = [self.futures[(n, "seed-eta0")]] + (
                    [self.futures[(self.free_name, label)]] if twin else [])
                if not wait and not all(f.done() for f in needs):
                    continue
                free = self.futures[(self.free_name, label)].result()[0] if twin else None
                ref = self.futures[(n, "seed-eta0")].result()[2]
                self.futures[(n, label)] = self.pool.submit(_rendezvous_job, n, label,
                                                            self.out, free, ref)

    def results(self) -> dict:
        """Wait for every run.

        Returns
        -------
        dict
            ``rv[name][schedule] = (summary, summary_eta0, dataset)`` for ``schedule =
            "seed"``, ``(summary, None, None)`` for ``"always"``; with ``figures``,
            ``rv_figures[name]["seed"] = (summary, None, dataset)`` under ``"figures"``:
            ``{"text": rv, "figures": rv_figures or None}``.
        """
        done = {key: f.result() for key, f in self.futures.items()}
        rv = {n: {"seed": (done[(n, "seed")][0], done[(n, "seed-eta0")][0],
                           done[(n, "seed")][1]),
                  "always": (done[(n, "always")][0], None, None)} for n in RENDEZVOUS}
        fig = ({n: {"seed": (done[(n, "figures")][0], None, done[(n, "figures")][1]),
                    "always": None} for n in RENDEZVOUS} if "figures" in self.labels else None)
        return {"text": rv, "figures": fig}


def _animation_job(run_dir: Path, frames: int) -> Path:
    """The moving-obstacle video (a worker's job)."""
    from neuroedge.report.animation import animate

    return animate(run_dir, frames=frames)


def reproduce(out: Path, quick: bool = False, jobs: int = 2, progress=print) -> dict:
    """Run everything under the text and the figures reading (:mod:`neuroedge.config.readings`)
    and write ``out/report.md``, ``out/report.html``, ``out/claims.json`` (each claim under
    both readings side by side).

    With ``jobs > 1`` the rendezvous runs and the video go to ``jobs`` worker processes while
    this process runs the workbench, the N-sweeps and the capability sections.

    Parameters
    ----------
    out : Path
        Output folder (created); the runs, sweeps and figures go into subfolders.
    quick : bool
        A smaller N-sweep (7 sizes x 5 seeds instead of 20 x 10; the text reading's context
        sweeps, teacher always and eta = 0, with 3 seeds) and a 40-frame video instead of 150
        frames. Every claim about N is the median over the seeds, under both readings.
    jobs : int
        Worker processes for the rendezvous runs and the video (1: everything in this
        process; -1: one per CPU).
    progress : callable
        ``progress(line)`` is called with one line of text per stage.

    Returns
    -------
    dict
        ``claims`` (the rows of the claims table, as in ``claims.json``), ``figures``
        (caption -> PNG or GIF path) and ``meta`` (``quick``, ``jobs``, the sweep's grid and
        seeds, ``timings_s`` per stage in s; the rendezvous stage runs beside the others).
    """
    if jobs == -1:
        jobs = os.cpu_count() or 1
    if not isinstance(jobs, int) or jobs < 1:
        raise NeuroedgeError(f"jobs must be an integer >= 1 (or -1: one per CPU), got {jobs!r}")
    pool = _executor(jobs)
    try:
        res = _reproduce(Path(out), quick, jobs, progress, pool)
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown()
    return res


def _stop(pool) -> None:
    """An interrupt or an error: cancel what has not started and end the workers now (they
    ignore SIGINT, so that this process alone answers a terminal's Ctrl-C)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())  # ProcessPoolExecutor's
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()


#: the quick N-sweep's sizes, and the seeds of every claim about N (the quick run's too)
QUICK_GRID = (5, 10, 15, 20, 30, 40, 50)
WB_SEEDS = 5
#: the workbench sweeps of the text reading: its own schedule, the teacher always, eta = 0
WB_PLANS = {"seed": {}, "always": {"link.schedule": "always"},
            "seed-eta0": {"network.eta": 0.0}}
#: the workbench sizes run in full (Fig. 3, 4: 5, 15, 30; Fig. 6: 10, 50)
WB_FULL_N = (5, 10, 15, 30, 50)


def workbench_runs(reading="text", *, grid=QUICK_GRID, seeds: int = WB_SEEDS,
                   out: Path | None = None, sweep_jobs: int = 1, plans=("seed",),
                   between=None, context_seeds: int | None = None) -> dict:
    """The workbench runs behind the 16 workbench claims, under one reading.

    Parameters
    ----------
    reading : str or dict
        See :mod:`neuroedge.config.readings`.
    grid : sequence of int
        The N-sweep's sizes.
    seeds : int
        Seeds of every claim about N (the full runs at N = 5, 10, 15, 30, 50 and the sweep).
    out : Path, optional
        Where to write the N = 30 runs (with figures) and the sweeps; None: nothing written.
    sweep_jobs : int
        Workers of the sweeps.
    plans : sequence of str
        Keys of :data:`WB_PLANS` to sweep (``seed``: the reading's own schedule).
    between : callable, optional
        Called after each sweep (the caller's chance to submit more work).
    context_seeds : int, optional
        Seeds of the sweeps other than ``seed`` (they give the context of the claims, not
        their verdicts); None: ``seeds``.

    Returns
    -------
    dict
        ``runs`` (``N -> [dataset per seed]``), ``wr`` (``seed``/``always`` -> (summary,
        summary with eta = 0), N = 30, seed 0; ``always`` only when swept), ``sweeps``
        (plan -> xarray dataset), ``reading``.
    """
    from neuroedge.studies.sweep import sweep

    base = {**reading_overrides(reading, load_scenario("linear")), **SEED_CHECK}
    runs = {N: [run("linear", overrides={**base, "network.N": N, "network.seed": k}).dataset
                for k in range(seeds)] for N in WB_FULL_N}
    wr = {}
    for label in ("seed", "always"):
        if label not in plans:
            continue
        ov = {**base, "network.N": 30, **WB_PLANS[label]}
        r = run("linear", overrides=ov)
        r0 = run("linear", overrides={**ov, "network.eta": 0.0})
        if out is not None:  # the report shows the raster of the run on its own schedule
            with vector_figures(label == "seed"):
                write_run(r, Path(out) / f"N30-{label}")
        wr[label] = (r.summary, r0.summary)
    sweeps = {}
    for label in plans:
        d = None if out is None else Path(out) / f"sweep-{label}"
        k = seeds if label == "seed" or context_seeds is None else context_seeds
        sweeps[label] = sweep("linear", list(grid), k, overrides={**base, **WB_PLANS[label]},
                              jobs=sweep_jobs, out=d)
        if between is not None:
            between()
    return {"runs": runs, "wr": wr, "sweeps": sweeps, "reading": reading}


def _workbench_figures(wb: dict, d: Path, reading: str) -> dict:
    """The workbench's figures of one reading (caption -> path), seed 0, drawn into ``d``."""
    from neuroedge.report import paper_figures as pf
    from neuroedge.report import sweep_figures as sf

    d.mkdir(parents=True, exist_ok=True)
    r0 = {N: v[0] for N, v in wb["runs"].items()}
    sw = wb["sweeps"]["seed"]
    sched = wb["wr"]["seed"][0]["link_schedule"]
    tag = f"{reading} reading, schedule {sched}"
    figs = {
        f"Fig. 3 (workbench states, N = 5, 15, 30, seed 0, {tag}): below each state, its "
        "deviation from the cloud per N": pf.fig3_states_over_N(
            {N: r0[N] for N in WORKBENCH_N_FIG34}, d / "fig3_states_N.png"),
        f"Fig. 4 (workbench control, N = 5, 15, 30, seed 0, {tag}): the lower panel shows "
        "u - u_hat per N": pf.fig4_control_over_N(
            {N: r0[N] for N in WORKBENCH_N_FIG34}, d / "fig4_control_N.png"),
        f"Fig. 6 (slow weights, N = 10 and 50, seed 0, {tag})": pf.fig6_weights_over_N(
            {N: r0[N] for N in WORKBENCH_N_FIG6}, d / "fig6_weights_N.png"),
        f"Fig. 5a (workbench raster and energy, N = 30, {tag})":
            d / "N30-seed" / "fig5a_raster_energy.png",
        f"Fig. 5b (normalized error and MSE against N, {tag}; the seed's -96 % drawn)":
            pf.fig5b_with_seed(sw, d / "fig5b_error_vs_N.png", title=tag),
        f"Fig. 5b (normalized error and MSE against N, {tag}, with the region boundary)":
            sf.fig_error_vs_N(sw, d / "fig5b_error_mse_vs_N.png"),
        f"Fig. 5c (energy against N, {tag})": sf.fig_energy_vs_N(
            sw, d / "fig5c_energy_vs_N.png"),
    }
    return figs


def _reproduce(out: Path, quick: bool, jobs: int, progress, pool) -> dict:
    """:func:`reproduce` with its executor."""
    from neuroedge.report.report import write_report

    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    timings = {}
    figures = {}

    def step(name):
        progress(f"[{time.perf_counter() - t_all:6.1f} s] {name}")

    # -- rendezvous, in the workers (the longest part) --------------------------------------------
    where = f"in {jobs} worker processes" if jobs > 1 else "here"
    # (the first run compiles the kernel, if no cache exists, before the workers load it)
    run("linear", overrides={"simulation.duration": 0.02})
    step("rendezvous: 3 scenarios x (seed schedule, eta = 0, always) and the figures reading, "
         f"{where}")
    rendezvous = RendezvousRuns(out, pool, figures=True)

    # -- workbench and its N-sweeps, both readings, here --------------------------------------
    grid = list(QUICK_GRID) if quick else list(range(5, 101, 5))
    n_seeds = WB_SEEDS if quick else 10
    # the workers are busy with the rendezvous: the sweeps' short runs go in this process
    sweep_jobs = 1 if jobs > 1 else jobs
    t0 = time.perf_counter()
    wbs = {}
    for reading in ("text", "figures"):
        step(f"workbench, {reading} reading: N = 5, 10, 15, 30, 50 runs and N-sweeps "
             f"({len(grid)} sizes x {n_seeds} seeds), here")
        d = out / "workbench" if reading == "text" else out / "figures" / "workbench"
        wbs[reading] = workbench_runs(
            reading, grid=grid, seeds=n_seeds, out=d, sweep_jobs=sweep_jobs,
            plans=WB_PLANS if reading == "text" else ("seed",),
            between=lambda: rendezvous.submit_obstacle_runs(wait=False),
            context_seeds=3 if quick else None)
        figures.update(_workbench_figures(wbs[reading], d, reading))
    timings["workbench"] = time.perf_counter() - t0

    # -- the video, in a worker once its run is written -------------------------------------------
    rendezvous.submit_obstacle_runs()
    rendezvous.futures[("rendezvous-moving", "seed")].result()
    step(f"animation of the moving-obstacle run, {where}")
    t_gif = time.perf_counter()
    gif = pool.submit(_animation_job, out / "rendezvous-moving" / "seed", 40 if quick else 150)

    # -- capability sections (beyond the seed) ----------------------------------------------------
    step("capability sections")
    t0 = time.perf_counter()
    sections = build_sections(out / "sections", quick=quick, progress=progress)
    timings["sections"] = time.perf_counter() - t0

    rv = rendezvous.results()
    timings["rendezvous"] = time.perf_counter() - t_all  # submitted first, in the workers
    for name in RENDEZVOUS:
        figures[f"{name}: 3D trajectory"] = out / name / "seed" / "fig_trajectory3d.png"
        figures[f"{name}: control inputs and error convergence"] = (
            out / name / "seed" / "fig_control_window.png")
        figures[f"{name}: states"] = out / name / "seed" / "fig3_states.png"
        figures[f"{name}: spikes and energy"] = out / name / "seed" / "fig5a_raster_energy.png"
    figures["Video: moving-obstacle rendezvous"] = gif.result()
    timings["animation"] = time.perf_counter() - t_gif

    # -- claims ---------------------------------------------------------------------------------
    for name in RENDEZVOUS:
        figures[f"{name}: control inputs and error convergence, figures reading"] = (
            out / name / "figures" / "fig_control_window.png")
    step("claims table and report")
    K_c = assemble(load_scenario("linear")).policy.K
    claims = side_by_side(build_claims(wbs["text"], rv["text"], K_c=K_c),
                          build_claims(wbs["figures"], rv["figures"], K_c=K_c))
    timings["total"] = time.perf_counter() - t_all
    from neuroedge.studies.speed import provenance

    meta = {"quick": quick, "jobs": jobs, "sweep_grid": grid, "sweep_seeds": n_seeds,
            "readings": {r: reading_overrides(r, load_scenario("linear"))
                         for r in ("text", "figures")},
            "provenance": provenance(),
            "timings_s": timings}
    write_json(out / "claims.json", claims)
    write_report(out, claims, figures, meta, sections)
    step(f"done: {out / 'report.html'}")
    return {"claims": claims, "figures": figures, "meta": meta}


def _spread(values) -> dict | None:
    """Median, range and count of a claim's per-seed values (None: fewer than two)."""
    v = np.asarray([x for x in np.ravel(values) if np.isfinite(x)], dtype=float)
    if v.size < 2:
        return None
    return {"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max()),
            "n_seeds": int(v.size)}


def _per_seed(fn, *runs_by_N) -> list:
    """``fn(ds_a, ds_b, ...)`` for each seed (the datasets of the same seed at each N)."""
    return [fn(*dss) for dss in zip(*runs_by_N, strict=True)]


def _weight_changes(ds) -> np.ndarray:
    """Steps at which the first row of Omega_s changed (an update of eq. 10 took place)."""
    w = ds.omega_s_row0.values
    prev = np.vstack([np.zeros((1, w.shape[1])), w[:-1]])
    return np.abs(w - prev).max(axis=1) > 0


def workbench_claims(wb: dict, K_c=None, metric: str = "normalized_control_error") -> list:
    """The seed's 16 workbench claims (section 4.1, Table 1, Fig. 3-6), each with its
    tolerance; every claim about N as the median over the seeds of ``wb``, with its range.

    Parameters
    ----------
    wb : dict
        From :func:`workbench_runs`: ``wr`` (N = 30 summaries), ``sweeps`` (``seed``, and
        optionally ``always`` and ``seed-eta0``), ``runs`` (``N -> [dataset per seed]`` for
        N = 5, 10, 15, 30, 50).
    K_c : array, optional
        The workbench's LQR gain as the cloud computed it.
    metric : str
        What the seed's "normalized tracking error" of Fig. 5b measures: a summary key of
        the sweep (``normalized_control_error``: end of step; ``..._applied``: the u the plant
        held; ``control_mse``; ``state_deviation_rel``).

    Returns
    -------
    list of dict
    """
    from neuroedge.report.sweep_figures import reduction, region_boundary

    sweeps, runs = wb["sweeps"], wb["runs"]
    sw = sweeps["seed"]
    swa, sw0 = sweeps.get("always"), sweeps.get("seed-eta0")
    C = []
    s, s0 = wr_seed = wb["wr"]["seed"]
    a_pair = wb["wr"].get("always")
    ctx = _context(*wr_seed)
    name = metric.replace("_", " ")

    def med(d, key, n):
        return float(d[key].sel(N=n).median())

    def seeds_at(key, n):
        return sw[key].sel(N=n).values

    if K_c is not None:
        k = np.ravel(K_c)
        C.append(claim(
            "workbench K_c (Table 1)", list(K_C_SEED), [float(v) for v in k], ("abs", 5e-5),
            "The cloud's continuous LQR of eq. (11) with Q = I2, R = 1 (SciPy's CARE), to the "
            "seed's printed 4 decimals. Table 1's Q = 1e-6 I6, R = I3 cannot belong to a "
            "2-state, 1-input plant (copied from Table 2); Q = I2, R = 1 gives the printed K_c.",
            **ctx))
    n30 = 30 if 30 in sw.N.values else int(sw.N.values[np.argmin(abs(sw.N.values - 30))])
    always_spikes = f"; with the teacher at every step: {a_pair[0]['spikes']} spikes" if (
        a_pair) else ""
    C.append(claim(
        "workbench N = 30: spikes", 1444, s["spikes"], ("rel", 0.10),
        "Seed 0. Spike count depends on the decoder draw and on the spike convention "
        f"(what a spike adds to r){always_spikes}.", spread=_spread(seeds_at("spikes", n30)),
        **ctx))
    C.append(claim(
        "workbench N = 30: spikes as % of N x steps", 4.81, 100 * s["spike_fraction"],
        ("rel", 0.10),
        "Same count over 30 x 1,000 potential spikes; per 1 ms sub-step the fraction is "
        f"{100 * s['spike_fraction_substeps']:.3f} %.",
        spread=_spread(100 * seeds_at("spike_fraction", n30)), **ctx))
    C.append(claim(
        "workbench N = 30: energy (pJ, 23.6 pJ/spike)", 3.4078e4, s["energy_pJ"],
        ("rel", 0.10),
        f"23.6 pJ x spikes. Loihi op level (synaptic ops and updates, neuron updates): "
        f"{s['energy_loihi_ops_pJ']:.3g} pJ; conventional fp32: "
        f"{s['energy_conventional_pJ']:.3g} pJ; link radio at "
        f"{s['radio_J_per_bit'] * 1e9:.0f} nJ/bit: {s['energy_radio_pJ']:.3g} pJ.",
        spread=_spread(seeds_at("energy_pJ", n30)), **ctx))
    always_err = ""
    if a_pair:
        a, a0 = a_pair
        always_err = (
            f" With the teacher at every step the error is {a['normalized_control_error']:.4f}"
            f" (causal {a['normalized_control_error_applied']:.4f}; "
            f"{a0['normalized_control_error']:.4f} with eta = 0: the error feedback, not the "
            "plasticity, tracks u).")
    C.append(claim(
        "workbench N = 30: the SNN reproduces u (Fig. 4), seed schedule",
        "small (Fig. 4): below 0.15", s["normalized_control_error"], ("max", 0.15),
        f"The edge needs the cloud at {100 * s['link_duty_cycle']:.0f} % of the steps and the "
        f"plant deviates up to {s['state_deviation_max']:.2f} from the cloud's path (causal "
        f"error of the u the plant held: {s['normalized_control_error_applied']:.3f})."
        + always_err, spread=_spread(seeds_at("normalized_control_error", n30)), **ctx))
    # Fig. 3 and 4: N = 5, 15, 30, per seed
    if all(N in runs for N in (5, 15, 30)):
        r5, r30 = runs[5], runs[30]

        def dev(ds):
            return np.abs(ds.x.values - ds.x_ref.values).max(axis=0)

        ratios = np.array(_per_seed(lambda a, b: dev(a) / np.maximum(dev(b), 1e-300), r5, r30))
        med_ratio = np.median(ratios, axis=0)
        C.append(claim(
            "Fig. 3: deviation from the cloud's states 5 x larger at N = 5 than at N = 30 "
            "(x1 and x2)", 5.0, list(med_ratio), ("range", 2.5, 7.5),
            "Ratio of the largest |x - x_ref| over the run, per state, N = 5 over N = 30, "
            f"median over {len(ratios)} seeds (x1 range {ratios[:, 0].min():.2f}-"
            f"{ratios[:, 0].max():.2f}, x2 {ratios[:, 1].min():.2f}-{ratios[:, 1].max():.2f}). "
            "The seed's inset's region is not given; the whole run is used.",
            spread=_spread(ratios[:, 0]), **ctx))
        tp = turning_point(r30[0])
        w = (tp - 0.5, tp + 0.5)
        f = {N: np.array([fluctuation_domain(d, *w) for d in runs[N]]) for N in (5, 15, 30)}
        q15 = f[5] / np.where(f[15] > 0, f[15], np.nan)
        q30 = f[5] / np.where(f[30] > 0, f[30], np.nan)
        note = (f"Peak-to-peak of u - u_hat within 0.5 s of u's turning point ({tp:.2f} s), "
                f"median over seeds: N = 5 {np.median(f[5]):.3g}, N = 15 "
                f"{np.median(f[15]):.3g}, N = 30 {np.median(f[30]):.3g}. The seed's two "
                "ratios contradict its claim that accuracy grows with N: they make N = 15 "
                "fluctuate 3.5 x less than N = 30.")
        C.append(claim("Fig. 4: fluctuation domain at N = 5 is 10.5 x that at N = 15", 10.5,
                       float(np.nanmedian(q15)), ("rel", 0.5), note, spread=_spread(q15),
                       **ctx))
        C.append(claim("Fig. 4: fluctuation domain at N = 5 is ~3 x that at N = 30", 3.0,
                       float(np.nanmedian(q30)), ("rel", 0.5), note, spread=_spread(q30),
                       **ctx))
        el = np.array([fluctuation_domain(d, 0.5, 4.0) / max(fluctuation_domain(d, 8.0, 10.0),
                                                             1e-300) for d in r5])
        C.append(claim(
            "Fig. 4: N = 5 fluctuates more in 0.5-4 s than after 8 s", "larger (ratio > 1)",
            float(np.median(el)), ("min", 1.0),
            "Peak-to-peak of u - u_hat at N = 5 in 0.5-4 s over that in 8-10 s, median over "
            "seeds.", spread=_spread(el), **ctx))
    # Fig. 6: slow weights, N = 10 and 50, per seed
    if 10 in runs and 50 in runs:
        t = runs[10][0].time.values
        c10 = np.array([first_time_within(t, d.omega_s_row0.values) for d in runs[10]])
        c50 = np.array([first_time_within(t, d.omega_s_row0.values) for d in runs[50]])

        def again(d):
            ch = np.flatnonzero(_weight_changes(d) & (t >= 0.5 + 1e-9))
            return float(t[ch[0]]) if ch.size else float("nan")

        re10 = np.array([again(d) for d in runs[10]])
        learn10 = np.mean([_weight_changes(d).mean() for d in runs[10]])
        learn50 = np.mean([_weight_changes(d).mean() for d in runs[50]])
        conv_note = ("First time after which every weight of row 1 of Omega_s stays within 5 % "
                     "(of the largest final weight) of its final value, median over seeds: "
                     f"N = 10 {np.nanmedian(c10):.2f} s, N = 50 {np.nanmedian(c50):.2f} s; "
                     f"fraction of steps with a weight update N = 10 {learn10:.2f}, N = 50 "
                     f"{learn50:.2f}.")
        C.append(claim("Fig. 6: N = 10 weights converge in about 0.5 s", 0.5,
                       float(np.nanmedian(c10)), ("abs", 0.25), conv_note,
                       spread=_spread(c10), **ctx))
        C.append(claim("Fig. 6: N = 50 weights converge in under 0.1 s", 0.1,
                       float(np.nanmedian(c50)), ("max", 0.1), conv_note,
                       spread=_spread(c50), **ctx))
        C.append(claim(
            "Fig. 6: N = 10 weights updated again near t = 1.8 s (a threshold crossing)", 1.8,
            float(np.nanmedian(re10)) if np.isfinite(re10).any() else float("nan"),
            ("abs", 0.3),
            "The first step after the first 50 steps (0.5 s) at which row 1 of Omega_s "
            "changes, N = 10, median over the seeds that have one "
            f"({int(np.isfinite(re10).sum())} of {len(re10)}). A check falls every 50 steps "
            "(0.5 s): the nearest to 1.8 s are 1.5 s and 2.0 s.", spread=_spread(re10), **ctx))
    # N-sweep (Fig. 5b, 5c)
    n_lo = int(sw.N.values.min())
    red = reduction(sw, metric, n_lo, n30)
    per_seed_red = (sw[metric].sel(N=n30) / sw[metric].sel(N=n_lo) - 1).values * 100

    def sweep_ctx(n):
        out = {"link_duty_cycle": med(sw, "link_duty_cycle", n),
               "normalized_control_error": med(sw, "normalized_control_error", n),
               "normalized_control_error_applied": med(
                   sw, "normalized_control_error_applied", n)}
        if sw0 is not None:
            out.update({"normalized_control_error_eta0": med(sw0, "normalized_control_error", n),
                        "spikes_eta0": med(sw0, "spikes", n),
                        "energy_pJ_eta0": med(sw0, "energy_pJ", n)})
        return out

    others = ", ".join(f"{k.replace('_', ' ')} {100 * reduction(sw, k, n_lo, n30):.0f} %"
                       for k in FIG5B_METRICS if k != metric and k in sw)
    more = ""
    if swa is not None:
        more += (" With the teacher every step: "
                 f"{100 * reduction(swa, metric, n_lo, n30):.0f} %.")
    if sw0 is not None:
        more += f" With eta = 0: {100 * reduction(sw0, metric, n_lo, n30):.0f} %."
    C.append(claim(
        "Fig. 5b: normalized tracking error falls 96 % from N = 5 to 30", -96.0, 100 * red,
        ("abs", 5.0),
        f"Change of the median over {sw.sizes['seed']} seeds of the {name} from N = {n_lo} to "
        f"{n30} (per-seed changes {np.nanmin(per_seed_red):.0f} % to "
        f"{np.nanmax(per_seed_red):.0f} %); the same runs measured otherwise: {others}."
        + more, spread=_spread(per_seed_red), **sweep_ctx(n30)))
    nb = region_boundary(sw, metric)
    per_seed_nb = [region_boundary(sw.isel(seed=[i]), metric) for i in range(sw.sizes["seed"])]
    C.append(claim(
        "Fig. 5b: error plateaus beyond N = 30 (region 1 / region 2 boundary)", 30, nb,
        ("abs", 10),
        "Boundary: the smallest N from which every median error is within 10 % of the plateau "
        f"(median over the largest third of N) of the {name}"
        + (f"; teacher always {region_boundary(swa, metric)}" if swa is not None else "")
        + (f", eta = 0 {region_boundary(sw0, metric)}" if sw0 is not None else "") + ".",
        spread=_spread(per_seed_nb), **sweep_ctx(n30)))
    n_hi = 50 if 50 in sw.N.values else int(sw.N.values.max())
    e_ratio = med(sw, "energy_pJ", n30) / med(sw, "energy_pJ", n_hi)
    C.append(claim(
        f"Fig. 5c: energy falls from N = {n_hi} to {n30}", "lower (ratio < 1)", e_ratio,
        ("max", 1.0),
        f"Median energy at N = {n30} over that at N = {n_hi}"
        + (f"; teacher always: {med(swa, 'energy_pJ', n30) / med(swa, 'energy_pJ', n_hi):.3f}"
           if swa is not None else "")
        + ". Spikes follow |u|'s variation over the decoder step, so fewer neurons (each "
        "with the same |D_i| scale) do not need fewer spikes.",
        spread=_spread(sw["energy_pJ"].sel(N=n30).values / sw["energy_pJ"].sel(N=n_hi).values),
        **sweep_ctx(n30)))
    acc = med(sw, metric, n30) / med(sw, metric, n_hi)
    C.append(claim(
        f"Fig. 5b/c: from N = {n_hi} to {n30} the accuracy does not change significantly",
        "error ratio ~1", acc, ("range", 0.9, 1.1),
        f"Median {name} at N = {n30} over that at N = {n_hi}"
        + (f"; teacher always: {med(swa, metric, n30) / med(swa, metric, n_hi):.3f}"
           if swa is not None else "") + ".",
        spread=_spread(sw[metric].sel(N=n30).values / sw[metric].sel(N=n_hi).values),
        **sweep_ctx(n30)))
    return C


#: what the seed's "normalized tracking error" of Fig. 5b may measure (summary keys)
FIG5B_METRICS = ("normalized_control_error", "normalized_control_error_applied",
                 "control_mse", "state_deviation_rel")


def build_claims(wb: dict, rv: dict | None, K_c=None,
                 metric: str = "normalized_control_error") -> list[dict]:
    """One record per quantitative claim of the seed (section 4), each with its tolerance.

    Parameters
    ----------
    wb : dict
        The workbench runs (:func:`workbench_runs`).
    rv : dict or None
        ``rv[name]["seed"] = (summary, summary_eta0 or None, dataset)`` of the three
        rendezvous, and ``rv[name]["always"][0]`` the summary with the teacher at every step
        (or None); None: no rendezvous claims.
    K_c : array, optional
        The workbench's LQR gain as the cloud computed it.
    metric : str
        See :func:`workbench_claims`.

    Returns
    -------
    list of dict
    """
    C = [{**c, "group": "workbench"} for c in workbench_claims(wb, K_c, metric)]
    if rv is not None:
        C += [{**c, "group": "rendezvous"} for c in rendezvous_claims(rv)]
    return C


def rendezvous_claims(rv: dict) -> list[dict]:
    """The claims of the seed's sections 4.2-4.4 (rendezvous, with a static and a moving
    obstacle).

    Parameters
    ----------
    rv : dict
        See :func:`build_claims`.

    Returns
    -------
    list of dict
    """
    C = []
    # rendezvous
    free_s = rv["rendezvous"]["seed"][0]
    windows = {}
    inter_spikes = {}
    for name in RENDEZVOUS:
        s, s0, ds = rv[name]["seed"]
        a = (rv[name].get("always") or (None,))[0]
        ctx = _context(s, s0)
        t = ds.time.values
        C.append(claim(
            f"{name}: spikes", SEED_SPIKES[name], s["spikes"], ("rel", 0.10),
            f"Schedule {s['link_schedule']}, N = 50, 36,000 steps, seed 0"
            + (f"; with the teacher every step {a['spikes']}" if a else "")
            + ". Spike counts follow |u|'s total variation over the decoder step |D_i| dt.",
            **ctx))
        C.append(claim(
            f"{name}: spikes as % of 1.8 M potential", SEED_FRACTION[name],
            100 * s["spike_fraction"], ("rel", 0.10),
            "A spike-capacity ratio (spikes / (N x steps)), not an energy ratio.", **ctx))
        note = ""
        if name == "rendezvous-static":
            note = (" The seed's Fig. 15c text says 8.1e4 pJ (by t = 200 s, then stable), which "
                    "contradicts its own 4,382 spikes x 23.6 pJ = 1.03e5 pJ and equals its "
                    "obstacle-free total (Fig. 11c).")
        C.append(claim(
            f"{name}: energy (pJ)", SEED_ENERGY[name], s["energy_pJ"], ("rel", 0.10),
            f"23.6 pJ x spikes. The link's radio energy for the same run: "
            f"{s['energy_radio_pJ']:.3g} pJ ({s['radio_over_spike_energy']:.2g} x the spikes)."
            + note, **ctx))
        conv = convergence_time(ds)
        text, sv, tol = SEED_CONVERGENCE[name]
        meas = conv if isinstance(sv, tuple) else max(conv)
        C.append(claim(
            f"{name}: error converges ({text})", list(sv) if isinstance(sv, tuple) else sv,
            meas, tol,
            "Time after which the 0.2 s moving rms of e_j stays below 10 % of |u_j(0)| for the "
            f"rest of the first 5 s, per input: {', '.join(f'{c:.2f}' for c in conv)} s (0: "
            "below from the first 10 ms step on: the greedy spike rule is not rate-limited, so "
            "our network needs no convergence time).", **ctx))
        e_cum = ds.energy_cumulative_pJ.values
        if name == "rendezvous":
            i150 = int(np.searchsorted(t, 150.0))
            C.append(claim(
                "rendezvous: energy reaches its total by t = 150 s, then almost constant "
                "(Fig. 11c)", 1.0, float(e_cum[i150] / e_cum[-1]), ("min", 0.9),
                f"Cumulative spike energy at 150 s over the total ({e_cum[i150]:.3g} of "
                f"{e_cum[-1]:.3g} pJ).", **ctx))
            C.append(claim(
                "rendezvous: u converges to near zero at t = 200 s (Fig. 11a)", 200.0,
                time_settled(t, ds.u.values, 0.05), ("abs", 30.0),
                "First time after which every |u_j| stays below 5 % of max |u| (the cloud's "
                "LQR; not the network).", **ctx))
        if name in SEED_WINDOW:
            w = (s["interaction_start_s"], s["interaction_end_s"])
            windows[name] = w
            sw0_, sw1_ = SEED_WINDOW[name]
            extra = (" The seed also says the moving-obstacle avoidance ran from 19 s to 27 s "
                     "(section 4.4, Fig. 16), against 19-72 s for Fig. 18: it contradicts "
                     "itself." if name == "rendezvous-moving" else "")
            C.append(claim(
                f"{name}: interaction window (s)", [sw0_, sw1_], list(w), ("abs", 5.0),
                "Our geometry was chosen to give this window (the seed gives no geometry); the "
                "CBF filter's active steps. Min distance to the obstacle centre: plant "
                f"{s['min_obstacle_distance_plant']:.2f} m, cloud "
                f"{s['min_obstacle_distance_cloud']:.2f} m, keep-out {s['keepout_radius']} m."
                + extra, **ctx))
            inc = s["energy_pJ"] / free_s["energy_pJ"] - 1
            C.append(claim(
                f"{name}: energy increase over the obstacle-free run (%)",
                100 * SEED_INCREASE[name], 100 * inc, ("abs", 10.0),
                "Seed 0, same N, against the obstacle-free rendezvous. The seed's 27.2 % "
                "(abstract) is neither 4,382 / 3,434 - 1 = 27.6 % nor its Fig. 15c 8.1e4 pJ "
                "(0 %); its 37 % is 4,704 / 3,434 - 1. Our spike count follows |u|'s "
                "variation, which the avoidance manoeuvre changes only a little; README gives "
                "the per-seed distribution.", **ctx))
            inter_spikes[name] = int(window_values(ds, *w, "spikes").sum())
            e_step = ds.energy_per_step_pJ.values
            if name == "rendezvous-static":
                u_w = window_values(ds, *w, "u")
                i0 = int(np.searchsorted(t, w[0]))
                for j, (hi, lo) in enumerate([(0.022, 0.005), (0.014, 0.004)]):
                    C.append(claim(
                        f"rendezvous-static: u{j + 1} falls from {hi} to about {lo} in the "
                        "interaction window (Fig. 14)", [hi, lo],
                        [abs(float(ds.u.values[i0, j])), float(np.abs(u_w[:, j]).min())],
                        ("rel", 0.25),
                        f"|u{j + 1}| at the window's start ({w[0]:.1f} s) and its smallest "
                        "value inside the window (the cloud's CBF-filtered LQR, our "
                        "geometry).", **ctx))
                C.append(claim(
                    "rendezvous-static: per-step energy peaks slightly above 200 pJ in the "
                    "window (Fig. 15b)", 200.0, float(window_values(ds, *w,
                                                                    "energy_per_step_pJ").max()),
                    ("rel", 0.25),
                    "Largest energy of one 10 ms step (23.6 pJ x spikes in it) inside the "
                    f"window; over the whole run {e_step.max():.0f} pJ.", **ctx))
                C.append(claim(
                    "rendezvous-static: per-step energy rises again to about 120 pJ after the "
                    "window (Fig. 15b)", 120.0,
                    float(window_values(ds, w[1], w[1] + 10.0, "energy_per_step_pJ").max()),
                    ("rel", 0.25), "Largest per-step energy in the 10 s after the window.",
                    **ctx))
                i200 = int(np.searchsorted(t, 200.0))
                C.append(claim(
                    "rendezvous-static: cumulative energy 8.1e4 pJ by t = 200 s (Fig. 15c)",
                    8.1e4, float(e_cum[i200]), ("rel", 0.10),
                    "Our cumulative spike energy at 200 s. The seed's 8.1e4 pJ contradicts "
                    "its 4,382 spikes (1.03e5 pJ).", **ctx))
            else:
                C.append(claim(
                    "rendezvous-moving: per-step energy rises to 170 pJ at t = 19 s "
                    "(Fig. 19b)", 170.0,
                    float(window_values(ds, w[0], w[0] + 5.0, "energy_per_step_pJ").max()),
                    ("rel", 0.25),
                    "Largest per-step energy in the first 5 s of the window.", **ctx))
                cum = e_cum / e_cum[-1]
                C.append(claim(
                    "rendezvous-moving: cumulative energy stabilizes around t = 230 s "
                    "(Fig. 19c)", 230.0, float(t[int(np.searchsorted(cum, 0.99))]),
                    ("abs", 30.0),
                    "Time at which the cumulative spike energy reaches 99 % of its total.",
                    **ctx))
    if len(windows) == 2:
        s, s0, _ = rv["rendezvous-moving"]["seed"]
        ctx = _context(s, s0)
        lm = windows["rendezvous-moving"][1] - windows["rendezvous-moving"][0]
        ls = windows["rendezvous-static"][1] - windows["rendezvous-static"][0]
        C.append(claim(
            "rendezvous-moving: the manoeuvre lasts 13.5 s longer than the static one", 13.5,
            lm - ls, ("abs", 2.0),
            f"Window lengths: moving {lm:.1f} s, static {ls:.1f} s (53 s and 39.5 s in the "
            "seed).", **ctx))
        n_m, n_s = inter_spikes["rendezvous-moving"], inter_spikes["rendezvous-static"]
        C.append(claim(
            "rendezvous-moving: 126 spikes during the interaction", 126, n_m, ("rel", 0.10),
            f"Spikes inside the window; static obstacle: {n_s} inside its window.", **ctx))
        C.append(claim(
            "rendezvous-moving: 17 more interaction spikes than the static obstacle", 17,
            n_m - n_s, ("rel", 0.25),
            "Difference of the spikes inside the two windows (seed: 126 - 109).", **ctx))
        C.append(claim(
            "rendezvous-moving: +401.2 pJ over the static obstacle's interaction", 401.2,
            23.6 * (n_m - n_s), ("rel", 0.25), "23.6 pJ x the difference above.", **ctx))
    s, s0, _ = rv["rendezvous-moving"]["seed"]
    ratio_cap = s["spike_fraction"]
    ratio_conv = s["energy_pJ"] / s["energy_conventional_pJ"]
    C.append(claim(
        "11.1e4 pJ is 0.3 % of conventional computing", 0.3, 100 * ratio_conv, ("rel", 0.5),
        f"The seed's 0.3 % is 4,704 of 1.8 M possible spikes, a spike-capacity ratio "
        f"(ours: {100 * ratio_cap:.2f} %). Against a conventional fp32 estimate of the same "
        f"network ({s['energy_conventional_pJ']:.3g} pJ) the spikes' 23.6 pJ each are "
        f"{100 * ratio_conv:.4f} %; Loihi's op-level estimate ({s['energy_loihi_ops_pJ']:.3g} "
        "pJ) counts what the 23.6 pJ/spike omits.", **_context(s, s0)))
    return C


#: the three classes of the cause of a claim that differs under both readings
CLASSES = {"contradiction": "the paper contradicts itself",
           "method": "the method cannot",
           "choice": "our choice"}
#: claim (its start) -> (class, why); the arithmetic or the measurement is in the row's cause
_DECODER = ("the spike count is set by the decoder's scale and by what a spike adds to r, both "
            "left open by the seed (a 'covariance' of 10 or 1/1000; a 0/1 spike or a delta): "
            "we keep the seed's numbers read as variances with a spike adding dt, and no reading "
            "of the search gives the seed's count together with its other figures")
_GEOMETRY = ("the seed gives no obstacle geometry: ours was placed to give the seed's "
             "interaction windows (reproduced), and the per-step spikes inside the window follow "
             "|u|'s variation over the decoder step for that geometry")
CAUSES: dict[str, tuple[str, str]] = {
    "workbench N = 30: spikes": ("choice", _DECODER),
    "workbench N = 30: energy": ("choice", _DECODER + "; 1,444 x 23.6 pJ = 3.41e4 pJ is "
                                 "consistent"),
    "workbench N = 30: the SNN reproduces u": (
        "method", "under the text reading the untaught network holds u_hat between checks: the "
        "learned weights do not carry it (measured: the row's error with the duty cycle)"),
    "Fig. 3:": ("choice", "the seed's inset (its region) is not given: we take the largest "
                "deviation over the whole run, which the first transient sets"),
    "Fig. 4: fluctuation domain at N = 5 is 10.5 x": (
        "contradiction", "10.5 x at N = 15 and ~3 x at N = 30 make N = 15 fluctuate 10.5 / 3 = "
        "3.5 x less than N = 30, against the seed's claim that accuracy grows with N"),
    "Fig. 4: fluctuation domain at N = 5 is ~3 x": (
        "contradiction", "with its 10.5 x at N = 15 this puts N = 15 ahead of N = 30"),
    "Fig. 6: N = 10 weights converge": (
        "method", "the first 50 steps (0.5 s) are taught at every N, and the weights move while "
        "they are (measured: the row's settling times)"),
    "Fig. 6: N = 50 weights converge in under 0.1 s": (
        "method", "the first 50 steps (0.5 s) are taught at every N: the weights keep moving "
        "until 0.5 s unless the error is zero (measured settling time in the row)"),
    "Fig. 6: N = 10 weights updated again near t = 1.8 s": (
        "contradiction", "checks fall every 50 steps of 0.01 s, at 0.5, 1.0, 1.5, 2.0 s: an "
        "update cannot start near 1.8 s"),
    "Fig. 5b: normalized tracking error falls 96 %": (
        "method", "under the text reading the untaught network holds u_hat between checks "
        "whatever N (measured: the row's change from N = 5 to 30)"),
    "Fig. 5b: error plateaus": (
        "method", "with an error flat in N the plateau starts at the smallest N (measured)"),
    "Fig. 5c: energy falls": ("choice", _DECODER),
    "Fig. 5b/c: from N = 50": (
        "method", "the measured error ratio in the row: the error still falls from 30 to 50"),
    "rendezvous: spikes": ("choice", _DECODER),
    "rendezvous-static: spikes": ("choice", _DECODER),
    "rendezvous-moving: spikes": ("choice", _DECODER),
    "rendezvous: energy (pJ)": ("choice", _DECODER),
    "rendezvous-moving: energy (pJ)": ("choice", _DECODER),
    "rendezvous-static: energy (pJ)": (
        "contradiction", "4,382 spikes x 23.6 pJ = 1.03e5 pJ, but Fig. 15c says 8.1e4 pJ, the "
        "obstacle-free total of Fig. 11c"),
    "rendezvous-static: cumulative energy 8.1e4": (
        "contradiction", "4,382 spikes x 23.6 pJ = 1.03e5 pJ, not 8.1e4 pJ"),
    "rendezvous-static: energy increase": (
        "contradiction", "+27.2 % is neither 4,382 / 3,434 - 1 = 27.6 % nor 8.1e4 / 8.1e4 - 1 "
        "= 0 % from its printed energies. Measured (the row, and the reading search): with "
        "the decoder's entries of variance 1/1000 the avoidance changes the spikes little; "
        "read as a std (|D_i| 30 x smaller) the obstacle runs spike far more than the seed's"),
    "rendezvous-moving: energy increase": (
        "choice", "the increase depends on the decoder's scale, which the seed leaves open "
        "(measured in the row and by the reading search: about 0 % with the entries' variance "
        "1/1000, several times the seed's 37 % with their std 1/1000)"),
    "rendezvous: error converges": (
        "choice", "the convergence time is set by the spike rule and the network's step, which "
        "the seed leaves open: the greedy rule at 1 ms sub-steps follows u from the first step, "
        "the capped rule of the figures reading needs about a second (measured in the row)"),
    "rendezvous-static: error converges": (
        "choice", "the convergence time is set by the spike rule and the network's step, which "
        "the seed leaves open: the greedy rule at 1 ms sub-steps follows u from the first step, "
        "the capped rule of the figures reading needs about a second (measured in the row)"),
    "rendezvous: energy reaches its total by t = 150 s": (
        "method", "the spikes follow |u|'s variation over the decoder step and keep coming "
        "while the small u of the final approach varies (measured share at 150 s in the row)"),
    "rendezvous: u converges to near zero at t = 200 s": (
        "choice", "the cloud's LQR on the standard Hill equations (the seed's printed matrix is "
        "non-standard): its u settles earlier (measured in the row)"),
    "rendezvous-static: u1 falls": ("choice", _GEOMETRY),
    "rendezvous-static: u2 falls": ("choice", _GEOMETRY),
    "rendezvous-static: per-step energy": ("choice", _GEOMETRY),
    "rendezvous-moving: per-step energy": ("choice", _GEOMETRY),
    "rendezvous-moving: 126 spikes": ("choice", _GEOMETRY),
    "rendezvous-moving: 17 more": ("choice", _GEOMETRY),
    "rendezvous-moving: +401.2 pJ": ("choice", _GEOMETRY + "; 17 x 23.6 pJ = 401.2 pJ is "
                                     "consistent"),
    "rendezvous-moving: the manoeuvre lasts": ("choice", _GEOMETRY),
    "rendezvous-static: interaction window": ("choice", _GEOMETRY),
    "rendezvous-moving: interaction window": ("choice", _GEOMETRY),
    "rendezvous-moving: cumulative energy": ("choice", _GEOMETRY),
    "rendezvous-moving: error converges": (
        "choice", "the convergence time is set by the spike rule and the network's step, which "
        "the seed leaves open: the greedy rule at 1 ms sub-steps follows u from the first step, "
        "the capped rule of the figures reading needs about a second (measured in the row)"),
    "11.1e4 pJ is 0.3 %": (
        "contradiction", "the seed's 0.3 % is 4,704 / 1.8e6 = 0.26 % of the possible spikes, a "
        "spike-capacity ratio, presented as a share of conventional computing's energy"),
    "workbench K_c": ("choice", "Q = I2, R = 1 (Table 1's Q and R are misprinted)"),
    "Fig. 4: N = 5 fluctuates more": (
        "method", "measured ratio in the row"),
}


def classify(name: str) -> tuple[str, str] | None:
    """The class of a claim's difference (:data:`CLASSES`) and why, or None.

    Parameters
    ----------
    name : str
        The claim.

    Returns
    -------
    (str, str) or None
    """
    for start, v in CAUSES.items():
        if name.startswith(start):
            return v
    return None


def side_by_side(text: list[dict], figures: list[dict]) -> list[dict]:
    """Each claim under the text reading, with the same claim under the figures reading
    beside it (``figures_*`` keys), and the class of the cause when it differs under both.

    Parameters
    ----------
    text, figures : list of dict
        :func:`build_claims` under each reading.

    Returns
    -------
    list of dict
        The text reading's rows (in its order) with ``figures_measured_value``,
        ``figures_verdict``, ``figures_spread``, ``figures_cause`` (None where the figures
        reading did not measure the claim) and ``cause_class``, ``cause_class_reason``.
    """
    fig = {c["claim"]: c for c in figures}
    out = []
    for c in text:
        f = fig.get(c["claim"])
        row = {**c, "reading": "text",
               "figures_measured_value": f["measured_value"] if f else None,
               "figures_verdict": f["verdict"] if f else None,
               "figures_spread": f.get("spread") if f else None,
               "figures_cause": f["cause"] if f else None,
               "figures_link_duty_cycle": f.get("link_duty_cycle") if f else None,
               "cause_class": None, "cause_class_reason": None}
        if c["verdict"] != "reproduced" and (f is None or f["verdict"] != "reproduced"):
            k = classify(c["claim"])
            if k is not None:
                row["cause_class"], row["cause_class_reason"] = CLASSES[k[0]], k[1]
        out.append(row)
    return out
