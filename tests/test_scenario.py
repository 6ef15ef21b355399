"""Scenarios as validated data, and the metrics every run reports (SPEC.md section 4)."""

from __future__ import annotations

import math
import re
import tomllib
from importlib import resources

import numpy as np
import pytest

import neuroedge as ne
from neuroedge import NeuroedgeError, builtin_names, load_scenario
from neuroedge.config.scenario import parse_set, parse_value
from neuroedge.sim.metrics import count_windows, normalized_error

SUMMARY_KEYS = {
    "scenario", "N", "seed", "steps", "substeps", "normalized_control_error", "control_mse",
    "state_deviation_rel", "state_deviation_max", "spikes", "spike_fraction", "energy_pJ",
    "messages_down", "messages_up", "link_duty_cycle", "weight_updates", "wall_s",
}


def test_builtin_scenarios_load_and_match_the_spec():
    assert {"linear", "linear-autonomy"} <= set(builtin_names())
    s = load_scenario("linear")
    assert s.name == "linear" and s.dt == 0.01 and s.duration == 10.0 and s.n_steps == 1000
    assert s.plant["A"] == [[0.0, 1.0], [-2.0, 0.0]] and s.plant["x0"] == [5.0, 2.0]
    n = s.network
    assert (n.N, n.lam, n.mu, n.nu, n.k, n.eta, n.decoder_var) == (
        30, 1e-3, 1e-3, 1e-3, 500.0, 1e-3, 10.0)
    assert str(s.schedule) == "seed" and s.e_th == (0.1,)
    a = load_scenario("linear-autonomy")
    assert a.schedule.kind in ("cut", "teach") and a.schedule.cut_step(a.dt) == 300
    assert a.network.basis_input == "state"
    assert a.network.k_anneal == (1.5, 3.0)


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_file_is_the_scenario_it_loads(name, tmp_path):
    text = (resources.files("neuroedge.config") / "scenarios" / f"{name}.toml").read_text()
    f = tmp_path / "copy.toml"
    f.write_text(text)
    assert load_scenario(f) == load_scenario(name)
    assert load_scenario(f).raw == tomllib.loads(text)


def test_overrides_replace_dotted_keys_and_are_validated_again():
    s = load_scenario("linear", {"network.N": 7, "link.schedule": "cut:2.5",
                                 "simulation.duration": 1.0})
    assert s.network.N == 7 and str(s.schedule) == "cut:2.5" and s.n_steps == 100
    t = s.with_overrides({"network.k": 3.0})
    assert t.network.k == 3.0 and t.network.N == 7
    with pytest.raises(NeuroedgeError, match="network.N"):
        s.with_overrides({"network.N": -1})


def test_a_table_override_is_merged_into_the_table():
    """``{"network": {"N": 10}}`` is ``{"network.N": 10}``: the table's other keys stay (they
    fell back to their defaults when the table replaced the scenario's)."""
    base = load_scenario("linear")
    s = load_scenario("linear", {"network": {"N": 10}})
    assert s == load_scenario("linear", {"network.N": 10})
    assert s.raw["network"] == {**base.raw["network"], "N": 10}
    assert s.network.k == base.network.k == 500.0
    assert base.with_overrides({"network": {"N": 10}}) == s
    # beside dotted keys and other tables; the caller's table is not changed
    given = {"network": {"k": 3.0}}
    t = load_scenario("linear", {**given, "network.N": 7, "link": {"loss": 0.1}})
    assert (t.network.k, t.network.N, t.faults.loss) == (3.0, 7, 0.1)
    assert t.raw["link"] == {**base.raw["link"], "loss": 0.1}
    assert given == {"network": {"k": 3.0}}
    # a table the scenario lacks is set as given; a list of tables is replaced
    assert load_scenario("linear", {"energy": {"pJ_per_spike": 2.0}}).energy.pJ_per_spike == 2.0
    two = [{"center": [1, 2, 3], "radius": 1}, {"center": [4, 5, 6], "radius": 2}]
    assert load_scenario("rendezvous-static", {"obstacles": two}).obstacles == two
    # a table within a table is merged too (no scenario table holds one; the raw merge does)
    from neuroedge.config.scenario import apply_overrides
    raw = {"plant": {"b": {"c": 1, "d": 2}}}
    assert apply_overrides(raw, {"plant": {"b": {"c": 3}}}) == {"plant": {"b": {"c": 3, "d": 2}}}
    # unknown keys inside the table are rejected as dotted ones are
    with pytest.raises(NeuroedgeError, match=r"^unknown scenario key 'network\.NN'$"):
        load_scenario("linear", {"network": {"NN": 10}})
    with pytest.raises(NeuroedgeError, match=r"^network\.N must be >= 1"):
        load_scenario("linear", {"network": {"N": 0}})


def test_a_table_given_through_set_is_merged_too():
    over = parse_set(["network={N=10, seed=2}"])
    assert over == {"network": {"N": 10, "seed": 2}}
    s = load_scenario("linear", over)
    assert (s.network.N, s.network.seed, s.network.spike_rule) == (10, 2, "greedy")  # not "one"


@pytest.mark.parametrize("name", ["../../etc/x", "a/b", "..", ".", ".hidden", "", "a b",
                                  "x\\y", "C:x", "a\nb", 3])
def test_a_scenario_name_that_is_no_plain_folder_name_is_rejected(name, tmp_path):
    """The name is the folder ``results/NAME``: it must not leave ``results``."""
    msg = "^name must be a non-empty string of letters, digits.* got " + re.escape(repr(name))
    with pytest.raises(NeuroedgeError, match=msg + "$"):
        load_scenario("linear", {"name": name})
    text = (resources.files("neuroedge.config") / "scenarios" / "linear.toml").read_text()
    f = tmp_path / "mine.toml"
    f.write_text(text.replace('name = "linear"', f"name = {_toml_str(name)}"))
    with pytest.raises(NeuroedgeError, match="^name must be"):
        load_scenario(f)


def _toml_str(v):
    import json
    return json.dumps(v)  # a TOML basic string (or integer) for these values


@pytest.mark.parametrize("name", ["linear", "my_run.v2", "A-1", "0"])
def test_plain_scenario_names_pass(name):
    assert load_scenario("linear", {"name": name}).name == name


def test_every_builtin_and_derived_name_passes():
    from neuroedge.sim.runner import free_scenario

    for name in builtin_names():
        scn = load_scenario(name)
        assert scn.name == name
        assert free_scenario(scn).name == f"{name}-free"


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"bogus.key": 1}, "unknown scenario key 'bogus.key'"),
        ({"network.bogus": 1}, "unknown scenario key 'network.bogus'"),
        ({"simulation.speed": 1}, "unknown scenario key 'simulation.speed'"),
        ({"link.schedule": "weekly"}, "unknown link schedule"),
        ({"simulation.dt": 0.0}, "simulation.dt"),
        ({"simulation.dt": -0.01}, "simulation.dt"),
        ({"simulation.dt": "fast"}, "simulation.dt"),
        ({"simulation.duration": 0.001}, "shorter than dt"),
        ({"simulation.cloud": "edge"}, "simulation.cloud"),
        ({"plant.x0": [5.0, math.nan]}, "plant.x0"),
        ({"plant.x0": "origin"}, "plant.x0"),
        ({"link.e_th": [0.0]}, "link.e_th"),
        ({"link.first_steps": 0}, "link.first_steps"),
        ({"link.check_every": 2.5}, "link.check_every"),
        ({"link.loss": 1.5}, "link.loss"),
        ({"energy.pJ_per_spike": -1.0}, "energy.pJ_per_spike"),
        ({"energy.bogus": 1.0}, "unknown scenario key 'energy.bogus'"),
        ({"network.spike_rule": "best"}, "network.spike_rule"),
        ({"network.N.x": 1}, "not a section"),
    ],
)
def test_bad_scenarios_name_the_field(overrides, match):
    with pytest.raises(NeuroedgeError, match=match.replace(".", r"\.")):
        load_scenario("linear", overrides)


def test_missing_sections_and_files(tmp_path):
    with pytest.raises(NeuroedgeError, match="unknown scenario 'nope'"):
        load_scenario("nope")
    with pytest.raises(NeuroedgeError, match="does not exist"):
        load_scenario(tmp_path / "missing.toml")
    f = tmp_path / "bad.toml"
    f.write_text("name = 'x'\n[plant\n")
    with pytest.raises(NeuroedgeError, match="malformed TOML"):
        load_scenario(f)
    f.write_text("name = 'x'\n[plant]\nA = [[0.0]]\n")
    with pytest.raises(NeuroedgeError, match=r"missing \[controller\]"):
        load_scenario(f)


def test_network_and_link_tables_may_be_left_out():
    """Every key of [network] and [link] has a default (the schema says so); a scenario
    without them failed with 'scenario is missing [link]'. It is the scenario with both
    tables empty, and overrides of their keys still work."""
    import copy

    from neuroedge.config.scenario import from_dict

    raw = copy.deepcopy(load_scenario("linear").raw)
    short = {k: raw[k] for k in ("name", "plant", "controller", "simulation")}
    a, b = from_dict(short), from_dict({**short, "network": {}, "link": {}})
    assert a.network == b.network and a.schedule == b.schedule and a.faults == b.faults
    assert a.raw == b.raw
    assert a.with_overrides({"link.loss": 0.2, "network.N": 7}).network.N == 7


@pytest.mark.parametrize("text, value", [("3", 3), ("1e-3", 1e-3), ("[1, 2]", [1, 2]),
                                         ("true", True), ("cut:3", "cut:3"), ("'a b'", "a b")])
def test_parse_value(text, value):
    assert parse_value(text) == value


def test_parse_set():
    assert parse_set(["network.N=5", "link.schedule = cut:1"]) == {
        "network.N": 5, "link.schedule": "cut:1"}
    with pytest.raises(NeuroedgeError, match="KEY=VALUE"):
        parse_set(["network.N"])
    assert parse_set(["network.N=5", "network.N = 5"]) == {"network.N": 5}  # the same: fine
    with pytest.raises(NeuroedgeError, match='given twice, with "a" and "b"'):
        parse_set(["name=a", "name=b"])


# ------------------------------------------------------------------ metrics


def test_normalized_error_and_windows_by_hand():
    u = np.array([[3.0], [4.0]])
    assert normalized_error(u, np.zeros_like(u)) == 1.0
    assert normalized_error(u, u) == 0.0
    assert normalized_error(u, np.array([[0.0], [4.0]])) == pytest.approx(3.0 / 5.0)
    assert math.isnan(normalized_error(np.zeros((3, 1)), np.ones((3, 1))))
    assert count_windows([]) == 0
    assert count_windows([0, 0, 0]) == 0
    assert count_windows([1, 1, 1]) == 1
    assert count_windows([1, 0, 1, 1, 0, 0, 1]) == 3
    assert count_windows([0, 1, 1, 0]) == 1


@pytest.fixture(scope="module")
def linear_run():
    return ne.run("linear", overrides={"simulation.duration": 1.0})


def test_summary_has_every_key(linear_run):
    assert SUMMARY_KEYS <= set(linear_run.summary)


def test_summary_recomputed_from_the_dataset(linear_run):
    s, ds = linear_run.summary, linear_run.dataset
    u, uh = ds.u.values, ds.u_hat.values
    x = np.vstack([ds.x.values, ds.x_final.values[None]])
    xr_ = np.vstack([ds.x_ref.values, ds.x_ref_final.values[None]])
    n, N = u.shape[0], ds.sizes["neuron"]
    assert (s["steps"], s["N"], s["substeps"], s["scenario"]) == (100, 30, 10, "linear")
    assert s["normalized_control_error"] == pytest.approx(
        np.sqrt(np.sum((u - uh) ** 2) / np.sum(u**2)), rel=1e-12)
    assert s["control_mse"] == pytest.approx(np.mean((u - uh) ** 2), rel=1e-12)
    dev = np.linalg.norm(x - xr_, axis=1)
    assert s["state_deviation_max"] == pytest.approx(dev.max(), rel=1e-12)
    assert s["state_deviation_rel"] == pytest.approx(
        np.linalg.norm(x - xr_) / np.linalg.norm(xr_), rel=1e-12)
    spikes = int(ds.spikes.values.sum())
    assert s["spikes"] == spikes
    assert s["spike_fraction"] == pytest.approx(spikes / (N * n), rel=1e-12)
    assert s["spike_fraction_substeps"] == pytest.approx(spikes / (N * n * 10), rel=1e-12)
    assert s["link_duty_cycle"] == pytest.approx(np.mean(ds.received.values > 0))
    assert s["learning_windows"] == count_windows(ds.taught.values)
    assert s["silent_neurons"] == int(np.sum(ds.spikes.values.sum(axis=0) == 0))
    assert s["wall_s"] > 0


def test_reference_trajectory_is_the_cloud_closed_loop(linear_run):
    from scipy.linalg import expm

    ds = linear_run.dataset
    A = np.array([[0.0, 1.0], [-2.0, 0.0]])
    K = np.array([[np.sqrt(5.0) - 2.0, np.sqrt(2.0 * np.sqrt(5.0) - 3.0)]])
    # u = -K x held over each step: x[n+1] = e^{(A) dt} x + int e^{A s} B u ds. The closed
    # loop of a ZOH controller is the discrete system [[Ad, Bd], [0, I]] acting on [x; u].
    blk = np.zeros((3, 3))
    blk[:2, :2] = A
    blk[1, 2] = 1.0
    E = expm(blk * 0.01)
    x = np.array([5.0, 2.0])
    for i in range(100):
        np.testing.assert_allclose(ds.x_ref.values[i], x, rtol=1e-10, atol=1e-12)
        u = -K @ x
        np.testing.assert_allclose(ds.u.values[i], u, rtol=1e-4, atol=1e-6)
        x = E[:2, :2] @ x + E[:2, 2:] @ u
    # the plant starts where the cloud does
    np.testing.assert_array_equal(ds.x.values[0], [5.0, 2.0])


def test_dataset_labels(linear_run):
    ds = linear_run.dataset
    assert dict(ds.sizes) == {"time": 100, "state": 2, "input": 1, "neuron": 30, "basis": 30}
    np.testing.assert_allclose(ds.time.values, np.arange(100) * 0.01)
    assert ds.attrs["network.N"] == 30 and ds.attrs["link.schedule"] == "seed"
    assert ds.attrs["scenario"] == "linear"
    np.testing.assert_array_equal(ds.omega_s_row0.values[-1], ds.omega_s.values[0])


def test_a_builtin_name_wins_over_a_folder_of_the_same_name(tmp_path, monkeypatch):
    from neuroedge.config.scenario import load_scenario

    (tmp_path / "linear").mkdir()  # e.g. an output folder left by `neuroedge run --out linear`
    monkeypatch.chdir(tmp_path)
    assert load_scenario("linear").name == "linear"


def test_none_sets_a_key_back_to_its_default():
    """--set network.k_anneal=none failed ('must be [t0, t1]'): a key whose default is none
    could not be set back to it once a scenario set it. none (None through the API) removes
    the key, so its default applies."""
    from neuroedge.config.scenario import load_scenario, parse_set

    assert parse_set(["network.k_anneal=none", "network.n_basis=None"]) == {
        "network.k_anneal": None, "network.n_basis": None}
    tuned = load_scenario("linear-autonomy")
    assert tuned.network.k_anneal is not None and tuned.network.n_basis is not None
    back = load_scenario("linear-autonomy", parse_set(["network.k_anneal=none",
                                                       "network.n_basis=none"]))
    assert back.network.k_anneal is None and back.network.n_basis is None
    assert load_scenario("linear", {"network.N": None}).network.N == 30  # the default
    assert load_scenario("linear", {"network": {"N": None}}).network.N == 30


def test_numpy_values_in_overrides_are_their_lists():
    """{'plant.x0': np.array([1., 2.])} was 'plant.x0 The truth value of an array ... is
    ambiguous'; a list worked."""
    import numpy as np

    from neuroedge.config.scenario import load_scenario

    s = load_scenario("linear", {"plant.x0": np.array([1.0, 2.0]), "network.N": np.int64(12)})
    assert s.plant["x0"] == [1.0, 2.0] and s.network.N == 12
    listed = load_scenario("linear", {"plant.x0": [1.0, 2.0], "network.N": 12})
    assert listed.raw == s.raw  # the same scenario as with lists and ints
