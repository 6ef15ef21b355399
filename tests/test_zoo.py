"""The plant zoo: each plant against an independent reference, and the auto scenario on it."""

from __future__ import annotations

import numpy as np
import pytest

import neuroedge as ne
from neuroedge.errors import NeuroedgeError
from neuroedge.plants import zoo


def test_zoo_has_the_plants_the_issue_asks_for():
    shapes = {z.name: (z.cloud_model.n_states, z.cloud_model.n_inputs) for z in zoo.zoo()}
    assert shapes == {"cartpole": (4, 1), "pendulum": (2, 1), "motor": (3, 1),
                      "two-mass": (4, 2), "cw": (6, 3)}


def test_cartpole_is_open_loop_unstable_with_the_textbook_pole():
    z = zoo.get("cartpole")
    ev = np.linalg.eigvals(z.cloud_model.A)
    # linearised cart-pole: theta'' = (M + m) g / (M l) theta - u / (M l)
    assert ev.real.max() == pytest.approx(np.sqrt(1.1 * 9.81 / 0.5), rel=1e-9)


def test_pendulum_linearisation_matches_a_finite_difference_jacobian_of_its_step():
    p = zoo.InvertedPendulum(dt=0.01, x0=(0.0, 0.0))
    lin = p.linearisation()
    J = np.zeros((2, 2))
    h = 1e-6
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        p.reset(e)
        xp = p.step([0.0])
        p.reset(-e)
        xm = p.step([0.0])
        J[:, i] = (xp - xm) / (2 * h)
    np.testing.assert_allclose(J, lin.Ad, rtol=1e-6, atol=1e-9)
    p.reset([0.0, 0.0])
    Bfd = p.step([h]) / h
    np.testing.assert_allclose(Bfd, lin.Bd[:, 0], rtol=1e-4)


def test_pendulum_rk4_matches_scipy_on_the_nonlinear_ode():
    from scipy.integrate import solve_ivp

    p = zoo.InvertedPendulum(dt=0.01, x0=(0.3, 0.0))
    for _ in range(50):
        p.step([-2.0])
    sol = solve_ivp(lambda t, x: [x[1], 9.81 * np.sin(x[0]) - 0.1 * x[1] - 2.0], (0, 0.5),
                    [0.3, 0.0], rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(p.state, sol.y[:, -1], atol=1e-8)


def test_motor_has_an_integrator_and_two_mass_is_lightly_damped():
    ev = np.linalg.eigvals(zoo.get("motor").cloud_model.A)
    assert np.min(np.abs(ev)) < 1e-12
    ev = np.linalg.eigvals(zoo.get("two-mass").cloud_model.A)
    zeta = -ev.real / np.abs(ev)
    assert np.all(zeta > 0) and np.all(zeta < 0.05)


def test_unknown_zoo_plant():
    with pytest.raises(NeuroedgeError, match="zoo plant"):
        zoo.get("unicycle")


@pytest.mark.parametrize("name", ["two-mass", "pendulum"])
def test_auto_on_zoo_plants_nobody_tuned_for(name):
    z = zoo.get(name)
    K = ne.lqr(z.cloud_model.A, z.cloud_model.B, z.Q, z.R)
    res = ne.run("auto", plant=z.plant, controller=lambda x, t: -K @ x,
                 cloud_model=z.cloud_model,
                 overrides={"simulation.duration": z.duration,
                            "link.schedule": f"handover:{z.handover}"})
    s = res.summary
    assert s["verdict"] == "ok", s["verdict"]
    assert s["ready_at_s"] is not None and s["handover_at_s"] <= z.handover
    x0 = np.linalg.norm(res.records.x[0])
    dev = np.linalg.norm(res.records.x[:-1] - res.dataset["x_ref"].values, axis=1)
    n_ho = int(round(s["handover_at_s"] / 0.01))
    assert dev[n_ho:].max() <= 0.05 * x0


@pytest.mark.parametrize("seed", [0, 6])
def test_a_configured_edge_gets_its_config_through_loss_before_the_manoeuvre(seed):
    """The pendulum's configured edge at link.loss = 0.3 each way: with the session opened
    0.5 s before t = 0, seeds 0 and 6 (and 4 more of 20) stopped with "no configuration
    (CONFIG) before t = 0". A configured edge's session now opens 3 s before t = 0, and a
    HELLO is answered with the CONFIG too, so the edge is configured and runs."""
    from neuroedge.studies.zoo import run_plant

    r = run_plant("pendulum", seed, {"link.loss": 0.3, "simulation.duration": 0.3,
                                     "link.schedule": "handover:0.2"})
    assert r["verdict"] is not None
    assert isinstance(r["verdict_reasons"], list)
    assert bool(r["verdict_reasons"]) == (r["verdict"] != "ok")  # zoo.json says why


def test_zoo_cli_prints_one_table_and_writes_json(tmp_path, capsys):
    import json

    from neuroedge.cli.main import main

    rc = main(["zoo", "--seeds", "1", "--plant", "two-mass", "--out", str(tmp_path)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "two-mass" in text and "ok 1/1" in text and "(causal)" in text
    data = json.loads((tmp_path / "zoo.json").read_text())
    assert data["table"][0]["plant"] == "two-mass" and len(data["records"]) == 1
    rec, row = data["records"][0], data["table"][0]
    # both errors after the cut: the end-of-step one and the causal one (the u the plant held)
    assert rec["normalized_control_error_applied_after_cut"] > 0
    assert row["error_after_cut_causal_median"] == rec["normalized_control_error_applied_after_cut"]


def test_front_page_section_of_the_zoo(tmp_path):
    """The zoo's section alone (the whole report, every section, is the reproduce test's)."""
    from neuroedge.studies.frontpage import SECTIONS, _load_builtin_sections
    from neuroedge.studies.zoo import zoo_section

    _load_builtin_sections()
    assert SECTIONS["zoo"][1] is zoo_section  # the one the report builds
    sec = zoo_section(tmp_path, quick=True)
    assert "nobody tuned" in sec.title
    assert not sec.failed, sec.text
    assert {r["plant"] for r in sec.rows} == {"cartpole", "pendulum", "motor", "two-mass"}
    assert all(p.exists() for p in sec.figures.values())


def test_zoo_cli_takes_scenario_keys_for_every_plant(tmp_path, capsys):
    """``neuroedge zoo --set KEY=VALUE`` runs every plant with the key (recorded in
    zoo.json); an unknown key is a one-line error before anything runs."""
    import json

    from neuroedge.cli.main import main

    out = tmp_path / "zoo"
    rc = main(["zoo", "--plant", "motor", "--seeds", "1", "--set", "link.loss=0.2",
               "--set", "simulation.duration=1.0", "--out", str(out)])
    assert rc in (0, None)
    doc = json.loads((out / "zoo.json").read_text())
    assert doc["overrides"] == {"link.loss": 0.2, "simulation.duration": 1.0}
    (rec,) = doc["records"]
    assert rec["plant"] == "motor" and rec["duration"] == 1.0
    assert "link.loss=0.2" in capsys.readouterr().out
    rc = main(["zoo", "--plant", "motor", "--seeds", "1", "--set", "link.bogus=1",
               "--out", str(tmp_path / "bad")])
    assert rc == 2 and not (tmp_path / "bad").exists()


def test_zoo_checks_its_output_folder_before_running(tmp_path, capsys):
    from neuroedge.cli.main import main

    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["zoo", "--plant", "motor", "--seeds", "1", "--out", str(f)]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


@pytest.mark.parametrize("key,value", [("controller.Q", 100.0), ("plant.x0", [0.1, 0.1])])
def test_a_set_of_the_zoo_plants_own_tables_is_refused(key, value):
    """zoo --set controller.Q=100 or plant.x0 was accepted, listed in zoo.json's overrides and
    ignored: each zoo plant runs with its own model, start state and LQR."""
    from neuroedge.studies.zoo import zoo_study

    with pytest.raises(NeuroedgeError, match=rf"--set {key}: the zoo runs each plant"):
        zoo_study(1, ["motor"], overrides={key: value})


def test_run_refuses_overrides_of_the_table_your_own_plant_replaces():
    import neuroedge as ne

    p = ne.LTIPlant([[0.0, 1.0], [-5.0, -1.0]], [[0.0], [1.0]], 0.01, [5.0, 2.0])
    with pytest.raises(NeuroedgeError, match=r"overrides set plant.x0, but the run's plant is "
                                             r"your own"):
        ne.run("linear", plant=p, overrides={"plant.x0": [1.0, 0.0]})
    with pytest.raises(NeuroedgeError, match=r"overrides set controller, but the run's "
                                             r"controller is your own"):
        ne.run("linear", controller=lambda x, t: -x[:1], overrides={"controller": {"R": 2.0}})
