"""neuroedge.sim.runner: ``run`` with your own plant and controller equals the scenario's."""

import numpy as np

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
