"""Scenario -> System: the one wiring of a run (plant, obstacles, cloud policy, cloud service).

Every caller (the runner, the studies, the peers, the benchmarks) builds its runs through
:func:`assemble`; nothing else turns a scenario's tables into objects. Plants and controllers
are found by their ``kind`` in a registry (:data:`PLANTS`, :data:`CONTROLLERS`), so a new kind
is one function registered with :func:`register_plant` / :func:`register_controller`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from neuroedge._checks import as_vector
from neuroedge.config.scenario import Scenario
from neuroedge.config.specs import (
    EXTRA_PLANT_KEYS,
    CWPlantSpec,
    LTIPlantSpec,
    TeachingParams,
    check_controller,
    check_obstacles,
    check_plant,
    weight_matrix,
)
from neuroedge.control import LQRController
from neuroedge.control.apf import PotentialFieldController
from neuroedge.control.autoconfig import autoconfigure, config_floats
from neuroedge.control.cbf import CBFSafetyFilter
from neuroedge.control.obstacles import SphereObstacle
from neuroedge.control.sensor import ObstacleSensor, SensorParams
from neuroedge.control.shield import EdgeSensing, EdgeShield
from neuroedge.errors import BuildError, NeuroedgeError
from neuroedge.link.cloud import CloudService
from neuroedge.plants import LTIPlant
from neuroedge.plants.cw import CWPlant, mean_motion
from neuroedge.sim.avoidance import augmented_params
from neuroedge.snn import NetworkParams


def _cw_plant(plant: dict, dt: float) -> CWPlant:
    p = CWPlantSpec(**plant)
    return CWPlant(dt=dt, x0=p.x0, n=mean_motion(p.mu_earth_km3s2, p.radius_km),
                   variant=p.variant)


def _lti_plant(plant: dict, dt: float) -> LTIPlant:
    p = LTIPlantSpec(**plant)
    return LTIPlant(p.A, p.B, dt=dt, x0=p.x0)


#: ``kind -> builder(table, dt)`` of the scenario's ``[plant]``.
PLANTS: dict[str, Callable] = {"lti": _lti_plant, "cw": _cw_plant}


def register_plant(kind: str, builder: Callable, keys: set[str]) -> None:
    """Register a plant kind for scenario files.

    Parameters
    ----------
    kind : str
        The value of ``plant.kind`` that selects it.
    builder : callable
        ``builder(table, dt) -> plant``.
    keys : set of str
        The keys its ``[plant]`` table may hold (``kind`` and ``x0`` are added); checked when
        a scenario loads.
    """
    PLANTS[kind] = builder
    EXTRA_PLANT_KEYS[kind] = set(keys) | {"kind", "x0"}


def free_kinds(*kinds: str) -> None:
    """Unregister plant kinds added by :func:`register_plant`.

    Parameters
    ----------
    *kinds : str
        The kinds to remove (the built-in ``lti`` and ``cw`` stay).
    """
    for kind in kinds:
        if kind not in ("lti", "cw"):
            PLANTS.pop(kind, None)
            EXTRA_PLANT_KEYS.pop(kind, None)


def build_plant(plant: dict, dt: float) -> LTIPlant:
    """The plant of a scenario's ``[plant]`` table.

    Parameters
    ----------
    plant : dict
        The ``[plant]`` table (``kind`` selects the builder, default ``lti``).
    dt : float
        Control period (s).

    Returns
    -------
    LTIPlant
        The plant (a :class:`~neuroedge.plants.cw.CWPlant` for ``kind = "cw"``).
    """
    check_plant(plant)
    return PLANTS[plant.get("kind", "lti")](plant, dt)


def obstacle_warnings(obstacles, x0) -> list[str]:
    """What a run's keep-out spheres make impossible from the start: a plant starting inside
    one, or a static one around the origin (where an LQR steers the plant: it cannot arrive
    without entering, and a cloud that avoids it misses the target as far as the edge does).

    Parameters
    ----------
    obstacles : list of SphereObstacle
    x0 : ndarray
        The plant's start state (its first 3 entries a position).

    Returns
    -------
    list of str
    """
    out = []
    for i, ob in enumerate(obstacles):
        where = f"keep-out sphere {i} (centre {ob.position(0.0).tolist()}, radius {ob.radius:g})"
        if np.linalg.norm(np.asarray(x0[:3], dtype=float) - ob.position(0.0)) < ob.radius:
            out.append(f"the plant starts inside {where}")
        static = not np.any(ob.velocity) and (ob.motion == "linear" or not np.any(ob.center))
        if static and np.linalg.norm(ob.center) < ob.radius:
            out.append(f"{where} contains the origin, where the LQR steers the plant: the "
                       "target cannot be reached without entering it")
    return out


#: what :func:`assemble` needs of a plant object (``reset()`` only to run it again)
PLANT_PROTOCOL = ("state", "step", "n_states", "n_inputs", "dt")


def check_plant_object(plant) -> None:
    """A plant object has what :func:`assemble` needs (:data:`PLANT_PROTOCOL`), or a one-line
    error naming what it lacks.

    Parameters
    ----------
    plant : object
    """
    missing = [a for a in PLANT_PROTOCOL if not hasattr(plant, a)]
    if missing:
        raise BuildError(f"the plant ({type(plant).__name__}) has no {', '.join(missing)}: "
                             f"a plant is an object with {', '.join(PLANT_PROTOCOL)}")


def build_obstacles(obstacles: list, plant) -> list[SphereObstacle]:
    """The scenario's ``[[obstacles]]``: keep-out spheres (static, linear or CW drift).

    Parameters
    ----------
    obstacles : list of dict
        The ``[[obstacles]]`` tables.
    plant : LTIPlant
        The cloud's model (its mean motion ``n`` drives ``motion = "cw"``).

    Returns
    -------
    list of SphereObstacle
    """
    checked = check_obstacles(obstacles)
    n = getattr(plant, "n_states", None)
    if checked and n is not None and n < 3:  # a 1-state plant read as (x, x, x), a 2-state
        # one failed at the end of the run in the metrics' broadcast
        raise NeuroedgeError(
            f"[[obstacles]] are keep-out spheres around a 3-D position (the state's first 3 "
            f"entries); the plant has {n} state(s)")
    return [SphereObstacle(ob.center, ob.radius, ob.velocity, ob.motion, getattr(plant, "n", None))
            for ob in checked]


def build_controller(controller: dict, plant: LTIPlant, obstacles=()):
    """The cloud's ``policy(x, t)`` of a scenario's ``[controller]`` table.

    ``lqr``: ``u = -K x``. ``cbf``: LQR nominal through the CBF-QP safety filter that keeps the
    chaser outside every keep-out sphere (the filter's sphere is ``radius + margin``). ``apf``:
    LQR plus an artificial potential field (no guarantee).

    Parameters
    ----------
    controller : dict
        The ``[controller]`` table (validated by
        :func:`neuroedge.config.specs.check_controller`).
    plant : LTIPlant
        The cloud's model of the plant.
    obstacles : sequence of SphereObstacle
        Needed by ``cbf`` and ``apf``.

    Returns
    -------
    callable
        ``u = policy(x, t)``.
    """
    kind = controller.get("kind", "lqr")
    n, m = plant.n_states, plant.n_inputs
    try:
        ctl = check_controller(controller, (n, m))
        Q = weight_matrix("controller.Q", ctl.Q, n)
        R = weight_matrix("controller.R", ctl.R, m)
    except NeuroedgeError as exc:  # a size follows the model, which may not be the TOML's
        if "shape" not in str(exc) and "entries" not in str(exc):
            raise
        raise BuildError(f"{exc} (the cloud's model has {n} state(s) and {m} input(s))"
                             ) from None
    lqr = LQRController(plant.A, plant.B, Q, R)
    if kind == "lqr":
        return lqr
    if not obstacles:
        raise NeuroedgeError(f"controller.kind = {kind!r} needs at least one [[obstacles]]")
    if kind == "apf" and (n < 3 or m != 3):  # its repulsion is an acceleration in 3-D
        raise NeuroedgeError(
            f"controller.kind = 'apf' pushes a 3-D position (the state's first 3 entries) with "
            f"3 inputs; the cloud's model has {n} state(s) and {m} input(s)")
    try:
        if kind == "cbf":
            return CBFSafetyFilter(
                lqr, list(obstacles), plant.A, plant.B, plant.dt, alpha1=ctl.alpha1,
                alpha2=ctl.alpha2, u_max=ctl.u_max, solver=ctl.solver, margin=ctl.margin)
        return PotentialFieldController(
            lqr, list(obstacles), gain=ctl.gain, influence_radius=ctl.influence_radius,
            u_max=ctl.u_max)
    except NeuroedgeError as exc:
        raise type(exc)(f"controller: {exc}") from None  # its kind kept


def build_sensing(scn, model, obstacles, seed: int) -> EdgeSensing | None:
    """The edge's obstacle sensing of a scenario (``[sensor]``, ``[shield]``), or None.

    The sensor samples the true ``obstacles``; the shield filters the edge's output with the
    chaser's own dynamics (``model.A``, ``model.B``); ``sensor.features`` feeds the network's
    basis the obstacle-relative features (learned avoidance, :mod:`neuroedge.sim.avoidance`).
    Neither a shield (``[shield]`` with ``enabled = true``) nor features: None, the edge's
    output goes to the plant as it is.

    Parameters
    ----------
    scn : Scenario
        Its ``sensor`` (default :class:`~neuroedge.control.sensor.SensorParams` when absent)
        and ``shield``.
    model : LTIPlant
        The chaser's dynamics known on board (``A``, ``B``).
    obstacles : list of SphereObstacle
        The true obstacles the sensor samples.
    seed : int
        Seed of the sensor noise.

    Returns
    -------
    EdgeSensing or None
    """
    sp = scn.sensor or SensorParams()
    shield_on = scn.shield is not None and scn.shield.enabled
    if not shield_on and not sp.features:
        return None
    sensor = ObstacleSensor(sp, obstacles, scn.dt, seed)
    shield = None
    if shield_on:
        try:
            shield = EdgeShield(scn.shield, model.A, model.B, scn.dt)
        except NeuroedgeError as exc:
            raise type(exc)(f"shield: {exc}") from None
    feats = (sp.feature_length_m, sp.feature_vel_mps) if sp.features else None
    return EdgeSensing(sensor, shield, feats)


@dataclass
class System:
    """Everything one run is made of, wired from a scenario.

    Attributes
    ----------
    scenario : Scenario
    plant : Plant
        The plant the edge drives.
    cloud_model : LTIPlant
        The cloud's model of the plant (its reference trajectory and its policy's model).
    obstacles : list of SphereObstacle
    policy : callable
        The cloud's ``u = policy(x, t)``.
    cloud : CloudService
        The cloud's side of the link (teacher and reference).
    x0 : ndarray
        The plant's initial state.
    e_th : ndarray
        Per-input thresholds of the periodic check.
    custom_controller : bool
        True when the policy came from the caller, not from the scenario.
    interaction_window : tuple of float or None
        ``(t_start, t_end)`` (s) in which the cloud's avoidance acted on its reference
        trajectory (read right after the reference is computed, before any rehearsal episode
        runs the policy again); None for policies that do not report one.
    network : NetworkParams
        The edge network's parameters (the scenario's, or chosen by the cloud).
    teaching : TeachingParams
        The teaching design (the scenario's, or chosen by the cloud).
    network_config : dict or None
        What the cloud chose with ``network.config = "auto"`` (None: manual).
    cloud_mode : {"model", "measured"}
        Where the cloud's teacher comes from.
    sensing : EdgeSensing or None
        The edge's obstacle sensor and shield (``[sensor]``, ``[shield]``).
    """

    scenario: Scenario
    plant: object
    cloud_model: object
    obstacles: list
    policy: Callable
    cloud: CloudService
    x0: np.ndarray
    e_th: np.ndarray
    custom_controller: bool = False
    interaction_window: tuple | None = None
    network: NetworkParams | None = None
    teaching: TeachingParams | None = None
    network_config: dict | None = None
    cloud_mode: str = "model"
    sensing: EdgeSensing | None = None

    @property
    def n_inputs(self) -> int:
        """Control dimension ``m``."""
        return int(self.plant.n_inputs)

    @property
    def n_states(self) -> int:
        """Plant state dimension."""
        return int(self.plant.n_states)


def check_policy(policy) -> None:
    """Your own controller must be a callable ``u = policy(x, t)``. It is not called here (a
    controller may keep state): each call it gets is checked where it is made
    (:func:`neuroedge.link.cloud.controller_u`: the cloud's reference, and the configuration
    by the cloud under ``network.config = "auto"``).

    Parameters
    ----------
    policy : object

    Raises
    ------
    NeuroedgeError
        Not callable.
    """
    if not callable(policy):
        raise NeuroedgeError(f"controller must be a callable u = policy(x, t), got "
                             f"{type(policy).__name__}")


def check_sampled_lqr(policy, Ad: np.ndarray, Bd: np.ndarray, dt: float) -> None:
    """The cloud's policy must stabilise its model at the control step: a gain designed in
    continuous time and applied once per ``dt`` (zero-order hold) can be too fast for ``dt``,
    and the sampled loop ``Ad - Bd K`` is then unstable; the cloud's own path grows, and every
    run against it would be judged against a diverging teacher. ``K`` is an LQR's own gain,
    and for any other policy (a callable of yours too) its gain at the origin by central
    differences (:func:`neuroedge.control.autoconfig.policy_gain`; a safety filter's nominal
    policy: the filter acts near obstacles only). A one-line error names the spectral radius
    and the remedies.

    Parameters
    ----------
    policy : callable
    Ad, Bd : ndarray
        The cloud's model at ``dt``.
    dt : float

    Raises
    ------
    NeuroedgeError
        The sampled loop has spectral radius >= 1.
    """
    from neuroedge.control.autoconfig import policy_gain

    n, m = Bd.shape
    while callable(getattr(policy, "nominal", None)):  # a safety filter: its nominal policy
        policy = policy.nominal
    key = getattr(policy, "reference_key", None)
    if isinstance(policy, LQRController):
        if key is None or key() is None:
            return
        K, what = policy.K, "LQR"
        if K.shape != (m, n):
            return  # a gain for another model: the reference's own checks name the mismatch
    else:
        with np.errstate(all="ignore"):
            K = policy_gain(policy, n, m, np.ones(n))
        what = "policy (its gain at the origin, by central differences)"
        if not np.all(np.isfinite(K)):
            return  # a u that is not finite: the cloud's own check names it at its step
    rho = float(np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K)))) if n else 0.0
    if not rho < 1.0:
        raise NeuroedgeError(
            f"the cloud's {what} does not stabilise its model at simulation.dt = {dt:g}: the "
            f"sampled loop Ad - Bd K has spectral radius {rho:.4g} >= 1 (a gain designed "
            f"in continuous time, largest |K| {np.max(np.abs(K)):.4g}, too fast or too weak "
            "for this step); use a smaller simulation.dt or another gain (for an LQR a larger "
            "controller.R, or a gain designed for the sampled plant)")


def assemble(scn: Scenario, *, plant=None, controller=None, cloud_model=None,
             cloud_reference=None) -> System:
    """Wire a scenario into a :class:`System`.

    Parameters
    ----------
    scn : Scenario
        A validated scenario.
    plant : Plant, optional
        Your own plant (default: the scenario's ``[plant]``).
    controller : callable, optional
        Your own cloud controller ``u = policy(x, t)`` (default: the scenario's).
    cloud_model : LTIPlant, optional
        The cloud's model of the plant (default: ``plant`` when it is LTI, else the scenario's
        ``[plant]``).
    cloud_reference : CloudReference, optional
        The cloud's reference as another run computed it: used when it is this cloud's
        (checked; :class:`~neuroedge.link.cloud.CloudService` ``shared=``).

    Returns
    -------
    System
    """
    dt, n_steps = scn.dt, scn.n_steps
    if plant is None:
        plant = build_plant(scn.plant, dt)
    check_plant_object(plant)
    if not np.all(np.isfinite(np.asarray(plant.state, dtype=float))):
        raise NeuroedgeError("the plant's initial state contains NaN or inf")
    if abs(float(plant.dt) - dt) > 1e-12:
        raise BuildError(f"plant.dt ({plant.dt}) differs from simulation.dt ({dt})")
    if cloud_model is None:
        if not hasattr(plant, "Ad"):
            raise NeuroedgeError(
                "your plant is not LTI (no Ad, Bd): pass cloud_model=, the cloud's model of it "
                "(an LTIPlant, e.g. its linearisation); the cloud cannot compute u without one")
        cloud_model = plant
    elif hasattr(cloud_model, "dt") and abs(float(cloud_model.dt) - dt) > 1e-12:
        raise NeuroedgeError(
            f"cloud_model.dt ({cloud_model.dt}) differs from simulation.dt ({dt}): the cloud's "
            "model must be discretised at the control step")
    if not (hasattr(cloud_model, "Ad") and hasattr(cloud_model, "Bd")):
        raise BuildError(f"cloud_model must be an LTI model with Ad and Bd (an LTIPlant), "
                             f"got {type(cloud_model).__name__}")
    Bd = np.asarray(cloud_model.Bd)
    if Bd.shape != (int(plant.n_states), int(plant.n_inputs)):
        raise NeuroedgeError(
            f"the plant has {plant.n_states} state(s) and {plant.n_inputs} input(s), its cloud "
            f"model {Bd.shape[0]} and {Bd.shape[1]}")
    obstacles = build_obstacles(scn.obstacles, cloud_model)
    policy = controller if controller is not None else build_controller(
        scn.controller, cloud_model, obstacles)
    if controller is not None:
        check_policy(controller)
    check_sampled_lqr(policy, cloud_model.Ad, cloud_model.Bd, dt)
    x0 = as_vector("x0", plant.state, plant.n_states).copy()
    m = plant.n_inputs
    e_th = np.asarray(scn.e_th if len(scn.e_th) == m else scn.e_th * m, dtype=float)
    if e_th.size != m:
        raise NeuroedgeError(f"link.e_th has {len(scn.e_th)} entries, the plant has {m} inputs")
    net_params, tp, net_config, cloud_mode = scn.network, scn.teaching, None, scn.cloud
    if scn.network_config == "auto":
        net_params, tp, net_config = auto_params(scn, cloud_model, policy, x0,
                                                 model_only=cloud_model is not plant)
        cloud_mode = net_config["cloud"]
    cloud = CloudService(policy, cloud_model.Ad, cloud_model.Bd, x0, dt, n_steps, cloud_mode,
                         shared=cloud_reference)
    if not np.all(np.isfinite(cloud.x_ref)):
        bad = int(np.argmax(~np.all(np.isfinite(cloud.x_ref), axis=1)))
        raise NeuroedgeError(
            f"the cloud's own closed loop on its model becomes NaN or inf at t={bad * dt:g}: "
            "the controller does not keep the cloud's model finite")
    window = policy.interaction_window() if hasattr(policy, "interaction_window") else None
    sensing = build_sensing(scn, cloud_model, obstacles, scn.network.seed)
    if sensing is not None and sensing.n_features:
        # learned avoidance: the basis input is x, then the obstacle features
        net_params = augmented_params(net_params, plant.n_states)
    return System(scn, plant, cloud_model, obstacles, policy, cloud, x0, e_th,
                  custom_controller=controller is not None, interaction_window=window,
                  network=net_params, teaching=tp, network_config=net_config,
                  cloud_mode=cloud_mode, sensing=sensing)


def params_from_config(cfg: dict):
    """The network and teaching parameters of a chosen configuration (its ``network`` and
    ``teaching`` tables, as :func:`autoconfigure` returns them or a CONFIG message carries
    them).

    Parameters
    ----------
    cfg : dict

    Returns
    -------
    NetworkParams, TeachingParams
    """
    net = cfg["network"]
    params = NetworkParams(**{**net, "k_anneal": tuple(net["k_anneal"]),
                              "state_scale": tuple(net["state_scale"])})
    teach = dict(cfg["teaching"])
    if "state_range" in teach:
        teach["state_range"] = tuple(teach["state_range"])
    return params, TeachingParams(**teach)


EDGE_KEYS = ("seed", "integrator", "silence", "silence_at")
"""The ``[network]`` keys a scenario with ``network.config = "auto"`` still sets: the edge's own
(its seed, how it integrates its network, its faults), not chosen by the cloud."""


def with_edge_keys(params, scn: Scenario):
    """``params`` (the cloud's choice) with the scenario's edge-own settings (:data:`EDGE_KEYS`
    beyond the seed, which the choice already carries): the integrator; the faults are read
    from ``scn.network`` where they strike.

    Parameters
    ----------
    params : NetworkParams
    scn : Scenario

    Returns
    -------
    NetworkParams
    """
    if params.integrator == scn.network.integrator:
        return params
    return dataclasses.replace(params, integrator=scn.network.integrator)


def auto_params(scn: Scenario, cloud_model, policy, x0, model_only: bool = False):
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
    model_only : bool
        The cloud has only a model of the plant (a ``cloud_model`` was given beside it).

    Returns
    -------
    NetworkParams, TeachingParams, dict
        The parameters and the ``network_config`` record for ``summary.json``.
    """
    deadline = scn.schedule.cut_time if math.isfinite(scn.schedule.cut_time) else scn.duration
    cfg = autoconfigure(cloud_model.A, cloud_model.B, scn.dt, policy, x0,
                        duration=scn.duration, deadline=deadline, seed=scn.network.seed)
    params, tp = params_from_config(cfg)
    params = with_edge_keys(params, scn)
    given = set(scn.raw.get("network", {})) - {"config", *EDGE_KEYS}
    # the edge learns a feedback law u(x): an open-loop teacher (the cloud's own trajectory)
    # cannot hold an unstable plant, and on a plant that is not the cloud's model it pairs u
    # with states the plant is not in. Then the cloud computes u from the measured state sent
    # up (simulation.cloud = "measured").
    cloud = ("measured" if cfg["derived"]["open_loop_unstable"] or model_only
             else scn.cloud)
    # the CONFIG message also carries the linear fallback's gain (m x nx floats)
    n_gain = np.size(cloud_model.B) if scn.safety.safe_mode == "linear" else 0
    record = {"mode": "auto", "cloud": cloud, **cfg,
              "setup_floats": config_floats(cfg) + int(n_gain),
              "ignored_network_keys": sorted(given)}
    if scn.raw.get("teaching"):
        record["ignored_teaching_keys"] = sorted(scn.raw["teaching"])
    return params, tp, record
