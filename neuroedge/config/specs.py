"""The declared scenario tables that belong to no leaf package.

``[simulation]``, the schedule keys of ``[link]``, ``network.config``, ``[teaching]``,
``[safety]`` and the tables of every ``[plant]``, ``[controller]`` and ``[[obstacles]]`` kind.
Each field is declared once (type, bounds, doc) with :func:`neuroedge._checks.param`; the
network's table (:class:`~neuroedge.snn.NetworkParams`), the link's faults, the energy model,
the sensor and the shield are declared with their components in the leaf packages.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, BeforeValidator

from neuroedge._checks import Flag, Integer, Number, Numbers, param, spec
from neuroedge.control.cbf import SOLVERS
from neuroedge.control.obstacles import MOTIONS
from neuroedge.errors import NeuroedgeError
from neuroedge.link import Schedule
from neuroedge.link.cloud import CLOUD_MODES
from neuroedge.link.schedule import CHECKS
from neuroedge.plants.cw import CW_VARIANTS

DESIGNS = ("live", "rehearsal", "probe")
NETWORK_CONFIGS = ("manual", "auto")
SAFE_MODES = ("linear", "zero", "hold")


def _schedule(v):
    if not isinstance(v, str):
        raise ValueError("must be a string: seed, always, gated, cut:T, teach:T or handover:T")
    Schedule.parse(v)
    return v


def _thresholds(v):
    """``e_th``: one number or a list, each > 0."""
    vals = (v,) if not isinstance(v, list | tuple) else tuple(v)
    out = []
    for x in vals:
        if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating) \
                or not (math.isfinite(x) and x > 0):
            raise ValueError("must be a number > 0 or a list of numbers > 0")
        out.append(float(x))
    if not out:
        raise ValueError("must not be empty")
    return tuple(out)


def _matrix(v):
    """A 2-D matrix of finite numbers (a list of rows of equal length)."""
    if not isinstance(v, list | tuple) or not v or not all(isinstance(r, list | tuple) for r in v):
        raise ValueError("must be a matrix: a list of rows")
    rows = [tuple(_finite(x) for x in r) for r in v]
    if len({len(r) for r in rows}) != 1 or not rows[0]:
        raise ValueError("must be a matrix: rows of equal, non-zero length")
    return tuple(rows)


def _finite(x):
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating) \
            or not math.isfinite(x):
        raise ValueError("entries must be finite numbers")
    return float(x)


def _weight_value(v):
    """A weight: a number (times identity), a diagonal list, or a matrix."""
    if isinstance(v, list | tuple) and v and isinstance(v[0], list | tuple):
        return _matrix(v)
    if isinstance(v, list | tuple):
        if not v:
            raise ValueError("must not be empty")
        return tuple(_finite(x) for x in v)
    return _finite(v)


def _positive_all(v):
    if v is not None and not all(x > 0 and math.isfinite(x) for x in v):
        raise ValueError("entries must be finite and > 0")
    return v


def _nonempty(v):
    if not v:
        raise ValueError("must not be empty")
    return v


Matrix = Annotated[tuple[tuple[float, ...], ...], BeforeValidator(_matrix)]
Weight = Annotated[float | tuple[float, ...] | tuple[tuple[float, ...], ...],
                   BeforeValidator(_weight_value)]
Vector = Annotated[Numbers, BeforeValidator(_nonempty)]


def weight_matrix(name: str, v, n: int) -> np.ndarray:
    """A weight matrix given as a matrix, a diagonal list or a scalar (times identity).

    Parameters
    ----------
    name : str
        The field, for the error (``controller.Q``).
    v : float, list or list of lists
        The value.
    n : int
        Its size.

    Returns
    -------
    ndarray (n, n)
    """
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise NeuroedgeError(f"{name} must be a number, a list or a matrix of numbers, got "
                             f"{v!r}") from None
    if not np.all(np.isfinite(arr)):
        raise NeuroedgeError(f"{name} contains NaN or inf")
    if arr.ndim == 0:
        return float(arr) * np.eye(n)
    if arr.ndim == 1:
        if arr.size != n:
            raise NeuroedgeError(f"{name} diagonal has {arr.size} entries, expected {n}")
        return np.diag(arr)
    if arr.shape != (n, n):
        raise NeuroedgeError(f"{name} has shape {arr.shape}, expected ({n}, {n})")
    return arr


@spec("simulation")
class SimulationSpec:
    """The scenario's ``[simulation]`` table."""

    dt: Number = param(doc="Control period (s).", gt=0)
    duration: Number = param(doc="Length of the run (s), at least ``dt``.", gt=0)
    cloud: Literal[CLOUD_MODES] = param(
        "model", "Where the cloud's teacher comes from: ``model`` (its reference trajectory on "
        "its model of the plant) or ``measured`` (u computed from the state the edge sends "
        "up).")

    def __post_init__(self):
        if self.duration < self.dt:
            raise NeuroedgeError(
                f"simulation.duration ({self.duration}) is shorter than dt ({self.dt})")


@spec("link")
class LinkSpec:
    """The schedule keys of the scenario's ``[link]`` table (the fault keys:
    :class:`~neuroedge.link.LinkFaults`)."""

    schedule: Annotated[str, BeforeValidator(_schedule)] = param(
        "seed", "``seed``, ``always``, ``gated``, ``cut:T``, ``teach:T`` or ``handover:T`` "
        "(:class:`~neuroedge.link.Schedule`). ``gated``: the teacher's u and the feedback at "
        "every step, the threshold check gating the learning only (no communication saved: "
        "it contradicts the seed's claim; the reading under which its figures reproduce).")
    first_steps: Integer = param(50, "Steps taught at the start (seed schedule).", ge=1)
    check_every: Integer = param(50, "Steps between two threshold checks.", ge=1)
    check: Literal[tuple(CHECKS)] = param(
        "predictive", "How a periodic check decides that the edge needs the teacher: ``seed`` "
        "(any ``|e_j| > e_th_j`` at the step checked, the seed's literal check) or "
        "``predictive`` (that, or the error extrapolated to the next check, or the sum of the "
        "signed errors of the checks since the edge was last taught exceeds ``check_sum`` x "
        "``e_th_j``); :data:`neuroedge.link.schedule.CHECKS`.")
    check_sum: Number = param(
        10.0, "Bound of the ``predictive`` check's sum, in units of ``e_th``.", gt=0)
    e_th: Annotated[tuple[float, ...], BeforeValidator(_thresholds)] = param(
        (0.1,), "Threshold of the check on ``|u - u_hat|``: one value, or one per input.")


@spec("network")
class NetworkConfig:
    """The key of the scenario's ``[network]`` table that is not a network parameter."""

    config: Literal[NETWORK_CONFIGS] = param(
        "manual", "``manual`` (the table's values) or ``auto`` (chosen by the cloud, "
        ":mod:`neuroedge.control.autoconfig`; the table's other keys except ``seed`` are "
        "ignored).")


@spec("plant")
class LTIPlantSpec:
    """``[plant]`` with ``kind = "lti"``: ``dx/dt = A x + B u``."""

    kind: Literal["lti"] = param("lti", "The plant's kind.")
    A: Matrix = param(doc="State matrix (n x n).")
    B: Matrix = param(doc="Input matrix (n x m).")
    x0: Vector = param(doc="Initial state (n entries).")

    def __post_init__(self):
        n = len(self.A)
        if len(self.A[0]) != n:
            raise NeuroedgeError(f"plant.A must be square, got shape ({n}, {len(self.A[0])})")
        if len(self.B) != n:
            raise NeuroedgeError(f"plant.B has shape ({len(self.B)}, {len(self.B[0])}), "
                                 f"expected ({n}, m): A has {n} rows")
        if len(self.x0) != n:
            raise NeuroedgeError(
                f"plant.x0 has length {len(self.x0)}, expected {n} (A has {n} rows)")

    @property
    def dims(self) -> tuple[int, int]:
        """``(n_states, n_inputs)``."""
        return len(self.A), len(self.B[0])


@spec("plant")
class CWPlantSpec:
    """``[plant]`` with ``kind = "cw"``: the Clohessy-Wiltshire chaser (seed section 4.2)."""

    kind: Literal["cw"] = param("cw", "The plant's kind.")
    x0: Vector = param(doc="Initial state ``[x, y, z, vx, vy, vz]`` (m, m/s).",
                       min_length=6, max_length=6)
    variant: Literal[CW_VARIANTS] = param(
        "hill", "``hill`` (the standard Hill equations) or ``seed-printed`` (the seed's "
        "printed matrix).")
    mu_earth_km3s2: Number = param(398600.0, "Earth's gravitational parameter (km^3/s^2).",
                                   gt=0)
    radius_km: Number = param(6771.0, "Orbit radius of the target (km).", gt=0)

    @property
    def dims(self) -> tuple[int, int]:
        """``(n_states, n_inputs)``."""
        return 6, 3


_Q = "State weight of the LQR: a number (times I), a diagonal list or an n x n matrix."
_R = "Input weight of the LQR: a number (times I), a diagonal list or an m x m matrix."


@spec("controller")
class LQRSpec:
    """``[controller]`` with ``kind = "lqr"``: ``u = -K x``."""

    kind: Literal["lqr"] = param("lqr", "The controller's kind.")
    Q: Weight = param(1.0, _Q)
    R: Weight = param(1.0, _R)


@spec("controller")
class CBFSpec:
    """``[controller]`` with ``kind = "cbf"``: the LQR through the CBF-QP safety filter that
    keeps the chaser outside every keep-out sphere."""

    kind: Literal["cbf"] = param("cbf", "The controller's kind.")
    Q: Weight = param(1.0, _Q)
    R: Weight = param(1.0, _R)
    alpha1: Number = param(0.12, "HOCBF rate (1/s).", gt=0)
    alpha2: Number = param(0.27, "HOCBF rate (1/s).", gt=0)
    margin: Number = param(0.0, "Added to every keep-out radius in the filter (m).", ge=0)
    u_max: Number | None = param(None, "Box bound on each input; None: unbounded.", gt=0)
    solver: Literal[SOLVERS] = param(
        "auto", "QP solver; ``closed-form``: the exact solution for one sphere; ``auto``: "
        "``closed-form`` for one sphere, ``osqp`` for more.")


@spec("controller")
class APFSpec:
    """``[controller]`` with ``kind = "apf"``: the LQR plus an artificial potential field (no
    guarantee)."""

    kind: Literal["apf"] = param("apf", "The controller's kind.")
    Q: Weight = param(1.0, _Q)
    R: Weight = param(1.0, _R)
    gain: Number = param(0.05, "Gain of the repulsive field.", ge=0)
    influence_radius: Number = param(10.0, "Distance beyond which the field is off (m).", gt=0)
    u_max: Number | None = param(None, "Box bound on each input; None: unbounded.", gt=0)


@spec("obstacles")
class ObstacleSpec:
    """One ``[[obstacles]]`` table: a keep-out sphere."""

    center: Vector = param(doc="Centre at t = 0 (m), 3 entries.", min_length=3, max_length=3)
    radius: Number = param(doc="Keep-out radius (m).", gt=0)
    velocity: Vector = param((0.0, 0.0, 0.0), "Velocity of the centre (m/s), 3 entries.",
                             min_length=3, max_length=3)
    motion: Literal[MOTIONS] = param(
        "linear", "``linear`` (constant velocity in the LVLH frame) or ``cw`` (free drift "
        "under the Hill equations).")


#: ``plant.kind -> spec`` of the scenario's ``[plant]``.
PLANT_SPECS: dict[str, type] = {"lti": LTIPlantSpec, "cw": CWPlantSpec}
#: ``controller.kind -> spec`` of the scenario's ``[controller]``.
CONTROLLER_SPECS: dict[str, type] = {"lqr": LQRSpec, "cbf": CBFSpec, "apf": APFSpec}
#: keys of plant kinds registered without a spec (:func:`neuroedge.sim.assembly.register_plant`)
EXTRA_PLANT_KEYS: dict[str, set[str]] = {}


def check_plant(table: dict):
    """Validate a ``[plant]`` table against its kind's declaration.

    Parameters
    ----------
    table : dict
        The table (``kind`` defaults to ``lti``).

    Returns
    -------
    LTIPlantSpec, CWPlantSpec or None
        The validated table (None for a registered kind without a declaration, whose keys
        only are checked).
    """
    if not isinstance(table, dict):
        raise NeuroedgeError("scenario section [plant] must be a table")
    kind = table.get("kind", "lti")
    if kind in EXTRA_PLANT_KEYS:
        for key in table:
            if key not in EXTRA_PLANT_KEYS[kind]:
                raise NeuroedgeError(f"unknown scenario key 'plant.{key}'")
        if "x0" not in table:
            raise NeuroedgeError("plant.x0 is required")
        return None
    if kind not in PLANT_SPECS:
        raise NeuroedgeError(
            f"plant.kind must be one of {tuple(PLANT_SPECS) + tuple(EXTRA_PLANT_KEYS)}, got "
            f"{kind!r}")
    return PLANT_SPECS[kind](**table)


def check_controller(table: dict, dims: tuple[int, int] | None = None):
    """Validate a ``[controller]`` table against its kind's declaration.

    Parameters
    ----------
    table : dict
        The table (``kind`` defaults to ``lqr``).
    dims : tuple of int, optional
        ``(n_states, n_inputs)`` of the plant: the sizes of ``Q`` and ``R`` are checked too.

    Returns
    -------
    LQRSpec, CBFSpec or APFSpec
    """
    if not isinstance(table, dict):
        raise NeuroedgeError("scenario section [controller] must be a table")
    kind = table.get("kind", "lqr")
    if kind not in CONTROLLER_SPECS:
        raise NeuroedgeError(
            f"controller.kind must be one of {tuple(CONTROLLER_SPECS)}, got {kind!r}")
    spec_cls = CONTROLLER_SPECS[kind]
    other = sorted(set(table) - spec_cls.field_names())
    if other:  # e.g. a cbf scenario's alpha1 left over by --set controller.kind=lqr
        others = [k for k, c in CONTROLLER_SPECS.items() if other[0] in c.field_names()]
        raise NeuroedgeError(
            f"unknown scenario key 'controller.{other[0]}' for controller.kind = {kind!r} (its "
            f"keys: {', '.join(sorted(spec_cls.field_names()))})"
            + (f"; it is a key of kind {' and '.join(repr(k) for k in others)}, kept by --set "
               f"(it merges into the scenario's table): to change the kind, copy the scenario "
               f"file, edit its [controller] and run it (neuroedge run FILE)"
               if others else ""))
    ctl = spec_cls(**table)
    if dims is not None:
        weight_matrix("controller.Q", ctl.Q, dims[0])
        weight_matrix("controller.R", ctl.R, dims[1])
    return ctl


def check_obstacles(obstacles) -> list:
    """Validate the ``[[obstacles]]`` tables.

    Parameters
    ----------
    obstacles : list of dict

    Returns
    -------
    list of ObstacleSpec
    """
    if not isinstance(obstacles, list):
        raise NeuroedgeError(
            f"obstacles must be a list of [[obstacles]] tables, got {obstacles!r}")
    out = []
    for i, ob in enumerate(obstacles):
        if not isinstance(ob, dict):
            raise NeuroedgeError(f"obstacles[{i}] must be a table")
        try:
            out.append(ObstacleSpec(**ob))
        except NeuroedgeError as exc:
            msg = str(exc).replace("'obstacles.", f"'obstacles[{i}].").replace(
                "obstacles.", f"obstacles[{i}].", 1)
            raise NeuroedgeError(msg) from None
    return out


@spec("teaching")
class TeachingParams:
    """The scenario's ``[teaching]`` table: how the cloud teaches the edge."""

    design: Literal[DESIGNS] = param(
        "live", "``live`` (taught on the plant as it runs), ``rehearsal`` (episodes in a "
        "simulated box first) or ``probe`` (a probing input added to the live run).")
    episodes: Integer = param(40, "Rehearsal: number of episodes.", ge=1)
    episode_duration: Number = param(60.0, "Rehearsal: length of one episode (s).", gt=0)
    sample_hz: Number = param(1.0, "Rehearsal: samples per second sent down the link.", gt=0)
    state_range: Numbers | None = param(
        None, "Rehearsal: initial states drawn uniformly in ``[-range_i, range_i]`` per state.")
    pause_after_jump: Number = param(
        3.0, "Rehearsal: learning is off for this long after the start of each episode (s).",
        ge=0)
    rehearsal_k: Number = param(0.0, "Rehearsal: feedback gain.", ge=0)
    rehearsal_eta: Number | None = param(
        None, "Rehearsal: learning rate (None: the network's eta).", ge=0)
    probe_amplitude: Number = param(
        0.5, "Probe: amplitude of the probing input, as a fraction of max |u| of the cloud's "
        "reference.", ge=0)
    probe_freqs: Numbers = param(
        (0.05, 0.13, 0.31), "Probe: frequencies (Hz) of the multisine, each component with a "
        "random phase.")


@spec("safety")
class SafetyParams:
    """The scenario's ``[safety]`` table: the edge monitor and the verdict's targets."""

    safe_mode: Literal[SAFE_MODES] = param(
        "linear", "What the edge applies after a monitor event when the link is down: "
        "``linear``, the state feedback ``u = -K x`` with the gain of the cloud's policy at the "
        "origin (sent at set-up), until a review of the monitor passes again; ``zero``, u = 0 "
        "to the run's end; ``hold``, the last u held to the run's end.")
    monitor: Flag = param(
        True, "Run the monitor (false: events are never raised; the verdict is still "
        "computed).")
    monitor_every: Integer = param(10, "Control steps between two reviews of the state.", ge=1)
    envelope_factor: Number = param(
        1.5, "``left-envelope`` when some ``|z_i|`` exceeds this multiple of the taught "
        "envelope.", gt=0)
    growth_factor: Number = param(
        4.0, "``growing`` when ``|z| > growth_factor * min |z|`` since autonomy began and "
        "``|z| > growth_floor * |env|``.", gt=0)
    growth_floor: Number = param(0.1, "See ``growth_factor``.", gt=0)
    max_deviation_rel: Number = param(
        0.05, "Target of the verdict ``ok``: maximum deviation of each state from the cloud's "
        "path (after the handover or cut, or over the run) as a fraction of its verdict scale "
        "(``safety.state_scale``).", gt=0)
    divergence_factor: Number = param(
        10.0, "``diverged`` when the deviation of some state exceeds this multiple of its "
        "verdict scale; the run ends there.", gt=0)
    state_scale: Annotated[Numbers | None, AfterValidator(_positive_all)] = param(
        None, "The verdict's scale of each state (its units): deviations are judged per state "
        "as ``|x_i - r_i| / s_i``. None: the cloud's nominal range of each state, floored at "
        "a tenth of its reach (docs/verdicts.md).")
