"""Scenarios are data: TOML files validated on load, every error naming the field."""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from neuroedge.config.specs import SafetyParams, TeachingParams
from neuroedge.control.sensor import SensorParams
from neuroedge.control.shield import ShieldParams
from neuroedge.energy import EnergyModel
from neuroedge.errors import NeuroedgeError
from neuroedge.link import LinkFaults, LinkParams, Schedule
from neuroedge.link.cloud import CLOUD_MODES
from neuroedge.snn import NetworkParams

NETWORK_CONFIGS = ("manual", "auto")
"""``network.config``: ``manual`` (the table's values) or ``auto`` (chosen by the cloud,
:mod:`neuroedge.control.autoconfig`; the table's other keys except ``seed`` are ignored)."""

SECTIONS = {
    "name": None,
    "description": None,
    "plant": None,  # keys checked by the plant builder
    "controller": None,  # keys checked by the controller builder
    "simulation": {"dt", "duration", "cloud"},
    "network": NetworkParams.field_names() | {"config"},
    "link": {"schedule", "first_steps", "check_every", "check", "check_sum", "e_th", "loss",
             "latency_steps", "outages"} | LinkParams.field_names(),
    "energy": set(EnergyModel.__dataclass_fields__),
    "obstacles": None,
    "teaching": TeachingParams.field_names(),
    "safety": SafetyParams.field_names(),
    "sensor": SensorParams.field_names(),
    "shield": ShieldParams.field_names(),
}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``raw`` is the merged TOML it was built from."""

    name: str
    description: str
    plant: dict
    controller: dict
    dt: float
    duration: float
    cloud: str
    network: NetworkParams
    schedule: Schedule
    e_th: tuple[float, ...]
    faults: LinkFaults
    energy: EnergyModel
    obstacles: list = field(default_factory=list)
    teaching: TeachingParams = field(default_factory=TeachingParams)
    safety: SafetyParams = field(default_factory=SafetyParams)
    sensor: SensorParams | None = None  # the edge's obstacle sensor ([sensor]; None: none)
    shield: ShieldParams | None = None  # the edge shield ([shield]; None: none)
    network_config: str = "manual"
    link: LinkParams = field(default_factory=LinkParams)
    raw: dict = field(default_factory=dict, repr=False)

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """A new scenario with dotted keys (``network.k``) replaced; validated again."""
        return from_dict(apply_overrides(self.raw, overrides))


def builtin_names() -> list[str]:
    files = resources.files("neuroedge.config") / "scenarios"
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def _read_toml(text: str, where: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise NeuroedgeError(f"{where}: malformed TOML: {exc}") from None


def load_scenario(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a built-in scenario by name (``linear``) or a TOML file by path, then validate.

    Parameters
    ----------
    name_or_path : str or Path
    overrides : dict, optional
        Dotted keys to replace, e.g. ``{"network.N": 50, "link.schedule": "always"}``.
    """
    p = Path(name_or_path)
    names = builtin_names()
    if p.suffix == ".toml" or (str(name_or_path) not in names and p.exists()):
        if not p.is_file():
            raise NeuroedgeError(f"scenario file {str(p)!r} does not exist")
        raw = _read_toml(p.read_text(), str(p))
    else:
        if str(name_or_path) not in names:
            raise NeuroedgeError(
                f"unknown scenario {str(name_or_path)!r}; built-in: {', '.join(names)}"
            )
        f = resources.files("neuroedge.config") / "scenarios" / f"{name_or_path}.toml"
        raw = _read_toml(f.read_text(), f"scenario {name_or_path}")
    if overrides:
        raw = apply_overrides(raw, overrides)
    return from_dict(raw)


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (``3``, ``1e-3``, ``[1, 2]``, ``true``) or a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_set(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        if "=" not in item:
            raise NeuroedgeError(f"--set expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v.strip())
    return out


def apply_overrides(raw: dict, overrides: dict[str, Any]) -> dict:
    raw = copy.deepcopy(raw)
    for key, value in overrides.items():
        parts = key.split(".")
        if parts[0] not in SECTIONS:
            raise NeuroedgeError(f"unknown scenario key {key!r}")
        d = raw
        for p in parts[:-1]:
            d = d.setdefault(p, {})
            if not isinstance(d, dict):
                raise NeuroedgeError(f"scenario key {key!r}: {p!r} is not a section")
        d[parts[-1]] = value
    return raw


def _number(sec: str, key: str, v, *, positive=False, integer=False) -> float:
    ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
    if integer:
        ok = ok and float(v).is_integer()
    if not ok or (positive and v <= 0):
        what = "an integer" if integer else "a number"
        raise NeuroedgeError(f"{sec}.{key} must be {what}{' > 0' if positive else ''}, got {v!r}")
    return int(v) if integer else float(v)


def from_dict(raw: dict) -> Scenario:
    """Validate a scenario dictionary (as read from TOML)."""
    for key, value in raw.items():
        if key not in SECTIONS:
            raise NeuroedgeError(f"unknown scenario key {key!r}")
        allowed = SECTIONS[key]
        if allowed is not None:
            if not isinstance(value, dict):
                raise NeuroedgeError(f"scenario section [{key}] must be a table")
            for sub in value:
                if sub not in allowed:
                    raise NeuroedgeError(f"unknown scenario key '{key}.{sub}'")
    for req in ("name", "plant", "controller", "simulation", "network", "link"):
        if req not in raw:
            raise NeuroedgeError(f"scenario is missing [{req}]" if req != "name" else
                                 "scenario is missing 'name'")
    sim = raw["simulation"]
    for req in ("dt", "duration"):
        if req not in sim:
            raise NeuroedgeError(f"simulation.{req} is required")
    dt = _number("simulation", "dt", sim["dt"], positive=True)
    duration = _number("simulation", "duration", sim["duration"], positive=True)
    if duration < dt:
        raise NeuroedgeError(f"simulation.duration ({duration}) is shorter than dt ({dt})")
    cloud = sim.get("cloud", "model")
    if cloud not in CLOUD_MODES:
        raise NeuroedgeError(f"simulation.cloud must be one of {CLOUD_MODES}, got {cloud!r}")

    net_table = dict(raw["network"])
    network_config = net_table.pop("config", "manual")
    if network_config not in NETWORK_CONFIGS:
        raise NeuroedgeError(
            f"network.config must be one of {NETWORK_CONFIGS}, got {network_config!r}")
    network = _params(NetworkParams, "network", net_table, ("state_scale", "k_anneal"))

    link = raw["link"]
    schedule = Schedule.parse(
        link.get("schedule", "seed"),
        _number("link", "first_steps", link.get("first_steps", 50), positive=True, integer=True),
        _number("link", "check_every", link.get("check_every", 50), positive=True, integer=True),
        link.get("check", "predictive"),
        link.get("check_sum", 10.0),
    )
    e_th = link.get("e_th", [0.1])
    e_th = (e_th,) if isinstance(e_th, int | float) else tuple(e_th)
    e_th = tuple(_number("link", "e_th", v, positive=True) for v in e_th)
    outages = link.get("outages", [])
    if not isinstance(outages, list) or not all(isinstance(w, list) for w in outages):
        raise NeuroedgeError(f"link.outages must be a list of [t0, t1] pairs, got {outages!r}")
    faults = LinkFaults(
        loss=link.get("loss", 0.0),
        latency_steps=link.get("latency_steps", 0),
        outages=tuple(_numbers("link", "outages", w) for w in outages),
    )
    try:
        link_params = LinkParams.from_table(link)
    except (TypeError, ValueError) as exc:
        raise NeuroedgeError(str(exc)) from None
    energy = _params(EnergyModel, "energy", raw.get("energy", {}))
    for k, v in energy.as_dict().items():
        _number("energy", k, v, positive=True)

    plant = raw["plant"]
    if not isinstance(plant, dict) or "x0" not in plant:
        raise NeuroedgeError("plant.x0 is required")
    x0 = np.asarray(plant["x0"], dtype=float) if _is_numeric_list(plant["x0"]) else None
    if x0 is None or not np.all(np.isfinite(x0)):
        raise NeuroedgeError(f"plant.x0 must be a list of finite numbers, got {plant['x0']!r}")
    teaching = _params(TeachingParams, "teaching", raw.get("teaching", {}),
                       ("state_range", "probe_freqs"))
    sensor = _params(SensorParams, "sensor", raw["sensor"]) if "sensor" in raw else None
    shield = _params(ShieldParams, "shield", raw["shield"]) if "shield" in raw else None
    obstacles = raw.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise NeuroedgeError(f"obstacles must be a list of [[obstacles]] tables, got {obstacles!r}")
    if not isinstance(raw["controller"], dict):
        raise NeuroedgeError("scenario section [controller] must be a table")
    return Scenario(
        name=str(raw["name"]),
        description=str(raw.get("description", "")),
        plant=dict(plant),
        controller=dict(raw["controller"]),
        dt=dt,
        duration=duration,
        cloud=cloud,
        network=network,
        schedule=schedule,
        e_th=e_th,
        faults=faults,
        energy=energy,
        obstacles=list(obstacles),
        teaching=teaching,
        safety=_params(SafetyParams, "safety", raw.get("safety", {})),
        sensor=sensor,
        shield=shield,
        network_config=network_config,
        link=link_params,
        raw=copy.deepcopy(raw),
    )


def _params(cls, sec: str, table: dict, list_keys: tuple[str, ...] = ()):
    """Build a validated parameter dataclass from a scenario table; list fields become tuples
    of finite numbers; any error names the section."""
    table = dict(table)
    for key in list_keys:
        if table.get(key) is not None:
            table[key] = _numbers(sec, key, table[key])
    try:
        return cls(**table)
    except (TypeError, ValueError) as exc:
        raise NeuroedgeError(f"{sec}: {exc}") from None


def _numbers(sec: str, key: str, v) -> tuple[float, ...]:
    """A list of finite numbers, or a one-line error naming the field."""
    if not isinstance(v, list | tuple) or not all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
            for x in v):
        raise NeuroedgeError(f"{sec}.{key} must be a list of finite numbers, got {v!r}")
    return tuple(float(x) for x in v)


def _is_numeric_list(v) -> bool:
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return False
    return arr.ndim == 1 and arr.size > 0
