"""Build the plant and the cloud controller a scenario describes."""

from __future__ import annotations

import numpy as np

from neuroedge.control import LQRController
from neuroedge.errors import NeuroedgeError
from neuroedge.plants import LTIPlant

PLANT_KEYS = {"lti": {"kind", "A", "B", "x0"}}
CONTROLLER_KEYS = {"lqr": {"kind", "Q", "R"}}


def _check_keys(section: str, d: dict, allowed: set[str]) -> None:
    for key in d:
        if key not in allowed:
            raise NeuroedgeError(f"unknown scenario key '{section}.{key}'")


def _weight(name: str, v, n: int) -> np.ndarray:
    """A weight matrix given as a matrix, a diagonal list or a scalar (times identity)."""
    arr = np.asarray(v, dtype=float)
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
    for req in ("A", "B"):
        if req not in plant:
            raise NeuroedgeError(f"plant.{req} is required for kind 'lti'")
    return LTIPlant(plant["A"], plant["B"], dt=dt, x0=plant["x0"])


def build_controller(controller: dict, plant: LTIPlant):
    """The cloud's ``policy(x, t)`` of a scenario's ``[controller]`` table."""
    kind = controller.get("kind", "lqr")
    if kind not in CONTROLLER_KEYS:
        raise NeuroedgeError(
            f"controller.kind must be one of {tuple(CONTROLLER_KEYS)}, got {kind!r}"
        )
    _check_keys("controller", controller, CONTROLLER_KEYS[kind])
    n, m = plant.n_states, plant.n_inputs
    Q = _weight("controller.Q", controller.get("Q", 1.0), n)
    R = _weight("controller.R", controller.get("R", 1.0), m)
    return LQRController(plant.A, plant.B, Q, R)
