"""The autonomous edge run ahead of its monitor (neuroedge.sim.loop.run_reviewed): the
compiled kernel steps a long span in one call and the monitor reviews it in one vectorized
pass; on an event or a failed state the network is put back and re-run. The result must be
the one of one block and one review per ``monitor_every`` steps, bit for bit."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

import neuroedge as ne
import neuroedge.sim.loop as loop
from neuroedge.config.specs import SafetyParams
from neuroedge.sim.monitor import Monitor

WB_A, WB_B, X0 = [[0.0, 1.0], [-2.0, 0.0]], [[0.0], [1.0]], [5.0, 2.0]


def _states(rng, k, nx):
    """A random walk of states with, sometimes, a jump, a decay or a NaN row."""
    x = np.cumsum(rng.normal(0.0, 0.05, size=(k, nx)), axis=0) + rng.normal(0, 0.5, nx)
    if rng.random() < 0.3:
        x *= np.exp(-np.linspace(0, rng.uniform(0, 5), k))[:, None]
    if rng.random() < 0.3:
        x[rng.integers(k)] *= rng.uniform(2, 20)
    if rng.random() < 0.2:
        x[rng.integers(k):] = np.nan
    return x


def test_one_pass_over_the_chunks_is_the_reviews_one_after_the_other():
    for seed in range(300):
        _one_pass_against_reviews(seed)


def _one_pass_against_reviews(seed):
    rng = np.random.default_rng(seed)
    every, nx = int(rng.integers(1, 12)), int(rng.integers(1, 5))
    params = SafetyParams(monitor_every=every, envelope_factor=float(rng.uniform(1.0, 3.0)),
                          growth_factor=float(rng.uniform(1.0001, 1.5)),
                          growth_floor=float(rng.uniform(1e-3, 0.3)))
    mon = Monitor(params, rng.uniform(0.5, 2.0, nx))
    mon.taught(rng.normal(0.0, 1.0, size=(5, nx)))
    if rng.random() < 0.5:  # a running minimum from an earlier review
        mon.review(rng.normal(0.0, 0.3, size=(every, nx)), 0, 0.01)
    one, seq = copy.deepcopy(mon), copy.deepcopy(mon)
    k = int(rng.integers(1, 15 * every))
    x, n0 = _states(rng, k, nx), int(rng.integers(0, 1000))

    got = one.review_chunks(x, n0, every, 0.01)
    want = None
    for c in range(0, k, every):
        want = seq.review(x[c:c + every], n0 + c, 0.01)
        if want is not None:
            break
    assert got == want, seed
    assert one.events == seq.events, seed
    assert one._zmin == seq._zmin or (math.isinf(one._zmin) and math.isinf(seq._zmin)), seed


def _run(monkeypatch, span, name, overrides, plant=None):
    monkeypatch.setattr(loop, "SPECULATE_STEPS", span)
    kw = {} if plant is None else {
        "plant": ne.LTIPlant(plant, WB_B, 0.01, X0),
        "cloud_model": ne.LTIPlant(WB_A, WB_B, 0.01, X0)}
    return ne.run(name, overrides=overrides, **kw)


CASES = {
    # the monitor asks the cloud back three times with the link up, then the safe mode
    "cloud-back-then-safe-mode": ("linear-autonomy", {
        "link.schedule": "handover:8.0", "safety.growth_factor": 1.0001,
        "safety.growth_floor": 1e-9}, None),
    # left the envelope, the cloud asked back (both integrators)
    "left-envelope": ("linear-autonomy", {
        "link.schedule": "handover:8.0", "safety.envelope_factor": 0.2}, None),
    "left-envelope-event": ("linear-autonomy", {
        "link.schedule": "handover:8.0", "safety.envelope_factor": 0.2,
        "network.integrator": "event"}, None),
    # an event after the cut: the safe mode from there
    "safe-mode": ("linear-autonomy", {
        "safety.growth_factor": 1.0001, "safety.growth_floor": 1e-9}, None),
    # the plant is not the cloud's model: it runs away after the cut, the run ends there
    "diverged": ("linear-autonomy", {
        "safety.envelope_factor": 1e6, "safety.growth_factor": 1e6,
        "simulation.duration": 60.0}, [[0.0, 1.0], [-2.0, 0.8]]),
    "nominal": ("rendezvous-autonomy", {"simulation.duration": 120.0}, None),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_running_ahead_changes_nothing(monkeypatch, case):
    name, ov, plant = CASES[case]
    ahead = _run(monkeypatch, 4096, name, ov, plant)
    one_by_one = _run(monkeypatch, 1, name, ov, plant)  # one review's span at a time
    a, b = ahead.records, one_by_one.records
    for k in ("x", "u_hat", "u_applied", "u_plant", "spikes", "omega_row", "taught"):
        assert np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True), k
    assert (a.n_end, a.safe_from, a.handover_at) == (b.n_end, b.safe_from, b.handover_at)
    sa, sb = ahead.summary, one_by_one.summary
    assert sa["monitor_events"] == sb["monitor_events"]
    for k in ("spikes", "verdict", "messages_down", "messages_up", "ended_at_s",
              "state_deviation_max", "normalized_control_error"):
        assert sa[k] == sb[k], k
    if case != "nominal":
        assert sa["verdict"] != "ok" or sa["monitor_events"], "the case tests nothing"
