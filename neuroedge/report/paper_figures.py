"""The seed's multi-run figures: Fig. 3 and 4 over N = 5, 15, 30; Fig. 6 for N = 10 and 50."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from neuroedge.io import save_figure as _save  # noqa: E402

COLORS = ["tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]


def fig3_states_over_N(runs: dict, path: Path) -> Path:
    """Seed Fig. 3: plant states for several N against the cloud's states; below each state,
    the deviation ``x - x_ref`` per N (the curves above lie on top of each other)."""
    first = next(iter(runs.values()))
    nx = first.sizes["state"]
    fig, axes = plt.subplots(2 * nx, 1, figsize=(9, 2.6 * 2 * nx + 0.6), sharex=True,
                             squeeze=False, constrained_layout=True)
    for q in range(nx):
        ax, axd = axes[2 * q, 0], axes[2 * q + 1, 0]
        ax.plot(first.time, first.x_ref[:, q], color="tab:blue", lw=2, label="cloud")
        for c, (N, ds) in zip(COLORS, runs.items(), strict=False):
            ax.plot(ds.time, ds.x[:, q], color=c, lw=1, ls="--", label=f"plant, N = {N}")
            axd.plot(ds.time, ds.x[:, q] - ds.x_ref[:, q], color=c, lw=1, label=f"N = {N}")
        ax.set_ylabel(f"$x_{q + 1}$")
        axd.set_ylabel(f"$x_{q + 1} - x_{{{q + 1},ref}}$")
        axd.axhline(0, color="0.6", lw=0.6)
    axes[0, 0].legend(fontsize=9)
    axes[1, 0].legend(fontsize=9)
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].set_title("Fig. 3: plant states under the SNN's u_hat against the cloud; "
                         "below each, the deviation per N")
    return _save(fig, Path(path))


def fig4_control_over_N(runs: dict, path: Path) -> Path:
    """Seed Fig. 4: u_hat for several N against the cloud's u; below, ``u - u_hat`` per N."""
    first = next(iter(runs.values()))
    fig, (ax, axd) = plt.subplots(2, 1, figsize=(9, 6.4), sharex=True,
                                  constrained_layout=True)
    ax.plot(first.time, first.u[:, 0], color="tab:blue", lw=2, label="u (cloud)")
    for c, (N, ds) in zip(COLORS, runs.items(), strict=False):
        nce = float(ds.attrs.get("summary.normalized_control_error", float("nan")))
        nca = float(ds.attrs.get("summary.normalized_control_error_applied", float("nan")))
        ax.plot(ds.time, ds.u_hat[:, 0], color=c, lw=0.9,
                label=f"u_hat, N = {N} (norm. error {nce:.3f}, causal {nca:.3f})")
        axd.plot(ds.time, ds.u[:, 0] - ds.u_hat[:, 0], color=c, lw=0.8, label=f"N = {N}")
    ax.set_ylabel("u")
    axd.set_ylabel(r"$u - \hat u$")
    axd.set_xlabel("time (s)")
    axd.axhline(0, color="0.6", lw=0.6)
    ax.legend(fontsize=9)
    axd.legend(fontsize=9)
    ax.set_title("Fig. 4: control signal reproduced by the SNN; below, the error per N")
    return _save(fig, Path(path))


def fig6_weights_over_N(runs: dict, path: Path) -> Path:
    """Seed Fig. 6: first row of Omega_s over time, one panel per N."""
    fig, axes = plt.subplots(len(runs), 1, figsize=(7, 2.6 * len(runs)), sharex=True,
                             squeeze=False)
    for ax, (N, ds) in zip(axes[:, 0], runs.items(), strict=False):
        ax.plot(ds.time, ds.omega_s_row0, lw=0.8)
        taught = ds.taught.values.astype(bool)
        ax.fill_between(ds.time, 0, 1, where=~taught, color="0.9",
                        transform=ax.get_xaxis_transform(), lw=0)
        ax.set_ylabel(rf"$\Omega_s[0,:]$, N = {N}")
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].set_title("Fig. 6: slow weights of neuron 0 (grey: no learning)")
    return _save(fig, Path(path))
