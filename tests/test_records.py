"""neuroedge.sim.records: per-step records and their truncation at a failed run's end."""

import numpy as np

from neuroedge.sim.records import allocate


def test_allocate_shapes_and_initial_state():
    rec = allocate(10, 3, 2, 7, 5, 0.01, [1.0, 2.0, 3.0])
    assert rec.x.shape == (11, 3) and rec.u_hat.shape == (10, 2)
    assert rec.spikes.shape == (10, 7) and rec.omega_row.shape == (10, 5)
    np.testing.assert_allclose(rec.x[0], [1, 2, 3])
    np.testing.assert_allclose(rec.t, np.arange(10) * 0.01)
    assert rec.n_run == 10 and rec.truncated() is rec


def test_truncated_keeps_the_steps_run_and_one_more_state():
    rec = allocate(10, 2, 1, 4, 4, 0.01, [0.0, 0.0])
    rec.x[:] = np.arange(11)[:, None]
    rec.n_end = 6
    t = rec.truncated()
    assert t.n_run == 6 and t.t.size == 6 and t.u_hat.shape == (6, 1)
    np.testing.assert_array_equal(t.x[:, 0], np.arange(7))  # states 0..6: after step 5
