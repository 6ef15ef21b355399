"""neuroedge.sim.runner: ``run`` with your own plant and controller equals the scenario's."""

import numpy as np
import pytest

import neuroedge as ne
from neuroedge.sim.runner import free_scenario


def test_own_plant_and_controller_equal_the_scenarios():
    ov = {"simulation.duration": 1.0}
    A, B = [[0.0, 1.0], [-2.0, 0.0]], [[0.0], [1.0]]
    mine = ne.run("linear", plant=ne.LTIPlant(A, B, 0.01, [5.0, 2.0]),
                  controller=ne.LQRController(A, B, np.eye(2), np.eye(1)), overrides=ov)
    theirs = ne.run("linear", overrides=ov)
    np.testing.assert_array_equal(mine.records.spikes, theirs.records.spikes)
    np.testing.assert_allclose(mine.records.x, theirs.records.x, rtol=1e-12)


def test_free_scenario_drops_obstacles_and_edge_safety():
    scn = ne.load_scenario("rendezvous-static")
    free = free_scenario(scn)
    assert free.obstacles == [] and free.controller["kind"] == "lqr"
    assert "shield" not in free.raw and "sensor" not in free.raw
    assert free.name == "rendezvous-static-free"


#: a plant the input hardly moves (fast, stable, small B): its path is the cloud's whatever the
#: edge does, so the path alone cannot tell an edge that controls it from one that does not
_DEAF = {"plant.A": [[-2.0, 0.0], [0.0, -3.0]], "plant.B": [[0.01], [0.01]],
         "plant.x0": [1.0, 1.0], "simulation.duration": 2.0}


def test_an_edge_no_better_than_none_is_not_ok_even_on_the_cloud_s_path():
    """Never taught (cut at t = 0, monitor off): the edge outputs zero, the plant stays within
    1e-5 |x0| of the cloud's path, and so would a plant with no input at all. The verdict is
    degraded, and the reason says why. The same plant taught at every step (no cut: the edge
    is never on its own) is not judged by its path, but by its output: the u it needs is
    below the network's resolution (error 1.24 >= 1, worse than no output; this test said ok
    before the rule on taught steps); the workbench taught for 3 s and then on its own
    (linear-autonomy) keeps the plant far closer than no input would, and is ok."""
    s = ne.run("linear", overrides={**_DEAF, "link.schedule": "cut:0",
                                    "safety.monitor": False}).summary
    assert s["state_deviation_max_rel_x0"] < 1e-4 and s["taught_fraction"] == 0
    assert s["normalized_control_error_untaught"] == 1.0  # u_hat = 0: exactly 1
    assert s["verdict"] == "degraded"
    # its output is 0: the rule on the output names it (before the path is compared)
    assert any(r.startswith("negligible output") for r in s["verdict_reasons"])
    assert s["edge_output_rel_cloud_alone"] == 0.0
    t = ne.run("linear", overrides={**_DEAF, "link.schedule": "always"}).summary
    assert t["verdict"] == "degraded" and len(t["verdict_reasons"]) == 1
    assert t["verdict_reasons"][0].startswith("not learned")
    a = ne.run("linear-autonomy").summary
    assert a["verdict"] == "ok" and a["verdict_reasons"] == []


@pytest.mark.parametrize("overrides", [
    {**_DEAF, "network.decoder_var": 1e-30},  # decoders ~0: the output is 0, error exactly 1
    {"plant.A": [[0.0, 1.0], [-2.0, -3.0]], "plant.x0": [0.01, 0.0], "link.schedule": "always",
     "simulation.duration": 2.0},  # a u below the network's resolution: error about 3
])
def test_an_edge_that_did_not_learn_u_while_taught_is_not_ok(overrides):
    """With the teacher on (no cut), an edge whose output was no closer to the cloud's u than
    no output at all (error >= 1 at taught steps) was ok on a plant that needs little of u;
    it is degraded and says why. The reference: u_hat = 0 gives ||u - 0|| / ||u|| = 1."""
    s = ne.run("linear", overrides=overrides).summary
    assert s["normalized_control_error_taught"] >= 1.0 and s["taught_fraction"] > 0
    assert s["verdict"] == "degraded"
    assert any(r.startswith("not learned: at the steps it was taught") and
               f"{s['normalized_control_error_taught']:.4g} >= 1" in r
               for r in s["verdict_reasons"])


def test_no_better_than_none_against_a_closed_form():
    """x' = -x (Ad = e^-dt). The cloud's path e^-t is what no input gives: an edge on it is no
    better than none. Against a cloud's path at 0, an edge path e^-2t (rms deviation over
    [0, 2] s 0.36, no input 0.50, closed form) is better; e^-t is not."""
    from neuroedge.sim.verdict import free_response, no_better_than_none, scaled_deviation

    dt, n = 0.01, 200
    t = np.arange(n + 1) * dt
    Ad = np.array([[np.exp(-dt)]])
    x_none = np.exp(-t)[:, None]
    s = np.array([1.0])

    def verdict(x, ref, h0=0):
        z = free_response(Ad, x[h0], n + 1 - h0)  # no input from x[h0] on
        return no_better_than_none(scaled_deviation(x[h0:], ref[h0:], s),
                                   scaled_deviation(z, ref[h0:], s), h0, dt, 0.05)

    np.testing.assert_allclose(free_response(Ad, [1.0], n + 1), x_none, rtol=1e-12)
    assert verdict(x_none, x_none) is not None
    ref = np.zeros((n + 1, 1))
    x_edge = np.exp(-2.0 * t)[:, None]
    assert verdict(x_edge, ref) is None
    assert verdict(x_none, ref) is not None  # = no input
    assert verdict(x_none, ref, n) is None  # nothing left to judge


def test_every_verdict_but_ok_names_its_reasons():
    """The workbench off the cloud's path (seed schedule): degraded, with the deviation and
    the bound in the reason; a plant that diverges: diverged, with the band."""
    s = ne.run("linear").summary
    assert s["verdict"] == "degraded"
    (why,) = s["verdict_reasons"]
    dev = s["state_deviation_scaled_judged"]  # per state, in units of its verdict scale
    x = ne.run("linear").dataset
    want = np.max(np.abs(x.x.values - x.x_ref.values) / s["verdict_scale"])
    assert dev == pytest.approx(want, rel=1e-12)
    assert why == f"off the cloud's path: max deviation {dev:.4g} x the verdict scale > 0.05"
    d = ne.run("linear", overrides={"plant.A": [[0.5, 1.0], [0.0, 0.5]], "link.schedule": "cut:0",
                                    "safety.monitor": False}).summary
    assert d["verdict"] == "diverged" and d["verdict_reasons"][0].startswith("diverged:")
    # the records end at the last good state, below the band; the state that crossed it is
    # reported beside them
    assert d["state_deviation_scaled_max"] <= 10.0 < d["stopped_deviation"]
    assert d["stopped_at_s"] == pytest.approx(d["ended_at_s"] + 0.01)
    assert f"deviated {d['stopped_deviation']:.4g}" in d["verdict_reasons"][1]
    assert "stopped_at_s" not in s  # a run that reached its end


def test_a_teacher_beyond_the_link_s_bound_is_named():
    """x0 = [2000, 1000] on the workbench: the LQR's u exceeds the link's default bound
    (1000 x network.output_scale), the edge refuses those CONTROLs, and the run says so."""
    s = ne.run("linear", overrides={"link.schedule": "always", "plant.x0": [2000.0, 1000.0],
                                    "simulation.duration": 1.0}).summary
    n = s["messages_rejected"]["out_of_bounds"]
    assert n > 0 and s["verdict"] != "ok"
    assert f"{n} message(s) rejected by the edge as out of bounds" in " ".join(
        s["verdict_reasons"])
    t = ne.run("linear", overrides={"link.schedule": "always", "plant.x0": [2000.0, 1000.0],
                                    "simulation.duration": 1.0, "link.u_max": 1e6}).summary
    assert t["messages_rejected"]["out_of_bounds"] == 0
    assert not any("out of bounds" in r for r in t["verdict_reasons"])


def test_the_front_page_verdict_section_runs_what_its_commands_say():
    """Each case's command line parses (--set) to the overrides the case runs, and the
    section is the one the report builds; every verdict but ok has a reason."""
    import shlex

    from neuroedge.config.scenario import parse_set
    from neuroedge.studies import verdicts
    from neuroedge.studies.frontpage import SECTIONS, _load_builtin_sections

    _load_builtin_sections()
    assert SECTIONS["verdicts"][1] is verdicts.verdicts_section
    for _, scenario, overrides in verdicts.CASES:
        argv = shlex.split(verdicts._command(scenario, overrides))
        assert argv[:3] == ["neuroedge", "run", scenario]
        sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
        assert parse_set(sets) == overrides
    sec = verdicts.verdicts_section(None, quick=True)
    assert not sec.failed and len(sec.rows) == len(verdicts.CASES)
    assert all((r["reasons"] == "-") == (r["verdict"] == "ok") for r in sec.rows)


@pytest.mark.parametrize("n", [1, 63, 64, 65, 1000])
def test_the_free_response_is_the_loop_of_products(n):
    from neuroedge.plants.lti import zoh
    from neuroedge.sim.verdict import free_response

    A = np.array([[0.0, 1.0, 0.0], [-2.0, -0.1, 0.3], [0.0, 0.0, -0.5]])
    Ad, _ = zoh(A, np.zeros((3, 1)), 0.01)
    z0 = np.array([1.0, -2.0, 0.5])
    want = np.empty((n, 3))
    want[0] = z0
    for k in range(1, n):
        want[k] = Ad @ want[k - 1]
    np.testing.assert_allclose(free_response(Ad, z0, n), want, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("returns, match", [
    ("none", r"P\.step\(u\) returned None"),
    ("short", r"P\.step\(u\) returned shape \(1,\), expected \(2,\)"),
])
def test_a_plant_whose_step_returns_no_state_is_a_named_error(returns, match):
    """A Python plant that updates its state but returns None (read as NaN: 'diverged') or
    one value of two (broadcast into the records: 'degraded') is an error naming step."""
    from neuroedge import NeuroedgeError

    class P:
        n_states, n_inputs, dt = 2, 1, 0.01

        def __init__(self):
            self.reset()

        def reset(self, x0=None):
            self.state = np.array([5.0, 2.0])
            return self.state

        def step(self, u):
            A = np.array([[0.0, 1.0], [-2.0, 0.0]])
            self.state = self.state + self.dt * (A @ self.state + np.array([0.0, u[0]]))
            return None if returns == "none" else self.state[:1]

    model = ne.LTIPlant([[0, 1], [-2, 0]], [[0], [1]], 0.01, [5.0, 2.0])
    with pytest.raises(NeuroedgeError, match=match):
        ne.run("linear", plant=P(), cloud_model=model, overrides={"simulation.duration": 0.2})


def test_a_plant_run_again_without_reset_is_warned_about():
    """ne.run(plant=p) twice started the second run where the first left p, silently (as
    documented); it now warns, in the summary too. After p.reset(), no warning."""
    import warnings

    from neuroedge.sim.runner import PlantWarning

    p = ne.LTIPlant([[0, 1], [-2, 0]], [[0], [1]], 0.01, [5.0, 2.0])
    short = {"simulation.duration": 0.3}
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlantWarning)
        first = ne.run("linear", plant=p, overrides=short)
    assert "warnings" not in first.summary
    left = p.state.copy()
    assert not np.allclose(left, [5.0, 2.0])
    with pytest.warns(PlantWarning, match="starts where an earlier run left it.*plant.reset()"):
        again = ne.run("linear", plant=p, overrides=short)
    assert again.summary["warnings"][0].startswith("your plant object starts where")
    np.testing.assert_array_equal(again.records.x[0], left)
    p.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlantWarning)
        fresh = ne.run("linear", plant=p, overrides=short)
    np.testing.assert_array_equal(fresh.records.x, first.records.x)


def test_a_run_too_long_for_memory_is_refused_before_anything_is_built(monkeypatch):
    """duration = 1e6 s (1e8 steps) ran for minutes, its cloud's reference growing, before
    the memory check after assembly; the check now comes first, from the scenario alone."""
    import neuroedge.sim.runner as runner
    from neuroedge.sim.records import estimate_bytes

    def never(*a, **k):
        raise AssertionError("assembled")

    monkeypatch.setattr(runner, "assemble", never)
    with pytest.raises(ne.NeuroedgeError, match=r"the run needs about 54.4 GiB of memory "
                                                r"\(network.N = 30, Nb = 30, 100000000 steps"):
        monkeypatch.setattr("neuroedge.sim.records.available_bytes", lambda: 23 * 2**30)
        runner.run("linear", overrides={"simulation.duration": 1e6})
    # the lower bound is the records of one state and one input: below any real run's need
    assert estimate_bytes(10, 1, 1, 30, 30) < estimate_bytes(10, 2, 1, 30, 30)


def test_a_feedback_too_stiff_for_the_sub_step_is_warned_about():
    """k h >= 1 (the parameter's documentation: it must stay well below 1) ran without a word;
    network.k = 1e9 on a rendezvous ran for minutes. It warns, with the sub-steps it needs;
    the event integrator (no sub-step) does not."""
    import warnings

    from neuroedge.sim.runner import ConfigWarning

    with pytest.warns(ConfigWarning, match=r"network.k x h = 1e\+03 >= 1 \(k = 1e\+06, h = "
                                           r"dt / substeps = 0.001 s\).*substeps >= 20000"):
        s = ne.run("linear", overrides={"network.k": 1e6, "simulation.duration": 0.2}).summary
    assert any(w.startswith("network.k x h = 1e+03") for w in s["warnings"])
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConfigWarning)
        ne.run("linear", overrides={"simulation.duration": 0.2})  # k h = 0.5
        ne.run("linear-autonomy", overrides={"network.k": 1e6, "network.integrator": "event",
                                             "simulation.duration": 0.2})


@pytest.mark.parametrize("overrides", [
    {"plant.A": [[-1.0, 0.0], [0.0, -2.0]], "plant.B": [[0.0], [0.0]]},  # u cannot reach it
    {"plant.x0": [0.0, 0.0]},  # at rest: the LQR's u is 0
])
def test_a_run_with_nothing_to_teach_is_not_ok(overrides):
    """B = 0 (LQR gain 0) or x0 = 0: the cloud's u is 0 at every step, every control error is
    undefined (null), and the verdict was ok. It is degraded, with the reason."""
    s = ne.run("linear", overrides={**overrides, "simulation.duration": 0.5}).summary
    assert s["normalized_control_error"] is None
    assert s["verdict"] == "degraded"
    assert s["verdict_reasons"][-1].startswith("nothing to teach: the cloud's u is 0")


def test_the_dataset_records_the_plant_and_controller_that_ran():
    """Your own plant (or controller) replaces the scenario's table in the dataset's
    scenario_toml_json: it recorded the workbench's [plant] for a plant of yours."""
    import json

    def policy(x, t):
        return -np.array([[0.3, 1.1]]) @ x

    p = ne.LTIPlant([[0.0, 1.0], [-5.0, -1.0]], [[0.0], [1.0]], 0.01, [5.0, 2.0])
    r = ne.run("linear", plant=p, controller=policy, overrides={"simulation.duration": 0.5})
    rec = json.loads(r.dataset.attrs["scenario_toml_json"])
    assert rec["plant"]["kind"] == "python" and rec["plant"]["type"].endswith("LTIPlant")
    assert rec["plant"]["A"] == [[0.0, 1.0], [-5.0, -1.0]] and rec["plant"]["x0"] == [5.0, 2.0]
    assert rec["controller"]["type"].endswith("policy")
    plain = json.loads(ne.run("linear", overrides={"simulation.duration": 0.5})
                       .dataset.attrs["scenario_toml_json"])
    assert plain["plant"]["A"] == [[0.0, 1.0], [-2.0, 0.0]] and plain["controller"]["kind"] == "lqr"


def test_a_duration_between_control_steps_is_warned_about():
    """duration = 1.005 at dt = 0.01 ran 100 steps and 1.009 ran 101, without a word."""
    import warnings

    from neuroedge.sim.runner import ConfigWarning

    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        s = ne.run("linear", overrides={"simulation.duration": 1.005}).summary
    msg = ("simulation.duration = 1.005 s is not a whole number of control steps (dt = 0.01 s):"
           " the run is 100 steps, 1 s")
    assert any(w.category is ConfigWarning and str(w.message) == msg for w in got)
    assert msg in s["warnings"]
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConfigWarning)
        ne.run("linear", overrides={"simulation.duration": 1.0})
