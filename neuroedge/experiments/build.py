"""Build the plant and the cloud controller a scenario describes."""

from __future__ import annotations

import numpy as np

from neuroedge.control import LQRController
from neuroedge.control.apf import PotentialFieldController
from neuroedge.control.cbf import CBFSafetyFilter
from neuroedge.control.obstacles import SphereObstacle
from neuroedge.control.sensor import ObstacleSensor, SensorParams
from neuroedge.control.shield import EdgeSensing, EdgeShield
from neuroedge.errors import NeuroedgeError
from neuroedge.plants import LTIPlant
from neuroedge.plants.cw import CWPlant, mean_motion

PLANT_KEYS = {
    "lti": {"kind", "A", "B", "x0"},
    "cw": {"kind", "x0", "variant", "mu_earth_km3s2", "radius_km"},
}
CONTROLLER_KEYS = {
    "lqr": {"kind", "Q", "R"},
    "cbf": {"kind", "Q", "R", "alpha1", "alpha2", "margin", "u_max", "solver"},
    "apf": {"kind", "Q", "R", "gain", "influence_radius", "u_max"},
}
OBSTACLE_KEYS = {"center", "radius", "velocity", "motion"}


def _check_keys(section: str, d: dict, allowed: set[str]) -> None:
    for key in d:
        if key not in allowed:
            raise NeuroedgeError(f"unknown scenario key '{section}.{key}'")


def _weight(name: str, v, n: int) -> np.ndarray:
    """A weight matrix given as a matrix, a diagonal list or a scalar (times identity)."""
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


def build_plant(plant: dict, dt: float) -> LTIPlant:
    """The plant of a scenario's ``[plant]`` table (the cloud's model is the same system)."""
    kind = plant.get("kind", "lti")
    if kind not in PLANT_KEYS:
        raise NeuroedgeError(f"plant.kind must be one of {tuple(PLANT_KEYS)}, got {kind!r}")
    _check_keys("plant", plant, PLANT_KEYS[kind])
    if kind == "cw":
        n = mean_motion(plant.get("mu_earth_km3s2", 398600.0), plant.get("radius_km", 6771.0))
        return CWPlant(dt=dt, x0=plant["x0"], n=n, variant=plant.get("variant", "hill"))
    for req in ("A", "B"):
        if req not in plant:
            raise NeuroedgeError(f"plant.{req} is required for kind 'lti'")
    return LTIPlant(plant["A"], plant["B"], dt=dt, x0=plant["x0"])


def build_obstacles(obstacles: list, plant) -> list[SphereObstacle]:
    """The scenario's ``[[obstacles]]``: keep-out spheres (static, linear or CW drift)."""
    out = []
    for i, ob in enumerate(obstacles):
        if not isinstance(ob, dict):
            raise NeuroedgeError(f"obstacles[{i}] must be a table")
        for key in ob:
            if key not in OBSTACLE_KEYS:
                raise NeuroedgeError(f"unknown scenario key 'obstacles[{i}].{key}'")
        for req in ("center", "radius"):
            if req not in ob:
                raise NeuroedgeError(f"obstacles[{i}].{req} is required")
        try:
            out.append(SphereObstacle(ob["center"], ob["radius"], ob.get("velocity", (0, 0, 0)),
                                      ob.get("motion", "linear"), getattr(plant, "n", None)))
        except NeuroedgeError as exc:
            raise NeuroedgeError(f"obstacles[{i}]: {exc}") from None
    return out


def build_controller(controller: dict, plant: LTIPlant, obstacles=()):
    """The cloud's ``policy(x, t)`` of a scenario's ``[controller]`` table.

    ``lqr``: ``u = -K x``. ``cbf``: LQR nominal through the CBF-QP safety filter that keeps the
    chaser outside every keep-out sphere (the filter's sphere is ``radius + margin``). ``apf``:
    LQR plus an artificial potential field (no guarantee).
    """
    kind = controller.get("kind", "lqr")
    if kind not in CONTROLLER_KEYS:
        raise NeuroedgeError(
            f"controller.kind must be one of {tuple(CONTROLLER_KEYS)}, got {kind!r}"
        )
    _check_keys("controller", controller, CONTROLLER_KEYS[kind])
    n, m = plant.n_states, plant.n_inputs
    Q = _weight("controller.Q", controller.get("Q", 1.0), n)
    R = _weight("controller.R", controller.get("R", 1.0), m)
    lqr = LQRController(plant.A, plant.B, Q, R)
    if kind == "lqr":
        return lqr
    if not obstacles:
        raise NeuroedgeError(f"controller.kind = {kind!r} needs at least one [[obstacles]]")
    try:
        if kind == "cbf":
            return CBFSafetyFilter(
                lqr, list(obstacles), plant.A, plant.B, plant.dt,
                alpha1=controller.get("alpha1", 0.12), alpha2=controller.get("alpha2", 0.27),
                u_max=controller.get("u_max"), solver=controller.get("solver", "osqp"),
                margin=controller.get("margin", 0.0),
            )
        return PotentialFieldController(
            lqr, list(obstacles), gain=controller.get("gain", 0.05),
            influence_radius=controller.get("influence_radius", 10.0),
            u_max=controller.get("u_max"),
        )
    except NeuroedgeError as exc:
        raise NeuroedgeError(f"controller: {exc}") from None


def build_sensing(scn, model, obstacles, seed: int) -> EdgeSensing | None:
    """The edge's obstacle sensing of a scenario (``[sensor]``, ``[shield]``), or None.

    The sensor samples the true ``obstacles``; the shield filters the edge's output with the
    chaser's own dynamics (``model.A``, ``model.B``). No ``[shield]`` table (or
    ``shield.enabled = false``): None, the edge's output goes to the plant as it is.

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
    EdgeSafety or None
    """
    if scn.shield is None or not scn.shield.enabled:
        return None
    sensor = ObstacleSensor(scn.sensor or SensorParams(), obstacles, scn.dt, seed)
    try:
        shield = EdgeShield(scn.shield, model.A, model.B, scn.dt)
    except NeuroedgeError as exc:
        raise NeuroedgeError(f"shield: {exc}") from None
    return EdgeSensing(sensor, shield)
