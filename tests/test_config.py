"""The scenario's declarations (issue 12 item 2): every field declared once with type, bounds
and doc; the whole scenario validated at load; the schema generated from the declarations."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import neuroedge as ne
from neuroedge import NeuroedgeError
from neuroedge._checks import declared
from neuroedge.config.scenario import KIND_TABLES, TABLES
from neuroedge.config.schema import schema_markdown, schema_toml, tables

DOCS = Path(__file__).parents[1] / "docs"


def _classes():
    out = [c for cs in TABLES.values() for c in cs]
    out += [c for kinds in KIND_TABLES.values() for c in kinds.values()]
    from neuroedge.config.specs import ObstacleSpec
    return out + [ObstacleSpec]


@pytest.mark.parametrize("cls", _classes(), ids=lambda c: c.__name__)
def test_every_field_is_declared_with_a_doc(cls):
    rows = declared(cls)
    assert rows
    for row in rows:
        assert row["doc"], f"{cls.__name__}.{row['name']} has no doc"
        assert row["type"]
    # the generated numpydoc section names every field
    for row in rows:
        assert f"\n{row['name']} : {row['type']}\n" in cls.__doc__


def test_a_field_belongs_to_one_declaration_per_table():
    for sec, classes in TABLES.items():
        names = [n for c in classes for n in c.field_names()]
        assert len(names) == len(set(names)), sec


def test_every_builtin_scenario_key_is_declared():
    for name in ne.builtin_names():
        raw = ne.load_scenario(name).raw
        for sec, classes in TABLES.items():
            for key in raw.get(sec, {}):
                assert any(key in c.field_names() for c in classes), f"{name}: {sec}.{key}"


def test_declared_defaults_are_valid():
    for cls in _classes():
        kw = {r["name"]: np.zeros(6).tolist() if r["name"] == "x0" else 1.0
              for r in declared(cls) if r["required"]}
        if "A" in kw:
            kw.update(A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [1.0]], x0=[1.0, 0.0])
        if "center" in kw:
            kw["center"] = [0.0, 0.0, 0.0]
        if cls.__name__ == "SimulationSpec":
            kw = {"dt": 0.01, "duration": 1.0}
        obj = cls(**kw)
        assert dataclasses.replace(obj) == obj  # construction validates again


@pytest.mark.parametrize("key, value, want", [
    ("network.N", 0, "network.N must be >= 1, got 0"),
    ("network.N", 2.5, "network.N must be an integer, got 2.5"),
    ("network.eta", "fast", "network.eta must be a number, got 'fast'"),
    ("network.eta", float("inf"), "network.eta must be a finite number"),
    ("network.decoder", "cauchy", "network.decoder must be one of"),
    ("network.config", "magic", "network.config must be one of"),
    ("simulation.cloud", "edge", "simulation.cloud must be one of"),
    ("simulation.duration", 0.001, "simulation.duration (0.001) is shorter than dt"),
    ("link.first_steps", 0, "link.first_steps must be >= 1"),
    ("link.e_th", [0.1, -1], "link.e_th must be a number > 0"),
    ("link.loss", 1.0, "link.loss must be < 1"),
    ("link.schedule", "cut:x", "link schedule 'cut:x': T in"),
    ("energy.pJ_per_spike", -1, "energy.pJ_per_spike must be > 0"),
    ("energy.bogus", 1, "unknown scenario key 'energy.bogus'"),
    ("teaching.design", "dream", "teaching.design must be one of"),
    ("teaching.episodes", True, "teaching.episodes must be an integer, not a boolean"),
    ("safety.safe_mode", "panic", "safety.safe_mode must be one of"),
    ("sensor.range_m", 0, "sensor.range_m must be > 0"),
    ("shield.enabled", "yes", "shield.enabled must be true or false"),
    ("plant.A", [[0.0, 1.0]], "plant.A must be square"),
    ("plant.x0", [1.0, True], "plant.x0 must be a number, not a boolean"),
    ("plant.kind", "rocket", "plant.kind must be one of"),
    ("controller.kind", "mpc", "controller.kind must be one of"),
    ("controller.R", [[1.0, 0.0]], "controller.R has shape (1, 2), expected (1, 1)"),
    ("controller.R", [[1.0], [0.0, 1.0]], "controller.R must be a matrix: rows of equal"),
    ("controller.Q", [1.0, 2.0, 3.0], "controller.Q diagonal has 3 entries, expected 2"),
])
def test_bad_value_named_at_load(key, value, want):
    with pytest.raises(NeuroedgeError, match="^" + _re(want)):
        ne.load_scenario("linear", {key: value})


def _re(s: str) -> str:
    import re
    return re.escape(s)


def test_cbf_and_obstacles_validated_at_load():
    with pytest.raises(NeuroedgeError, match="controller.alpha1 must be > 0"):
        ne.load_scenario("rendezvous-static", {"controller.alpha1": -0.1})
    with pytest.raises(NeuroedgeError, match="controller.solver must be one of"):
        ne.load_scenario("rendezvous-static", {"controller.solver": "cvx"})
    with pytest.raises(NeuroedgeError, match=r"unknown scenario key 'obstacles\[0\]\.colour'"):
        ne.load_scenario("rendezvous-static",
                         {"obstacles": [{"center": [1, 2, 3], "radius": 1, "colour": "red"}]})
    with pytest.raises(NeuroedgeError, match=r"obstacles\[0\]\.center must have at least 3"):
        ne.load_scenario("rendezvous-static", {"obstacles": [{"center": [1, 2], "radius": 1}]})
    with pytest.raises(NeuroedgeError, match=r"obstacles\[0\]\.radius is required"):
        ne.load_scenario("rendezvous-static", {"obstacles": [{"center": [1, 2, 3]}]})


def test_direct_construction_validates_too():
    with pytest.raises(NeuroedgeError, match="^link.latency_steps must be >= 0"):
        ne.link.LinkFaults(latency_steps=-1)
    with pytest.raises(NeuroedgeError, match="^unknown scenario key 'shield.colour'"):
        ne.control.shield.ShieldParams(colour=1)
    p = ne.NetworkParams(state_scale=[1, 2], k_anneal=[1, 2])
    assert p.state_scale == (1.0, 2.0) and p.k_anneal == (1.0, 2.0)


def test_schema_covers_every_declared_key():
    text = schema_toml()
    for _, _, rows in tables():
        for row in rows:
            assert f"{row['name']} = " in text
    # the uncommented lines of the schema are valid TOML (defaults of the tables)
    first_plant = text.split("[plant]")[0]
    tomllib.loads(first_plant)


def test_schema_page_is_current():
    """docs/scenario-schema.md is generated (``neuroedge scenarios --schema --markdown``)."""
    assert (DOCS / "scenario-schema.md").read_text() == schema_markdown(), (
        "regenerate: neuroedge scenarios --schema --markdown > docs/scenario-schema.md")


def test_schema_command():
    out = subprocess.run([sys.executable, "-c", "from neuroedge.cli.main import main; "
                          "raise SystemExit(main(['scenarios', '--schema']))"],
                         capture_output=True, text=True, check=True).stdout
    assert out == schema_toml()


@pytest.mark.parametrize("value", [
    True, False, 3, -0.5, 1e-12, float("inf"), "always", 'a "quoted" one', [1.0, 2.5],
    [[0.0, 1.0], [-2.0, 0.0]], {"N": 10, "k": [1, 2]}, {"odd key": 1}, [],
])
def test_toml_value_is_read_back_by_tomllib(value):
    """toml_value writes what tomllib (an independent parser) reads back as the same value:
    the one writer of --set values (the schema, the cloud child's command line, the front
    page's commands)."""
    import tomllib

    from neuroedge.config.scenario import toml_value

    assert tomllib.loads(f"v = {toml_value(value)}")["v"] == value
