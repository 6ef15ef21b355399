"""neuroedge.sim.teaching: rehearsal episodes and probing inputs."""

import numpy as np

from neuroedge.config.specs import TeachingParams
from neuroedge.sim.teaching import probe_signal, rehearsal_initial_states


def test_rehearsal_states_fill_the_box_uniformly():
    tp = TeachingParams(design="rehearsal", episodes=4000, state_range=(2.0, 5.0))
    x0s = rehearsal_initial_states(tp, np.zeros(2), np.random.default_rng(0))
    assert x0s.shape == (4000, 2)
    assert np.all(np.abs(x0s) <= [2.0, 5.0])
    # uniform on [-a, a]: mean 0, variance a^2 / 3 (to sampling error)
    np.testing.assert_allclose(x0s.mean(axis=0), 0.0, atol=0.15)
    np.testing.assert_allclose(x0s.var(axis=0), np.array([4.0, 25.0]) / 3, rtol=0.08)


def test_probe_is_a_bounded_multisine_of_the_declared_frequencies():
    tp = TeachingParams(design="probe", probe_amplitude=0.5, probe_freqs=(0.5, 1.3))
    n, dt = 4000, 0.01
    u_ref = np.full((n, 1), 2.0)
    p = probe_signal(tp, n, dt, u_ref, seed=1)
    assert np.max(np.abs(p)) <= 0.5 * 2.0 + 1e-12
    spec = np.abs(np.fft.rfft(p[:, 0]))
    f = np.fft.rfftfreq(n, dt)
    top = sorted(f[np.argsort(spec)[-2:]])
    np.testing.assert_allclose(top, [0.5, 1.3], atol=1 / (n * dt))
    np.testing.assert_array_equal(p, probe_signal(tp, n, dt, u_ref, seed=1))  # seeded


def test_lqr_episodes_are_the_cloud_episodes_bit_for_bit():
    """The rehearsal table of an LQR cloud, every episode at once
    (LQRController.rollout_many), is the table of the policy-call loop of
    CloudService.episodes to the last bit, on both built-in models."""
    import pytest

    from neuroedge import NeuroedgeError
    from neuroedge.config.scenario import load_scenario
    from neuroedge.sim.assembly import assemble

    for name in ("linear-autonomy", "rendezvous-autonomy"):
        s = assemble(load_scenario(name))
        x0s = rehearsal_initial_states(s.teaching, s.x0, np.random.default_rng(3))[:6]
        lqr_policy = s.cloud.policy
        s.cloud.policy = lambda x, t, p=lqr_policy: p(x, t)  # a plain callable: one call a step
        want = s.cloud.episodes(x0s, 7.0, 0.5)
        s.cloud.policy = lqr_policy
        assert hasattr(lqr_policy, "rollout_many")
        got = s.cloud.episodes(x0s, 7.0, 0.5)
        for a, b in zip(want, got, strict=True):
            assert a.shape == b.shape and np.array_equal(a, b)
        with pytest.raises(NeuroedgeError, match="non-finite"):
            s.cloud.episodes(np.full_like(x0s, np.inf), 1.0, 0.5)


def test_a_subclass_that_changes_the_policy_gets_its_own_rehearsal_table():
    """A subclass of LQRController with its own __call__ (and no rollout_many of its own) is
    rehearsed by calling it, not by the base class's batched loop of -K x."""
    from neuroedge.config.scenario import load_scenario
    from neuroedge.control.lqr import LQRController
    from neuroedge.link.cloud import own_loop
    from neuroedge.sim.assembly import assemble

    class Half(LQRController):
        def __call__(self, x, t=0.0):
            return 0.5 * super().__call__(x, t)

    s = assemble(load_scenario("linear-autonomy"))
    x0s = rehearsal_initial_states(s.teaching, s.x0, np.random.default_rng(3))[:3]
    base = s.cloud.policy
    half = Half.__new__(Half)
    half.K = base.K
    assert own_loop(base, "rollout_many") is not None and own_loop(half, "rollout_many") is None
    s.cloud.policy = half
    _, _, us = s.cloud.episodes(x0s, 2.0, 0.5)
    s.cloud.policy = lambda x, t: 0.5 * (-base.K @ x)
    _, _, want = s.cloud.episodes(x0s, 2.0, 0.5)
    np.testing.assert_array_equal(us, want)
