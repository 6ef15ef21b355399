"""neuroedge.sim.loop: the closed loop talks to the cloud only through the link and follows the
schedule."""

import numpy as np

import neuroedge as ne
from neuroedge.link import InProcessLink, Schedule
from neuroedge.sim.loop import closed_loop


def _loop(schedule: str, steps: int = 300):
    scn = ne.load_scenario("linear-autonomy", {"simulation.duration": steps * 0.01})
    sysm = ne.assemble(scn)
    link = InProcessLink(sysm.cloud, scn.faults, seed=0)
    net = ne.EdgeNetwork(scn.network, 1, 2, scn.dt)
    sched = Schedule.parse(schedule, 50, 50)
    rec = closed_loop(net, sysm.plant, link, sched, n_steps=scn.n_steps, dt=scn.dt,
                      e_th=sysm.e_th, cloud_mode="model", k_anneal=None)
    return rec, link, sysm


def test_always_is_taught_every_step_with_the_clouds_u():
    rec, link, sysm = _loop("always")
    assert rec.taught.all() and rec.received.all()
    np.testing.assert_array_equal(rec.u_teacher, sysm.cloud.u_ref)
    assert link.stats.messages_down >= rec.t.size


def test_nothing_crosses_the_link_after_the_cut():
    rec, link, _ = _loop("teach:1.0")
    cut = 100
    assert rec.taught[:cut].all() and not rec.taught[cut:].any()
    assert not rec.received[cut:].any()
    steps = link.log.table()["step"]
    assert steps.size > 0 and steps.max() < cut


def test_the_plant_follows_its_exact_discretisation():
    """x[n+1] = Ad x[n] + Bd u_plant[n] for the u the plant actually held."""
    rec, _, sysm = _loop("always", steps=100)
    Ad, Bd = sysm.plant.Ad, sysm.plant.Bd
    pred = rec.x[:-1] @ Ad.T + rec.u_plant @ Bd.T
    np.testing.assert_allclose(rec.x[1:], pred, rtol=1e-10, atol=1e-12)
