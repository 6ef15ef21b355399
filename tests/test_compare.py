"""The conventional edge and the side-by-side comparison (neuroedge.studies.compare)."""

import numpy as np
import pytest

from neuroedge.config.scenario import load_scenario
from neuroedge.control.cbf import CBFSafetyFilter
from neuroedge.control.lqr import LQRController
from neuroedge.control.obstacles import SphereObstacle
from neuroedge.energy import EnergyModel, OpCount, cbf_sphere_ops, conventional_edge_energy, lqr_ops
from neuroedge.errors import NeuroedgeError
from neuroedge.plants.cw import cw_matrices, mean_motion
from neuroedge.sim.assembly import assemble
from neuroedge.studies.compare import ConventionalEdge, compare_scenario, fly

MODEL = EnergyModel()


def test_lqr_energy_per_step_is_the_mac_count_times_horowitz():
    # the workbench: u = -K x with K 1 x 2 is 2 multiply-accumulates, 2 x 4.6 pJ
    assert lqr_ops(1, 2).energy_pJ(MODEL) == pytest.approx(9.2)
    # the rendezvous: K 3 x 6, 18 MACs
    assert lqr_ops(3, 6).energy_pJ(MODEL) == pytest.approx(18 * 4.6)
    e = conventional_edge_energy(MODEL, lqr_ops(1, 2), 1000, 160)
    assert e["energy_compute_pJ"] == pytest.approx(9200.0)
    assert e["energy_radio_J"] == pytest.approx(160 * 8 * 5e-8)


def test_cbf_energy_per_step_by_hand():
    # counted by hand from the closed form, m = 3, nx = 6, a moving sphere:
    # MAC: K x 18, A_p x and A_p A x 36, centre 3, four 3-dots 12, g 9, f 2, |g| 3,
    #      g.u_nom 3, u update 3 = 89; mult: 2 g (3), h_dot 1, f 1, g/|g| 3, lo 1 = 9;
    # add: d 3, w 3, h 1, f 1, lo - g.u 1 = 9; 1 division, 1 square root, 2 compares
    ops = cbf_sphere_ops(3, 6, moving=True)
    assert ops == OpCount(mac=89, mult=9, add=9, div=1, sqrt=1, compare=2)
    want = 89 * 4.6 + 9 * 3.7 + (9 + 2) * 0.9 + (5 + 5) * 3.7  # div, sqrt = 5 mults each
    assert ops.energy_pJ(MODEL) == pytest.approx(want) == pytest.approx(489.6)
    static = cbf_sphere_ops(3, 6, moving=False)  # no centre update, w = A_p x
    assert static == OpCount(mac=86, mult=9, add=6, div=1, sqrt=1, compare=2)


def test_fp32_lqr_edge_follows_the_float64_cloud_within_fp32_rounding():
    scn = load_scenario("linear")
    system = assemble(scn)
    edge = ConventionalEdge(system.policy, scn.dt)
    x, u = fly(edge, system.plant, system.x0, scn.n_steps, scn.dt)
    x_ref = system.cloud.x_ref
    x0n = np.linalg.norm(system.x0)
    diff = np.max(np.abs(x - x_ref))
    # fp32 rounding: eps32 = 1.2e-7 relative; the stable loop does not amplify it much
    assert diff < 1e-6 * x0n
    assert diff > 1e-12  # the edge did compute in fp32, not in float64
    # u itself: within a few fp32 ulps of the float64 gain times the state
    u64 = np.array([system.policy(xi) for xi in x[:-1]])
    bound = 4 * np.finfo(np.float32).eps * np.abs(system.policy.K).sum() * np.abs(x[:-1]).max()
    assert np.max(np.abs(u - u64)) < bound


def _cbf(solver, velocity=(0.0, 0.0, 0.0)):
    A, B = cw_matrices(mean_motion())
    nom = LQRController(A, B, 1e-6 * np.eye(6), np.eye(3))
    return CBFSafetyFilter(nom, [SphereObstacle([8.0, 1.0, -1.0], 4.5, velocity)], A, B, 0.01,
                           0.12, 0.27, solver=solver, margin=0.5)


@pytest.mark.parametrize("velocity", [(0.0, 0.0, 0.0), (-0.07, 0.18, 0.005)])
def test_fp32_cbf_edge_matches_closed_form_and_osqp(velocity):
    rng = np.random.default_rng(3)
    exact, osqp = _cbf("closed-form", velocity), _cbf("osqp", velocity)
    edge = ConventionalEdge(exact, 0.01)
    active = 0
    for _ in range(300):
        x = np.concatenate([[8.0, 1.0, -1.0] + rng.uniform(-12, 12, 3), rng.uniform(-1, 1, 3)])
        t = float(rng.uniform(0, 30))
        u64, ue, uo = exact(x, t), edge(x, t), osqp(x, t)
        active += exact.active_log[-1]
        scale = np.abs(u64).max() + 1e-3
        assert np.max(np.abs(ue - u64)) < 1e-4 * scale  # fp32 against the float64 closed form
        assert np.max(np.abs(ue - uo)) < 1e-4 * scale  # and against OSQP
    assert 30 < active < 270  # both branches of the filter were exercised


def test_conventional_edge_refuses_what_it_does_not_compute():
    A, B = cw_matrices(mean_motion())
    nom = LQRController(A, B, 1e-6 * np.eye(6), np.eye(3))
    two = CBFSafetyFilter(nom, [SphereObstacle([8, 1, -1], 4.5), SphereObstacle([30, 1, -1], 2)],
                          A, B, 0.01, 0.12, 0.27, solver="osqp")
    with pytest.raises(NeuroedgeError, match="one sphere"):
        ConventionalEdge(two, 0.01)
    boxed = CBFSafetyFilter(nom, [SphereObstacle([8, 1, -1], 4.5)], A, B, 0.01, 0.12, 0.27,
                            solver="osqp", u_max=0.1)
    with pytest.raises(NeuroedgeError, match="without a box"):
        ConventionalEdge(boxed, 0.01)
    with pytest.raises(NeuroedgeError, match="LQR"):
        ConventionalEdge(lambda x, t: -x, 0.01)


def test_compare_workbench_rows():
    r = compare_scenario("linear-autonomy")
    rows = {row["alternative"]: row for row in r["rows"]}
    conv = rows["conventional edge (fp32 LQR)"]
    # HELLO up, WELCOME down, CONFIG down with K's 2 floats: 48 + 48 + 48 + 16 bytes
    assert conv["bytes"] == 160 and conv["messages_down"] + conv["messages_up"] == 3
    assert conv["energy_compute_pJ"] == pytest.approx(1000 * 9.2)
    assert conv["verdict"] == "ok" and conv["normalized_control_error_after_cut"] < 1e-5
    cut = rows["cloud alone, link cut at 3 s"]
    assert cut["normalized_control_error_after_cut"] == pytest.approx(1.0)  # u = 0 after the cut
    up = rows["cloud alone, link up"]
    assert up["messages_up"] == up["messages_down"] == 1001
    assert up["state_deviation_max"] == pytest.approx(0.0, abs=1e-12)
    snn = rows["spiking edge"]
    assert snn["energy_loihi_pJ"] > snn["energy_spikes_pJ"] > 0
    assert len(r["findings"]) >= 3


def test_cli_compare_and_suite_write_their_json_and_refuse_bad_input(tmp_path, capsys):
    import json

    from neuroedge.cli.main import main

    out = tmp_path / "c"
    assert main(["compare", "linear-autonomy", "--set", "simulation.duration=4",
                 "--out", str(out)]) == 0
    d = json.loads((out / "compare.json").read_text())
    assert d["scenarios"][0]["overrides"] == {"simulation.duration": 4}
    assert [r["alternative"] for r in d["scenarios"][0]["rows"]] == [
        "cloud alone, link up", "cloud alone, link cut at 3 s", "conventional edge (fp32 LQR)",
        "spiking edge"]
    assert main(["compare", "no-such", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()
    assert main(["suite", "--seeds", "1", "--plant", "vanderpol", "--condition", "nominal",
                 "--out", str(tmp_path / "s")]) == 0
    s = json.loads((tmp_path / "s" / "suite.json").read_text())
    assert len(s["records"]) == 1 and s["table"][0]["conventional"] == {"ok": 1}
    assert main(["suite", "--condition", "windy", "--out", str(tmp_path / "y")]) == 2
    assert "unknown suite condition" in capsys.readouterr().err


def test_front_page_sections_of_compare_and_suite(tmp_path):
    from neuroedge.studies.compare import compare_section
    from neuroedge.studies.frontpage import SECTIONS, _load_builtin_sections
    from neuroedge.studies.suite import suite_section

    _load_builtin_sections()
    assert SECTIONS["compare"][1] is compare_section
    assert SECTIONS["suite"][1] is suite_section
    sec = compare_section(tmp_path, quick=True)
    assert not sec.failed and all(p.exists() for p in sec.figures.values())
    assert {r["scenario"] for r in sec.rows} == {"linear", "linear-autonomy"}
    assert "**linear-autonomy**" in sec.text
    sec = suite_section(tmp_path, quick=True)
    assert not sec.failed and len(sec.rows) == 6
    assert {r["condition"] for r in sec.rows} == {"nominal"}


def test_zoo_records_carry_the_conventional_edge_beside_the_spiking_one():
    from neuroedge.studies.zoo import run_plant, zoo_table

    rec = run_plant("pendulum", 0)  # nonlinear: judged against the cloud's policy on the plant
    assert rec["conv_verdict"] == "ok" and rec["cloud_holds"]
    assert rec["conv_error_after_cut"] < 1e-5  # fp32 rounding of the cloud's own policy
    assert rec["conv_messages"] == 3
    assert zoo_table([rec])[0]["conventional"] == {"ok": 1}
