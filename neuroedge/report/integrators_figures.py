"""Figure of the integrator comparison (:mod:`neuroedge.studies.integrators`), from plain arrays."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from neuroedge.io import save_figure  # noqa: E402


def convergence_figure(h_ms, weight_dist, spike_diff_pct, path: Path) -> Path:
    """The sub-stepped kernel's distance to the event-driven run against its sub-step.

    Parameters
    ----------
    h_ms : sequence of float
        Sub-steps (ms).
    weight_dist : sequence of float
        ``|Omega_s - Omega_s,event| / |Omega_s,event|`` at each sub-step.
    spike_diff_pct : sequence of float
        Spike count difference to the event run (%) at each sub-step.
    path : Path
        Where to write the PNG.

    Returns
    -------
    Path
        ``path``.
    """
    h = np.asarray(h_ms, float)
    fig, ax = plt.subplots(figsize=(5.2, 3.6))
    ax.loglog(h, weight_dist, "o-", label="learned weights: relative distance")
    ax.loglog(h, np.maximum(np.abs(spike_diff_pct) / 100.0, 1e-12), "s--",
              label="spike count: relative difference")
    ref = weight_dist[0] * h / h[0]
    ax.loglog(h, ref, "k:", lw=1, label="slope 1 (first order)")
    ax.set_xlabel("sub-step h (ms)")
    ax.set_ylabel("difference to the event-driven run")
    ax.invert_xaxis()
    ax.legend(fontsize=7)
    return save_figure(fig, path)
