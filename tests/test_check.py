"""The periodic check of the seed schedule (``link.check``): the seed's literal check lets an
offset below e_th accumulate; the predictive check does not (issue 11)."""

from __future__ import annotations

import pytest

import neuroedge as ne
from neuroedge.errors import NeuroedgeError
from neuroedge.link import Schedule
from neuroedge.studies.reproduce import claim, tolerance_text, within


def test_check_option_parsed_and_validated():
    assert Schedule.parse("seed").check == "predictive"
    assert Schedule.parse("seed", check="seed").check == "seed"
    scn = ne.load_scenario("linear", {"link.check": "seed"})
    assert scn.schedule.check == "seed"
    for bad in ({"link.check": "window"}, {"link.check_sum": 0}, {"link.check_sum": True}):
        with pytest.raises(NeuroedgeError, match="link.check"):
            ne.load_scenario("linear", bad)


def test_seed_check_accumulates_the_predictive_one_does_not():
    """Seed 0 of the moving-obstacle rendezvous: under the seed's literal check the chaser
    ends more than 0.5 m from the target; the predictive check ends within 0.5 m at less
    than 4/3 of the link duty cycle."""
    # the cloud of the published seeds 0-9 table, OSQP, without the edge shield (which
    # deflects the plan): one seed's final error under the
    # literal check is sensitive to the cloud's reference at the solver's tolerance (seed 0:
    # 0.59 m with OSQP at eps 1e-9, 0.23 m at eps 3e-9, 0.14 m with the closed form, whose
    # reference is OSQP's to 1e-7 m); the predictive check's is not (0.33 m with either)
    osqp = {"controller.solver": "osqp", "shield.enabled": False}  # the check alone
    first = ne.run("rendezvous-moving", overrides={"link.check": "seed", **osqp},
                   compare_free=False)
    lit = first.summary
    # the same cloud (its OSQP reference computed once; the digest checks it is the same)
    pre = ne.run("rendezvous-moving", overrides=osqp, compare_free=False,
                 cloud_reference=first.cloud_reference).summary
    assert lit["link_check"] == "seed" and pre["link_check"] == "predictive"
    assert lit["final_position_error_m"] > 0.5
    assert pre["final_position_error_m"] < 0.5
    assert pre["link_duty_cycle"] <= 4 / 3 * lit["link_duty_cycle"]


@pytest.mark.parametrize("measured, seed, tol, ok", [
    (1.09e5, 1e5, ("rel", 0.10), True),
    (1.2e5, 1e5, ("rel", 0.10), False),      # +20 % is not within 10 %
    (0.86e5, 1e5, ("rel", 0.10), False),     # -14 % neither
    (0.0, 2.2, ("abs", 0.5), False),         # converged at 0 s is not "by 2.2 s"
    (1.9, 2.2, ("abs", 0.5), True),
    ([2.0, 2.6], [2.2, 2.5], ("abs", 0.5), True),
    ([2.0, 3.1], [2.2, 2.5], ("abs", 0.5), False),
    (0.0, 2.0, ("max", 2.0), True),          # "under 2 s"
    (3.0, None, ("range", 2.5, 7.5), True),
    (8.0, None, ("range", 2.5, 7.5), False),
])
def test_reproduced_only_within_its_tolerance(measured, seed, tol, ok):
    c = claim("x", seed, measured, tol, "why")
    assert c["verdict"] == ("reproduced" if ok else "differs")
    assert c["tolerance"] == tolerance_text(tol)
    assert within(measured, seed, tol) is ok


def test_nothing_measured_is_not_reproducible():
    assert claim("x", 1.0, float("nan"), ("rel", 0.1), "why")["verdict"] == (
        "not reproducible as stated")
    assert tolerance_text(("rel", 0.25)) == "±25 %" and tolerance_text(("max", 2)) == "<= 2"
