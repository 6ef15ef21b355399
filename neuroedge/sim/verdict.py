"""The verdict of a run, its reasons, and the exit code a command gives for it.

Every rule and number is written out here once; ``docs/verdicts.md`` is generated from this
module (:func:`verdicts_markdown`) and tested against it.

**Units.** The state deviation is judged per state, in units of a scale ``s_i`` (the
*verdict scale*): ``d = max_i |x_i - r_i| / s_i`` for the plant's state ``x`` and a reference
``r``. The scale is ``safety.state_scale`` when the scenario sets it, else the cloud's nominal
range of each state (``max_t |x_ref_i|`` over its closed loop on its model, the range the
cloud's own configuration uses as the network's ``x_s``), floored at ``REACH_SHARE`` times the
state's *reach*: how far that state moves under the cloud's feedback when the input is off by
the cloud's largest ``|u|`` on each input in turn (the linearised closed loop's step response
over the run). Changing the unit of one state changes its deviation and its scale alike, so
the verdict does not depend on units; the raw norm of a mixed-unit state did.

**References.** The edge is judged against the plant that ran: the cloud's own policy on a
copy of the plant (when the plant is not the cloud's model and can be copied), else the
cloud's closed loop on its model (which then is the plant). "No edge" is the same plant held
at ``u = 0`` from the handover (or cut) on, after the inputs the plant received before it.

**Errors.** Beside the normalised control error ``||u - u_hat|| / ||u||`` (which grows
without bound as ``u -> 0``) every run reports the rms control error in the units of ``u`` and
relative to the cloud's largest ``|u|``; the rules use only the latter, and the scaled state
deviation.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from neuroedge.errors import NeuroedgeError

# -- the verdicts, their severity and the exit codes --------------------------------------
#: every verdict, most severe first
SEVERITY = ("diverged", "keepout-entered", "not-ready", "degraded", "ok")
VERDICTS = SEVERITY
EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_KEEPOUT = 4
EXIT_NOT_READY = 5
EXIT_DEGRADED = 6
EXIT_INTERRUPTED = 130
#: the exit code of a command for the (worst) verdict of the runs it made
EXIT_CODES = {"ok": EXIT_OK, "diverged": EXIT_DIVERGED, "keepout-entered": EXIT_KEEPOUT,
              "not-ready": EXIT_NOT_READY, "degraded": EXIT_DEGRADED}
#: verdicts that always give a non-zero exit code
ALWAYS_FAIL = ("diverged", "keepout-entered")
#: verdicts that give their non-zero code only when asked (``--fail-on``)
FAIL_ON_CHOICES = ("degraded", "not-ready")
FAIL_ON_HELP = ("also exit non-zero on these verdicts, comma-separated: degraded, not-ready "
                "(diverged and keepout-entered always do); see docs/verdicts.md")

# -- the rules' numbers --------------------------------------------------------------------
#: a state's verdict scale is at least this share of its reach (see the module docstring)
REACH_SHARE = 0.1
#: an edge must keep the plant closer to the cloud's path than no edge by this share of the
#: deviation target, to show that it controls it
NO_EDGE_MARGIN = 1e-3
#: after the handover (or cut) an edge whose rms output is below this share of the cloud's
#: rms u over the same steps is judged to do nothing
NEGLIGIBLE_OUTPUT = 0.01
#: ... when the cloud's rms u over those steps is at least this share of its largest |u|
#: (else there is nothing left to do, and no rule on the output applies)
STILL_ACTIVE = 1e-3
#: "not learned" needs a control error at the taught steps of at least this share of the
#: cloud's largest |u| (beside a normalised error >= 1)
NOT_LEARNED_FLOOR = 1e-3
#: the run is stopped as ``diverged`` when its scaled deviation exceeds
#: ``safety.divergence_factor``; ``ok`` needs the deviation after the handover or cut (else
#: over the run) within ``safety.max_deviation_rel`` (both per state, in units of ``s_i``)


def parse_fail_on(text: str | None) -> frozenset:
    """The verdicts of ``--fail-on`` (comma-separated; empty: none).

    Parameters
    ----------
    text : str or None

    Returns
    -------
    frozenset of str
    """
    got = [w.strip() for w in (text or "").split(",") if w.strip()]
    bad = [w for w in got if w not in FAIL_ON_CHOICES]
    if bad:
        raise NeuroedgeError(f"--fail-on takes {', '.join(FAIL_ON_CHOICES)} (comma-separated), "
                             f"got {', '.join(repr(b) for b in bad)}")
    return frozenset(got)


def exit_code(verdicts, fail_on=frozenset()) -> int:
    """The exit code of a command whose runs got ``verdicts``: that of the most severe one
    (:data:`SEVERITY`) that fails (:data:`ALWAYS_FAIL`, or named in ``fail_on``); 0 if none.
    ``error`` (a run of a study that raised) is not a verdict and is left out.

    Parameters
    ----------
    verdicts : iterable of str
    fail_on : set of str
        Among :data:`FAIL_ON_CHOICES`.

    Returns
    -------
    int
    """
    failing = set(ALWAYS_FAIL) | set(fail_on)
    seen = {v for v in verdicts if v in failing}
    for v in SEVERITY:
        if v in seen:
            return EXIT_CODES[v]
    return EXIT_OK


# -- scales and deviations -------------------------------------------------------------------

def free_response(Ad: np.ndarray, z0: np.ndarray, n: int, chunk: int = 64) -> np.ndarray:
    """``z[k] = Ad^k z0`` for ``k < n``, a chunk of steps per matrix product (the powers
    ``Ad^0 .. Ad^(chunk-1)`` once, then one product per chunk): the loop of ``n`` products
    ``z[k] = Ad @ z[k-1]`` to rounding (tested), at a 36,000-step run's length in a few ms.

    Parameters
    ----------
    Ad : ndarray (nx, nx)
    z0 : ndarray (nx,)
    n : int
    chunk : int

    Returns
    -------
    ndarray (n, nx)
        Non-finite where the response overflows.
    """
    nx = Ad.shape[0]
    powers = np.empty((chunk, nx, nx))
    powers[0] = np.eye(nx)
    with np.errstate(all="ignore"):
        for i in range(1, chunk):
            powers[i] = Ad @ powers[i - 1]
        step = Ad @ powers[-1]  # Ad^chunk
        z = np.empty((n, nx))
        zj = np.asarray(z0, dtype=float)
        for j in range(0, n, chunk):
            k = min(chunk, n - j)
            z[j:j + k] = powers[:k] @ zj
            zj = step @ zj
    return z


def reach(Ad: np.ndarray, Bd: np.ndarray, K: np.ndarray, u_max: np.ndarray,
          n: int) -> np.ndarray:
    """How far each state moves under the feedback ``u = -K x`` when the input is off by
    ``u_max_j`` on input ``j`` (each in turn) for ``n`` steps: ``max_k |s_k|`` of the step
    response ``s_{k+1} = (Ad - Bd K) s_k + Bd e_j u_max_j``, the largest over ``j``.

    Parameters
    ----------
    Ad, Bd : ndarray
        The discrete model.
    K : ndarray (m, nx)
        The feedback gain.
    u_max : ndarray (m,)
    n : int
        Steps.

    Returns
    -------
    ndarray (nx,)
        Non-finite entries where the closed loop is unstable.
    """
    nx, m = Bd.shape
    acl = Ad - Bd @ K
    out = np.zeros(nx)
    big = np.zeros((nx + 1, nx + 1))  # [s; 1]: the step response as a free response
    big[:nx, :nx] = acl
    big[nx, nx] = 1.0
    for j in range(m):
        big[:nx, nx] = Bd[:, j] * u_max[j]
        z0 = np.zeros(nx + 1)
        z0[nx] = 1.0
        s = free_response(big, z0, n + 1)[:, :nx]
        with np.errstate(invalid="ignore"):
            out = np.maximum(out, np.max(np.abs(s), axis=0))
    return out


def verdict_scale(x_ref: np.ndarray, u_ref: np.ndarray, Ad, Bd, policy,
                  given=None) -> np.ndarray:
    """The verdict's scale of each state (the module docstring): ``given`` if set, else the
    cloud's nominal range ``max_t |x_ref_i|`` floored at ``REACH_SHARE`` x its reach.

    Parameters
    ----------
    x_ref : ndarray (n + 1, nx)
        The cloud's closed loop on its model.
    u_ref : ndarray (n, m)
        Its input.
    Ad, Bd : ndarray
        The cloud's model.
    policy : callable or None
        The cloud's ``u = policy(x, t)`` (its gain at the origin, by central differences,
        gives the reach; None: no reach floor).
    given : sequence of float, optional
        ``safety.state_scale``.

    Returns
    -------
    ndarray (nx,)
        Positive and finite.
    """
    nx = x_ref.shape[1]
    if given is not None:
        s = np.asarray(given, dtype=float)
        if s.shape != (nx,):
            raise NeuroedgeError(f"safety.state_scale has {s.size} entries, the plant has "
                                 f"{nx} states")
        return s
    with np.errstate(invalid="ignore"):
        rng = np.nanmax(np.abs(np.where(np.isfinite(x_ref), x_ref, np.nan)), axis=0)
    rng = np.where(np.isfinite(rng), rng, 0.0)
    floor = np.zeros(nx)
    if policy is not None and u_ref.size:
        from neuroedge.control.autoconfig import policy_gain

        m = u_ref.shape[1]
        top = float(rng.max())
        K = policy_gain(policy, nx, m, np.where(rng > 0, rng, top if top > 0 else 1.0))
        u_max = np.max(np.abs(u_ref), axis=0)
        r = reach(np.asarray(Ad), np.asarray(Bd), np.asarray(K), u_max, len(u_ref))
        floor = np.where(np.isfinite(r), REACH_SHARE * r, 0.0)
    s = np.maximum(rng, floor)
    if np.all(s <= 0):
        return np.ones(nx)
    # a state the cloud never moves and the input never reaches: its deviation stays 0 (a
    # scale of the smallest positive one keeps 0 / 0 out)
    return np.where(s > 0, s, float(np.min(s[s > 0])))


def scale_for(scn, system) -> np.ndarray:
    """The verdict scale of a run (:func:`verdict_scale` of its cloud's reference and policy,
    or ``safety.state_scale``): the verdict's, the stop rule's and the readiness check's.

    Parameters
    ----------
    scn : Scenario
    system : System
        The run's wiring (:func:`neuroedge.sim.assembly.assemble`).

    Returns
    -------
    ndarray (nx,)
    """
    c = system.cloud
    return verdict_scale(c.x_ref, c.u_ref, c.Ad, c.Bd, system.policy, scn.safety.state_scale)


def scaled_deviation(x: np.ndarray, ref: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``max_i |x_i - ref_i| / s_i`` per step (inf where not finite).

    Parameters
    ----------
    x, ref : ndarray (n, nx)
    scale : ndarray (nx,)

    Returns
    -------
    ndarray (n,)
    """
    with np.errstate(all="ignore"):
        d = np.max(np.abs(np.asarray(x, dtype=float) - ref) / scale, axis=1)
    return np.where(np.isfinite(d), d, np.inf)


def _rms(v: np.ndarray) -> float:
    v = np.asarray(v, dtype=float)
    return float(np.sqrt(np.mean(v**2))) if v.size else float("nan")


# -- references on the plant ------------------------------------------------------------------

def copy_plant(plant):
    """A copy of ``plant`` to run references on, or None (a plant holding a live resource,
    a Gym environment or a device, cannot be copied).

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    Plant or None
    """
    try:
        return copy.deepcopy(plant)
    except Exception:  # noqa: BLE001 - whatever a user's plant raises on copy
        return None


def drive(plant, inputs, n_steps: int, x0, policy=None, dt: float = 0.0):
    """``plant`` (a copy, consumed) driven for ``n_steps``: by ``inputs[k]`` for the steps
    they cover, then by ``policy(x, t)`` (None: ``u = 0``). None when the path is not finite.

    Parameters
    ----------
    plant : Plant
    inputs : ndarray (k, m)
    n_steps : int
    x0 : ndarray (nx,)
        The plant's state now.
    policy : callable, optional
    dt : float

    Returns
    -------
    ndarray (n_steps + 1, nx) or None
    """
    from neuroedge.sim.loop import stepped

    x = np.empty((n_steps + 1, np.size(x0)))
    x[0] = np.asarray(x0, dtype=float)
    inputs = np.asarray(inputs, dtype=float)
    m = inputs.shape[1]
    zero = np.zeros(m)
    with np.errstate(all="ignore"):
        for i in range(n_steps):
            if i < len(inputs):
                u = inputs[i]
            elif policy is not None:
                u = np.asarray(policy(x[i], i * dt), dtype=float).reshape(-1)
            else:
                u = zero
            x[i + 1] = stepped(plant, u, x.shape[1])
            if not np.all(np.isfinite(x[i + 1])):
                return None
    return x


def cloud_on_plant(plant, policy, n_steps: int, dt: float, m: int):
    """The cloud's own policy driving a copy of ``plant`` from its current state (the
    reference the verdict uses when the plant is not the cloud's model), or None when the
    plant cannot be copied or the path is not finite.

    Parameters
    ----------
    plant : Plant
    policy : callable
    n_steps : int
    dt : float
    m : int
        Inputs.

    Returns
    -------
    ndarray (n_steps + 1, nx) or None
    """
    p = copy_plant(plant)
    if p is None:
        return None
    return drive(p, np.zeros((0, m)), n_steps, plant.state, policy, dt)


def no_edge_path(plant0, u_plant: np.ndarray, h0: int, n: int, x0, Ad=None):
    """The plant with no edge from step ``h0`` on: the inputs it received before ``h0``
    (``u_plant[:h0]``), then ``u = 0``, over ``n`` steps. On the cloud's model (``plant0`` None,
    ``Ad`` given) the free response from the plant's state at ``h0`` (``x0`` is then that
    state).

    Parameters
    ----------
    plant0 : Plant or None
        A copy of the plant as it was before the run (None: use ``Ad``).
    u_plant : ndarray (n, m)
    h0 : int
    n : int
        Steps of the run.
    x0 : ndarray
        The plant's state at step 0 (with ``plant0``) or at ``h0`` (with ``Ad``).
    Ad : ndarray, optional

    Returns
    -------
    ndarray (n + 1 - h0, nx) or None
        Steps ``h0 .. n``.
    """
    if plant0 is None:
        return free_response(np.asarray(Ad), x0, n + 1 - h0)
    p = copy_plant(plant0)
    if p is None:
        return None
    x = drive(p, u_plant[:h0], n, x0)
    return None if x is None else x[h0:]


def no_better_than_none(d_edge: np.ndarray, d_none: np.ndarray | None, h0: int, dt: float,
                        target: float) -> str | None:
    """Whether the plant's path shows the edge controlling it: the rms (over the steps from
    the handover or cut ``h0``) of the edge's scaled deviation from the cloud's path against
    that of the plant with no edge (:func:`no_edge_path`). If no edge would have kept it as
    close (to within ``NO_EDGE_MARGIN * target``), meeting the deviation target says nothing
    about the edge: a slow plant, an input the plant hardly feels, or an edge that outputs
    nothing.

    Parameters
    ----------
    d_edge, d_none : ndarray
        Scaled deviations (:func:`scaled_deviation`) of the edge's path and of no edge's from
        the reference, over the same steps from ``h0`` (None: no reference: no reason).
    h0 : int
    dt : float
    target : float
        The deviation target (scaled).

    Returns
    -------
    str or None
        The reason (None: the edge did better than none).
    """
    if d_none is None or len(d_edge) < 2:
        return None
    n = min(len(d_edge), len(d_none))
    r_none, r_edge = _rms(d_none[:n]), _rms(d_edge[:n])
    if not np.isfinite(r_none) or r_none > r_edge + NO_EDGE_MARGIN * target:
        return None
    return (f"no better than no edge: with no input from t = {h0 * dt:g} s on, the plant would "
            f"have stayed as close to the cloud's path (rms scaled deviation {r_none:.4g}; the "
            f"edge's {r_edge:.4g}), so meeting the deviation target says nothing about the edge")


# -- the rules ---------------------------------------------------------------------------------

def control_errors(u: np.ndarray, u_hat: np.ndarray, u_max: float) -> dict:
    """The rms control error ``sqrt(mean ||u - u_hat||^2)`` (units of ``u``) and that over the
    cloud's largest ``|u|`` of the run (bounded as ``u -> 0``, unlike the normalised error).

    Parameters
    ----------
    u, u_hat : ndarray (k, m)
    u_max : float

    Returns
    -------
    dict
        ``abs`` and ``rel_umax`` (nan over no steps).
    """
    if len(u) == 0:
        return {"abs": float("nan"), "rel_umax": float("nan")}
    with np.errstate(all="ignore"):
        e = float(np.sqrt(np.mean(np.sum((u - u_hat) ** 2, axis=1))))
    return {"abs": e, "rel_umax": e / u_max if u_max > 0 else float("nan")}


def assess(*, finite: bool, dev_max: float, dev_target: float, params,
           safe_mode_entered: bool, cut: bool, ready: bool | None,
           ended_before_handover: bool = False) -> tuple[str, list[str]]:
    """The verdict from the scaled state deviations, and the reasons for it (empty: ``ok``).

    Parameters
    ----------
    finite : bool
        The run reached its end (no non-finite or runaway state).
    dev_max : float
        Largest scaled deviation from the reference over the run.
    dev_target : float
        The one the target applies to (after the handover or cut, else over the run).
    params : SafetyParams
    safe_mode_entered : bool
    cut : bool
        The link was cut within the run.
    ready : bool or None
        The readiness check passed (None: no check).
    ended_before_handover : bool
        ``handover:T`` with T past the run's end.

    Returns
    -------
    verdict : str
    reasons : list of str
    """
    limit = params.divergence_factor
    if not finite or not math.isfinite(dev_max) or dev_max > limit:
        why = ("the plant's state left the allowed band" if finite else
               "the run was stopped: the plant's state became non-finite or left the allowed "
               "band")
        return "diverged", [f"diverged: {why} (deviation from the cloud's path > "
                            f"{limit:g} x the verdict scale of some state)"]
    reasons = []
    unready = ready is False and (cut or ended_before_handover)
    if unready:
        reasons.append("not-ready: no readiness check passed before the cut" if cut else
                       "not-ready: the run ended before any readiness check passed (the edge "
                       "never drove the plant on its own)")
    if safe_mode_entered:
        reasons.append("safe mode: the monitor handed the plant to the linear fallback" if
                       params.safe_mode == "linear" else
                       "safe mode: the monitor put the edge in its safe mode")
    if dev_target > params.max_deviation_rel:
        reasons.append(f"off the cloud's path: max deviation {dev_target:.4g} x the verdict "
                       f"scale > {params.max_deviation_rel:g}")
    if unready:
        return "not-ready", reasons
    return ("degraded", reasons) if reasons else ("ok", [])


def drop_nonfinite(summary: dict) -> None:
    """No NaN or inf in a summary: such a metric becomes None and is named in
    ``nonfinite_metrics``; a run whose maximum deviation or control MSE is not finite (they
    overflow only when the run does) is ``diverged``.

    Parameters
    ----------
    summary : dict
    """
    bad = sorted(k for k, v in summary.items()
                 if isinstance(v, float | np.floating) and not math.isfinite(v))
    for k in bad:
        summary[k] = None
    if bad:
        summary["nonfinite_metrics"] = bad
        if {"state_deviation_max", "control_mse"} & set(bad):
            summary["verdict"] = "diverged"


def stop_rule(ref: np.ndarray, scale: np.ndarray, factor: float, stopped: dict):
    """The simulator's end of a failed run: ``stop(x_block, n0)`` gives the index of the first
    state (counted from step ``n0``) that is non-finite or whose scaled deviation from ``ref``
    exceeds ``factor``, and records its step and deviation in ``stopped``; None if none.

    Parameters
    ----------
    ref : ndarray (n + 1, nx)
        The reference path (the verdict's).
    scale : ndarray (nx,)
    factor : float
        ``safety.divergence_factor``.
    stopped : dict
        Filled with ``step`` and ``deviation``.

    Returns
    -------
    callable
    """
    def stop(xb, n0):
        d = scaled_deviation(xb, ref[n0:n0 + len(xb)], scale)
        bad = ~np.all(np.isfinite(xb), axis=1) | (d > factor)
        if not bad.any():
            return None
        j = int(np.argmax(bad))
        stopped.update(step=n0 + j, deviation=float(d[j]))
        return j

    return stop


def autonomous_from(scn, rec) -> int | None:
    """The first step the edge was on its own: the handover, else the cut within the run;
    None when it never was.

    Parameters
    ----------
    scn : Scenario
    rec : Records

    Returns
    -------
    int or None
    """
    if rec.handover_at is not None:
        return min(rec.handover_at, rec.n_run)
    cut = scn.schedule.cut_step(scn.dt)
    if cut is not None and cut < scn.n_steps:
        return min(cut, rec.n_run)
    return None


def judge(scn, summary: dict, rec, *, scale: np.ndarray, x_ref: np.ndarray,
          u_eval: np.ndarray, x_cloud_plant: np.ndarray | None, plant0, Ad: np.ndarray,
          monitor_events: list, ended_early: bool, ready: bool | None, stopped: dict,
          link_reasons: list[str]) -> dict:
    """The verdict of a run, every reason for it, and the measures it was judged on.

    Parameters
    ----------
    scn : Scenario
    summary : dict
        The run's metrics (:func:`neuroedge.sim.metrics.summarize`).
    rec : Records
        The steps run (truncated at the last good state).
    scale : ndarray (nx,)
        The verdict scale (:func:`verdict_scale`).
    x_ref : ndarray (n_run + 1, nx)
        The cloud's closed loop on its model.
    u_eval : ndarray (n_run, m)
        The cloud's u at every step.
    x_cloud_plant : ndarray or None
        The cloud's policy on a copy of the plant (None: the plant is the cloud's model, or
        could not be copied).
    plant0 : Plant or None
        A copy of the plant before the run (None: the plant is the cloud's model, or could
        not be copied).
    Ad : ndarray
        The cloud's model.
    monitor_events : list of dict
    ended_early : bool
        The run was stopped before its end.
    ready : bool or None
        A readiness check passed before the cut (None: no check).
    stopped : dict
        What ended the run (:func:`stop_rule`), empty if nothing.
    link_reasons : list of str
        The link's reasons (:func:`neuroedge.sim.link_setup.link_problems`).

    Returns
    -------
    dict
        ``verdict``, ``verdict_reasons`` (empty for ``ok``), ``verdict_reference``,
        ``verdict_scale``, the scaled deviations and the bounded control errors, what the
        monitor saw (``monitor_events``, ``safe_mode``, ``safe_mode_entered_at_s``) and
        ``ended_at_s``.
    """
    dt, n_run = scn.dt, rec.n_run
    on_plant = x_cloud_plant is not None
    ref = x_cloud_plant[:n_run + 1] if on_plant else x_ref
    dev = scaled_deviation(rec.x, ref, scale)
    h0 = autonomous_from(scn, rec)
    h = 0 if h0 is None else h0
    judged = dev[h:] if h < len(dev) else dev[-1:]
    u_max = float(np.max(np.abs(u_eval))) if u_eval.size else 0.0
    out = {
        "verdict_reference": ("the cloud's policy on the plant" if on_plant
                              else "the cloud's closed loop on its model"),
        "verdict_scale": [float(v) for v in scale],
        "state_deviation_scaled_max": float(dev.max()),
        "state_deviation_scaled_judged": float(judged.max()),
        "state_deviation_scaled_judged_from_s": h * dt,
        "state_deviation_worst_state": int(np.argmax(np.max(
            np.abs(rec.x[h:] - ref[h:]) / scale, axis=0))) if np.all(
                np.isfinite(judged)) else None,
    }
    ce = control_errors(u_eval, rec.u_hat, u_max)
    out["control_error_rms"], out["control_error_rel_umax"] = ce["abs"], ce["rel_umax"]
    cut = scn.schedule.cut_step(dt)
    v, reasons = assess(
        finite=not ended_early, dev_max=float(dev.max()), dev_target=float(judged.max()),
        params=scn.safety, safe_mode_entered=rec.safe_from is not None,
        cut=cut is not None and cut < scn.n_steps, ready=ready,
        ended_before_handover=(scn.schedule.kind == "handover"
                               and (cut is None or cut >= scn.n_steps)))
    if stopped and ended_early:
        out["stopped_at_s"] = stopped["step"] * dt
        out["stopped_deviation"] = stopped["deviation"]  # inf: non-finite
        if v == "diverged":
            reasons.append(f"the state at t = {stopped['step'] * dt:g} s deviated "
                           f"{stopped['deviation']:.4g} x the verdict scale from the cloud's "
                           "path (the records end one step before it)")
    if summary.get("keepout_entered_plant") and v != "diverged":
        # entering a keep-out sphere is a failure whatever else went well
        v = "keepout-entered"
        clear = summary.get("min_obstacle_clearance_plant")
        reasons.insert(0, "keepout-entered: the plant entered a keep-out sphere" + (
            f" (min clearance {clear:.3g} m)" if clear is not None else ""))
    more = list(link_reasons)
    if n_run > 0 and u_max == 0:
        more.append("nothing to teach: the cloud's u is 0 at every step (a plant its input "
                    "does not reach, or one at rest), so every control error is undefined")
    taught = rec.taught.astype(bool)
    e_taught = summary.get("normalized_control_error_taught")
    if taught.any() and e_taught is not None and np.isfinite(e_taught) and e_taught >= 1.0:
        rel = control_errors(u_eval[taught], rec.u_hat[taught], u_max)["rel_umax"]
        if rel >= NOT_LEARNED_FLOOR:
            more.append(f"not learned: at the steps it was taught, the edge's output was no "
                        f"closer to the cloud's u than no output at all (normalized control "
                        f"error {e_taught:.4g} >= 1; rms error {rel:.3g} x max|u|)")
    if h0 is not None and h0 < n_run and v != "diverged":
        ua, uh = u_eval[h0:], rec.u_hat[h0:]
        ce = control_errors(ua, uh, u_max)
        out["control_error_rms_alone"], out["control_error_rel_umax_alone"] = (
            ce["abs"], ce["rel_umax"])
        cloud_rms = _rms(np.linalg.norm(ua, axis=1))
        edge_rms = _rms(np.linalg.norm(uh, axis=1))
        out["edge_output_rel_cloud_alone"] = edge_rms / cloud_rms if cloud_rms > 0 else None
        if cloud_rms >= STILL_ACTIVE * u_max > 0 and edge_rms < NEGLIGIBLE_OUTPUT * cloud_rms:
            more.append(f"negligible output: from t = {h0 * dt:g} s on, the edge's rms output "
                        f"{edge_rms:.3g} is {edge_rms / cloud_rms:.3g} x the cloud's rms u "
                        f"{cloud_rms:.3g} over the same steps (< {NEGLIGIBLE_OUTPUT:g}): it "
                        "does not control the plant")
        elif v == "ok" and not more:
            # did it control the plant at all? (a plant that hardly feels u follows the
            # cloud's path whatever the edge does)
            if plant0 is not None:
                z = no_edge_path(plant0, rec.u_plant, h0, n_run, rec.x[0])
            elif not on_plant:
                z = no_edge_path(None, rec.u_plant, h0, n_run, rec.x[h0], Ad=Ad)
            else:
                z = None
            d_none = None if z is None else scaled_deviation(z, ref[h0:], scale)
            why = no_better_than_none(dev[h0:], d_none, h0, dt, scn.safety.max_deviation_rel)
            if d_none is not None:
                out["no_edge_deviation_scaled_rms"] = _rms(d_none)
                out["edge_deviation_scaled_rms"] = _rms(dev[h0:])
            if why is not None:
                more.append(why)
    if more and v == "ok":
        v = "degraded"
    out.update({
        "verdict": v,
        "verdict_reasons": reasons + more,
        "monitor_events": list(monitor_events),
        "safe_mode": scn.safety.safe_mode,
        "safe_mode_entered_at_s": None if rec.safe_from is None else rec.safe_from * dt,
        "ended_at_s": n_run * dt,
    })
    return out


# -- the page ------------------------------------------------------------------------------

def verdicts_markdown() -> str:
    """``docs/verdicts.md``: the verdicts, their rules with the numbers this module and the
    ``[safety]`` defaults hold, and the exit codes (regenerate with
    ``python -c "from neuroedge.sim.verdict import verdicts_markdown as m; print(m(), end='')"
    > docs/verdicts.md``; a test checks it).

    Returns
    -------
    str
    """
    from neuroedge.config.specs import SafetyParams

    p = SafetyParams()
    rows = [("0", "ok", "-")]
    for v in ("diverged", "keepout-entered", "not-ready", "degraded"):
        when = "always" if v in ALWAYS_FAIL else f"only with `--fail-on {v}`"
        rows.append((str(EXIT_CODES[v]), v, when))
    rows += [(str(EXIT_BAD_INPUT), "(bad input: one line on stderr, nothing run)", "always"),
             (str(EXIT_INTERRUPTED), "(interrupted: Ctrl-C or SIGTERM)", "always")]
    table = "\n".join(f"| {c} | {v} | {w} |" for c, v, w in rows)
    return f"""# Verdicts and exit codes

Every run ends with a verdict (`summary.json`: `verdict`, and `verdict_reasons`, one line per
cause with the numbers that decided it; empty for `ok`). This page is generated from
`neuroedge/sim/verdict.py` and the `[safety]` defaults; a test keeps the two equal.

## The verdicts, most severe first

* **diverged**: the plant's state became non-finite, or the deviation of some state from the
  reference exceeded `safety.divergence_factor` = {p.divergence_factor:g} times its verdict
  scale. The run is stopped there (its records end at the last good state; `stopped_at_s` and
  `stopped_deviation` say what ended it).
* **keepout-entered**: the plant entered a keep-out sphere (whatever else went well).
* **not-ready**: the link was cut before the edge's readiness check passed, or (`handover:T`
  with T past the end) the run ended before any passed.
* **degraded**: bounded, but one of these holds (each is a reason):
  * *off the cloud's path*: the largest deviation after the handover or cut (over the run
    when there is neither) exceeds `safety.max_deviation_rel` = {p.max_deviation_rel:g} times
    the verdict scale of some state;
  * *safe mode*: the monitor put the edge in its safe mode (under `safety.safe_mode =
    "linear"`: handed the plant to the linear fallback, even if it handed it back later);
  * *negligible output*: after the handover or cut, the edge's rms output is below
    {NEGLIGIBLE_OUTPUT:g} times the cloud's rms u over the same steps (when that u is at least
    {STILL_ACTIVE:g} times the cloud's largest |u|, i.e. there was something left to do);
  * *no better than no edge*: after the handover or cut, the plant held at u = 0 (after the
    inputs it received before) would have stayed as close to the reference: its rms scaled
    deviation is within {NO_EDGE_MARGIN:g} times the target of the edge's;
  * *not learned*: at the steps it was taught, the edge's output was no closer to the cloud's
    u than no output (normalised error >= 1, and rms error >= {NOT_LEARNED_FLOOR:g} times the
    cloud's largest |u|);
  * *nothing to teach*: the cloud's u is 0 at every step;
  * the link's own: untaught, rehearsal incomplete, link lost at the end, messages refused as
    out of bounds, off target (rendezvous: final position error > max(1 m, 2 x the cloud's)).
* **ok**: none of the above.

## Units: the verdict scale

Deviations are judged per state, `d = max_i |x_i - r_i| / s_i`, never on the norm of a
state whose entries have different units. The scale `s_i` is `safety.state_scale` when the
scenario sets it; else the cloud's nominal range of state i (`max_t |x_ref_i|` over its closed
loop on its model), floored at {REACH_SHARE:g} times the state's reach (how far it moves under
the cloud's linearised feedback when the input is off by the cloud's largest |u|, each input
in turn, over the run). A change of the unit of one state scales its deviation and its scale
alike: the verdict does not depend on units. `summary.json` has `verdict_scale`,
`state_deviation_scaled_max` (over the run), `state_deviation_scaled_judged` (from
`state_deviation_scaled_judged_from_s` on) and `state_deviation_worst_state`.

## References: the plant that ran

The reference `r` is the cloud's own policy on a copy of the plant when the plant is not the
cloud's model (its model's error is then not the edge's), else the cloud's closed loop on its
model (`verdict_reference` says which). A plant that cannot be copied (a live Gym environment,
a device) is judged against the model's path, and the "no better than no edge" rule is not
applied to it (the rule on a negligible output still is).

## Control errors that stay meaningful

The normalised error `||u - u_hat|| / ||u||` grows without bound as u -> 0 (a run whose u has
decayed). Every run also reports `control_error_rms` (rms of `||u - u_hat||`, in the units of
u) and `control_error_rel_umax` (that over the cloud's largest |u|), and from the handover or
cut on `control_error_rms_alone`, `control_error_rel_umax_alone` and
`edge_output_rel_cloud_alone`. The rules use only these bounded measures and the scaled
deviation.

## Exit codes

Every command that runs scenarios (`run`, `edge run`, `sweep`, `zoo`, `faults`) exits with the
code of the worst verdict among its runs that fails (most severe first, as listed above);
`--fail-on degraded,not-ready` makes those fail too. `autonomy` and `reproduce` compare
controllers some of which are meant to fail, and exit 0 unless the input is bad.

| code | verdict | when |
|---|---|---|
{table}
"""
