"""Scenarios are data: TOML files validated on load, every error naming the field."""

from __future__ import annotations

import copy
import json
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from neuroedge.config.specs import (
    CONTROLLER_SPECS,
    NETWORK_CONFIGS,
    PLANT_SPECS,
    LinkSpec,
    NetworkConfig,
    SafetyParams,
    SimulationSpec,
    TeachingParams,
    check_controller,
    check_obstacles,
    check_plant,
)
from neuroedge.control.sensor import SensorParams
from neuroedge.control.shield import ShieldParams
from neuroedge.energy import EnergyModel
from neuroedge.errors import ScenarioError
from neuroedge.link import LinkFaults, LinkParams, Schedule
from neuroedge.snn import NetworkParams

__all__ = ["NETWORK_CONFIGS", "SECTIONS", "TABLES", "Scenario", "apply_overrides",
           "builtin_names", "from_dict", "load_scenario", "parse_set", "parse_value"]

#: Scenario table -> the declared classes whose fields are its keys (each field declared once).
TABLES: dict[str, tuple[type, ...]] = {
    "simulation": (SimulationSpec,),
    "network": (NetworkParams, NetworkConfig),
    "link": (LinkSpec, LinkFaults, LinkParams),
    "energy": (EnergyModel,),
    "teaching": (TeachingParams,),
    "safety": (SafetyParams,),
    "sensor": (SensorParams,),
    "shield": (ShieldParams,),
}
#: Tables whose declaration depends on their ``kind``.
KIND_TABLES: dict[str, dict[str, type]] = {"plant": PLANT_SPECS, "controller": CONTROLLER_SPECS}
#: Every top-level key of a scenario.
SECTIONS = ("name", "description", "plant", "controller", "obstacles", *TABLES)
#: What a scenario's ``name`` may be (it names the folder ``results/NAME``).
_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*")


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``raw`` is the merged TOML it was built from.

    Parameters
    ----------
    name, description : str
    plant, controller : dict
        The validated ``[plant]`` and ``[controller]`` tables (built by
        :mod:`neuroedge.sim.assembly`).
    dt, duration : float
        Control period and length of the run (s).
    cloud : {"model", "measured"}
        Where the cloud's teacher comes from.
    network : NetworkParams
    schedule : Schedule
    e_th : tuple of float
        Thresholds of the periodic check.
    faults : LinkFaults
    energy : EnergyModel
    obstacles : list of dict
        The validated ``[[obstacles]]`` tables.
    teaching : TeachingParams
    safety : SafetyParams
    sensor : SensorParams or None
        The edge's obstacle sensor (``[sensor]``; None: none).
    shield : ShieldParams or None
        The edge shield (``[shield]``; None: none).
    network_config : {"manual", "auto"}
    link : LinkParams
        The link protocol's settings (timers, bounds, identity).
    raw : dict
        The merged TOML the scenario was built from.
    """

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
        """A new scenario with dotted keys (``network.k``) replaced; validated again.

        Parameters
        ----------
        overrides : dict
            Dotted keys and their new values; a table given for a table is merged into it
            (:func:`apply_overrides`).

        Returns
        -------
        Scenario
        """
        return from_dict(apply_overrides(self.raw, overrides))


def builtin_names() -> list[str]:
    """The names of the built-in scenarios (``neuroedge/config/scenarios``).

    Returns
    -------
    list of str
    """
    files = resources.files("neuroedge.config") / "scenarios"
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def _read_toml(text: str, where: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: malformed TOML: {exc}") from None


def load_scenario(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a built-in scenario by name (``linear``) or a TOML file by path, then validate.

    Parameters
    ----------
    name_or_path : str or Path
    overrides : dict, optional
        Dotted keys to replace, e.g. ``{"network.N": 50, "link.schedule": "always"}``.

    Returns
    -------
    Scenario
    """
    if not isinstance(name_or_path, str | Path):
        raise ScenarioError(f"a scenario is a built-in name or a TOML file's path, got "
                             f"{type(name_or_path).__name__}")
    if overrides is not None and not isinstance(overrides, dict):
        raise ScenarioError(f"overrides must be a dict of dotted keys, got "
                             f"{type(overrides).__name__}")
    p = Path(name_or_path)
    names = builtin_names()
    if p.suffix == ".toml" or (str(name_or_path) not in names and p.exists()):
        if not p.exists():
            raise ScenarioError(f"scenario file {str(p)!r} does not exist")
        if p.is_dir():
            raise ScenarioError(f"scenario {str(p)!r} is a folder, not a TOML file")
        if not p.is_file():
            raise ScenarioError(f"scenario {str(p)!r} is not a regular file (a TOML file is "
                                 "expected)")
        try:
            text = p.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"scenario file {str(p)!r} cannot be read: {exc}") from None
        raw = _read_toml(text, str(p))
    else:
        if str(name_or_path) not in names:
            raise ScenarioError(
                f"unknown scenario {str(name_or_path)!r}; built-in: {', '.join(names)}"
            )
        f = resources.files("neuroedge.config") / "scenarios" / f"{name_or_path}.toml"
        raw = _read_toml(f.read_text(), f"scenario {name_or_path}")
    if overrides:
        raw = apply_overrides(raw, overrides)
    return from_dict(raw)


def toml_value(v: Any) -> str:
    """``v`` in TOML syntax, what :func:`parse_value` reads back (``--set KEY=VALUE``, the
    schema's defaults): booleans, numbers (``inf``, ``nan``), strings, arrays and inline tables.

    Parameters
    ----------
    v : bool, int, float, str, list, tuple or dict

    Returns
    -------
    str
    """
    if isinstance(v, bool | np.bool_):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, tuple | list | np.ndarray):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k if _BARE_KEY.fullmatch(str(k)) else json.dumps(str(k))} = "
                               f"{toml_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, np.generic):
        v = v.item()
    return repr(v)


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (``3``, ``1e-3``, ``[1, 2]``, ``true``), ``none`` (the
    key's default: None), or a bare string.

    Parameters
    ----------
    text : str

    Returns
    -------
    object
    """
    if text.strip().lower() == "none":
        return None  # the key's default (TOML has no null; see apply_overrides)
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_set(items: list[str]) -> dict[str, Any]:
    """``--set KEY=VALUE`` items as dotted overrides.

    Parameters
    ----------
    items : list of str
        ``KEY=VALUE`` (the value in TOML syntax, see :func:`parse_value`).

    Returns
    -------
    dict

    Raises
    ------
    ScenarioError
        An item without ``=``, or a key given twice with different values (which one was
        meant is not for the program to guess).
    """
    out = {}
    for item in items:
        if "=" not in item:
            raise ScenarioError(f"--set expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        k, value = k.strip(), parse_value(v.strip())
        if k in out and out[k] != value:
            raise ScenarioError(f"--set {k} is given twice, with {toml_value(out[k])} and "
                                 f"{toml_value(value)}: give it once")
        out[k] = value
    return out


def set_spelling(sets: dict, key: str) -> str | None:
    """The ``--set`` key that sets the dotted ``key``: itself, or a table holding it
    (``network={N=10}`` sets ``network.N``); None if no ``--set`` does.

    Parameters
    ----------
    sets : dict
        The ``--set`` items (:func:`~neuroedge.config.scenario.parse_set`).
    key : str
        A dotted scenario key.

    Returns
    -------
    str or None
    """
    for k, v in sets.items():
        if k == key:
            return k
        if key.startswith(k + "."):
            for part in key[len(k) + 1:].split("."):
                if not isinstance(v, dict) or part not in v:
                    break
                v = v[part]
            else:
                return k
    return None


def check_owned(overrides: dict, owned: dict[str, str], who: str) -> None:
    """Refuse an override of a key that a study sets itself (it would be replaced, or would
    replace the study's own setting, silently).

    Parameters
    ----------
    overrides : dict
        The caller's overrides (``--set``).
    owned : dict
        ``dotted key -> the option that sets it`` (``{"link.loss": "--loss"}``).
    who : str
        The study (``faults``).

    Raises
    ------
    ScenarioError
        The first owned key an override sets, directly or in a table.
    """
    for key, option in owned.items():
        given = set_spelling(overrides, key)
        if given is not None:
            raise ScenarioError(f"--set {given} sets {key}, which {who} sets itself from "
                                 f"{option}: give it there")


def apply_overrides(raw: dict, overrides: dict[str, Any]) -> dict:
    """A copy of a raw scenario with dotted keys replaced (not validated).

    A value of None removes the key, so its default applies (``--set network.k_anneal=none``).
    A table given for a key that is a table in the scenario is merged into it, key by key
    and recursively: ``{"network": {"N": 10}}`` is ``{"network.N": 10}``, the table's other
    keys are kept (and unknown keys in it are rejected when the scenario is validated).

    Parameters
    ----------
    raw : dict
        The scenario's tables.
    overrides : dict
        Dotted keys (``network.N``) and values.

    Returns
    -------
    dict
    """
    raw = copy.deepcopy(raw)
    for key, value in overrides.items():
        parts = key.split(".")
        if parts[0] not in SECTIONS:
            raise ScenarioError(f"unknown scenario key {key!r}")
        d = raw
        for p in parts[:-1]:
            d = d.setdefault(p, {})
            if not isinstance(d, dict):
                raise ScenarioError(f"scenario key {key!r}: {p!r} is not a section")
        if value is None:  # none: the key's default (a built-in scenario's k_anneal could
            d.pop(parts[-1], None)  # not be set back to the default "none")
            continue
        if isinstance(value, np.ndarray | np.generic):  # the API's arrays are lists to TOML
            value = value.tolist()  # (an array plant.x0 was "the truth value ... ambiguous")
        _merge(d, parts[-1], copy.deepcopy(value))  # a copy: later keys must not edit it
    return raw


def _merge(d: dict, key: str, value: Any) -> None:
    """``d[key] = value``, a table merged key by key into a table already at ``d[key]``."""
    if value is None:  # the key's default
        d.pop(key, None)
    elif isinstance(value, dict) and isinstance(d.get(key), dict):
        for k, v in value.items():
            _merge(d[key], k, v)
    else:
        d[key] = value


def _split(sec: str, table) -> list[dict]:
    """A table's keys, one dict per declared class of :data:`TABLES`; unknown keys rejected."""
    if not isinstance(table, dict):
        raise ScenarioError(f"scenario section [{sec}] must be a table")
    classes = TABLES[sec]
    parts: list[dict] = [{} for _ in classes]
    for key, value in table.items():
        for cls, part in zip(classes, parts, strict=True):
            if key in cls.field_names():
                part[key] = value
                break
        else:
            raise ScenarioError(f"unknown scenario key '{sec}.{key}'")
    return parts


def _check_run_length(faults: LinkFaults, dt: float, duration: float, n_steps: int) -> None:
    """Faults that cannot act within the run are mistakes: say so."""
    if faults.latency_steps >= n_steps:
        raise ScenarioError(
            f"link.latency_steps = {faults.latency_steps} is not shorter than the run "
            f"({n_steps} steps): no u from the cloud would ever arrive")
    for t0, t1 in faults.outages:
        if t0 >= duration:
            raise ScenarioError(
                f"link.outages window [{t0:g}, {t1:g}] starts at or after the end of the run "
                f"({duration:g} s)")


def from_dict(raw: dict) -> Scenario:
    """Validate a scenario dictionary (as read from TOML): every table, every key.

    Parameters
    ----------
    raw : dict
        The scenario's tables.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        The first bad key or value, named ``section.key``.
    """
    if not isinstance(raw, dict):
        raise ScenarioError("a scenario must be a table of tables")
    for key in raw:
        if key not in SECTIONS:
            raise ScenarioError(f"unknown scenario key {key!r}")
    for req in ("name", "plant", "controller", "simulation"):
        if req not in raw:
            raise ScenarioError(f"scenario is missing [{req}]" if req != "name" else
                                 "scenario is missing 'name'")
    # every key of [network] and [link] has a default: a scenario may leave either out
    raw = {**raw, **{sec: raw.get(sec, {}) for sec in ("network", "link")}}
    if not isinstance(raw["name"], str) or not _NAME.fullmatch(raw["name"]):
        # the name is a folder under results/: no path separator, no '..', no hidden file
        raise ScenarioError(f"name must be a non-empty string of letters, digits, '.', '_' "
                             f"and '-', not starting with '.', got {raw['name']!r}")
    (sim_t,) = _split("simulation", raw["simulation"])
    sim = SimulationSpec(**sim_t)
    n_steps = int(round(sim.duration / sim.dt))
    net_t, cfg_t = _split("network", raw["network"])
    network_config = NetworkConfig(**cfg_t).config
    if network_config == "auto":
        # the cloud chooses the network (always the state basis, the sub-stepped scheme); what
        # this table still sets is the edge's own (EDGE_KEYS), checked against that basis
        network = NetworkParams(**{**net_t, "basis_input": "state", "scheme": "substep"})
    else:
        network = NetworkParams(**net_t)
    sched_t, fault_t, proto_t = _split("link", raw["link"])
    link = LinkSpec(**sched_t)
    schedule = Schedule.parse(link.schedule, link.first_steps, link.check_every, link.check,
                              link.check_sum)
    faults = LinkFaults(**fault_t)
    link_params = LinkParams(**proto_t)
    _check_run_length(faults, sim.dt, sim.duration, n_steps)
    at = network.silence_at
    if network.silence > 0 and at is not None and not 0 <= at < sim.duration:
        raise ScenarioError(f"network.silence_at ({at:g} s) is not within the run "
                             f"[0, {sim.duration:g}) s: no neuron would be silenced")
    (energy_t,) = _split("energy", raw.get("energy", {}))
    energy = EnergyModel(**energy_t)
    (teach_t,) = _split("teaching", raw.get("teaching", {}))
    teaching = TeachingParams(**teach_t)
    (safety_t,) = _split("safety", raw.get("safety", {}))
    safety = SafetyParams(**safety_t)
    sensor = SensorParams(**_split("sensor", raw["sensor"])[0]) if "sensor" in raw else None
    shield = ShieldParams(**_split("shield", raw["shield"])[0]) if "shield" in raw else None
    plant = check_plant(raw["plant"])
    check_controller(raw["controller"], None if plant is None else plant.dims)
    obstacles = raw.get("obstacles", [])
    check_obstacles(obstacles)
    return Scenario(
        name=raw["name"],
        description=str(raw.get("description", "")),
        plant=dict(raw["plant"]),
        controller=dict(raw["controller"]),
        dt=sim.dt,
        duration=sim.duration,
        cloud=sim.cloud,
        network=network,
        schedule=schedule,
        e_th=link.e_th,
        faults=faults,
        energy=energy,
        obstacles=list(obstacles),
        teaching=teaching,
        safety=safety,
        sensor=sensor,
        shield=shield,
        network_config=network_config,
        link=link_params,
        raw=copy.deepcopy(raw),
    )
