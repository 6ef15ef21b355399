"""The seed's multi-run figures: Fig. 3 and 4 over N = 5, 15, 30; Fig. 6 for N = 10 and 50."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from neuroedge.io import save_figure as _save  # noqa: E402
from neuroedge.report.axes import LEGEND_OUT, honest_ylim  # noqa: E402

COLORS = ["tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]


def fig3_states_over_N(runs: dict, path: Path) -> Path:
    """Seed Fig. 3: plant states for several N against the cloud's states; below each state,
    how the smaller networks' states differ from the largest one's (the curves above may lie on
    top of each other).

    Parameters
    ----------
    runs : dict
        ``N -> dataset`` (:func:`neuroedge.sim.result.to_dataset`) of runs of one scenario on
        the same time grid; the cloud's states are drawn from the first, the differences are
        taken from the largest N.
    path : Path
        The PNG to write.

    Returns
    -------
    Path
    """
    first = next(iter(runs.values()))
    n_big = max(runs)
    big = runs[n_big]
    nx = first.sizes["state"]
    fig, axes = plt.subplots(2 * nx, 1, figsize=(9, 2.6 * 2 * nx + 0.6), sharex=True,
                             squeeze=False, constrained_layout=True,
                             gridspec_kw={"height_ratios": [3, 2] * nx})
    for q in range(nx):
        ax, axd = axes[2 * q, 0], axes[2 * q + 1, 0]
        ax.plot(first.time, first.x_ref[:, q], color="tab:blue", lw=2, label="cloud")
        for c, (N, ds) in zip(COLORS, runs.items(), strict=False):
            ax.plot(ds.time, ds.x[:, q], color=c, lw=1, ls="--", label=f"plant, N = {N}")
            if N != n_big:
                axd.plot(ds.time, ds.x[:, q] - big.x[:, q], color=c, lw=1,
                         label=f"N = {N} minus N = {n_big}")
        ax.set_ylabel(f"$x_{q + 1}$")
        axd.set_ylabel(f"$\\Delta x_{q + 1}$")
        axd.axhline(0, color="0.6", lw=0.6)
    axes[0, 0].legend(**LEGEND_OUT)
    axes[1, 0].legend(**LEGEND_OUT)
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].set_title("Fig. 3: plant states under the SNN's u_hat against the cloud; below "
                         f"each, the difference from N = {n_big}")
    return _save(fig, Path(path))


def fig4_control_over_N(runs: dict, path: Path) -> Path:
    """Seed Fig. 4: u_hat for several N against the cloud's u; below, ``u - u_hat`` per N and
    how the smaller networks' u_hat differ from the largest one's.

    Parameters
    ----------
    runs : dict
        ``N -> dataset`` (:func:`neuroedge.sim.result.to_dataset`) of runs of one scenario on
        the same time grid; only the first input is drawn, the cloud's u from the first run,
        the differences from the largest N.
    path : Path
        The PNG to write.

    Returns
    -------
    Path
    """
    first = next(iter(runs.values()))
    n_big = max(runs)
    big = runs[n_big]
    fig, (ax, axe, axd) = plt.subplots(3, 1, figsize=(9, 8.4), sharex=True,
                                       constrained_layout=True,
                                       gridspec_kw={"height_ratios": [3, 2, 2]})
    ax.plot(first.time, first.u[:, 0], color="tab:blue", lw=2, label="u (cloud)")
    for c, (N, ds) in zip(COLORS, runs.items(), strict=False):
        nce = float(ds.attrs.get("summary.normalized_control_error", float("nan")))
        nca = float(ds.attrs.get("summary.normalized_control_error_applied", float("nan")))
        ax.plot(ds.time, ds.u_hat[:, 0], color=c, lw=0.9,
                label=f"u_hat, N = {N} (norm. error {nce:.3f}, causal {nca:.3f})")
        axe.plot(ds.time, ds.u[:, 0] - ds.u_hat[:, 0], color=c, lw=0.8, label=f"N = {N}")
        if N != n_big:
            axd.plot(ds.time, ds.u_hat[:, 0] - big.u_hat[:, 0], color=c, lw=0.8,
                     label=f"N = {N} minus N = {n_big}")
    ax.set_ylabel("u")
    axe.set_ylabel(r"$u - \hat u$")
    axd.set_ylabel(r"$\Delta \hat u$")
    axd.set_xlabel("time (s)")
    for a in (axe, axd):
        a.axhline(0, color="0.6", lw=0.6)
        a.legend(**LEGEND_OUT)
    ax.legend(**LEGEND_OUT)
    ax.set_title("Fig. 4: control signal reproduced by the SNN; the error per N; the "
                 f"difference from N = {n_big}")
    return _save(fig, Path(path))


def fig6_weights_over_N(runs: dict, path: Path) -> Path:
    """Seed Fig. 6: first row of Omega_s over time, one panel per N.

    Parameters
    ----------
    runs : dict
        ``N -> dataset`` of the runs to compare.
    path : Path
        The PNG to write.

    Returns
    -------
    Path
    """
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


#: the seed's Fig. 5b: the error falls by 96 % from N = 5 to N = 30, flat beyond
SEED_REDUCTION = -0.96
SEED_BOUNDARY = 30


def fig5b_with_seed(ds, path: Path, metric: str = "normalized_control_error",
                    title: str = "") -> Path:
    """Seed Fig. 5b with the seed's numbers drawn on it: the median error against N (with the
    range over seeds), the level the seed's -96 % puts N = 30 at (from our median at the
    smallest N) and its region boundary N = 30.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep (dimensions ``N``, ``seed``) with ``metric``.
    path : Path
        The PNG to write.
    metric : str
        The error drawn.
    title : str
        What the sweep ran (the reading, the schedule).

    Returns
    -------
    Path
    """
    import numpy as np

    Ns = ds.N.values
    v = ds[metric].values  # (N, seed)
    med = np.nanmedian(v, axis=1)
    fig, ax = plt.subplots(figsize=(6.5, 4.0))
    ax.fill_between(Ns, np.nanmin(v, axis=1), np.nanmax(v, axis=1), color="tab:red",
                    alpha=0.2, label=f"range over {v.shape[1]} seeds")
    ax.plot(Ns, med, "o-", color="tab:red", label="ours, median")
    n0 = Ns.min()
    target = med[0] * (1 + SEED_REDUCTION)
    ax.plot([n0, SEED_BOUNDARY], [med[0], target], "k--", lw=1.2,
            label=f"the seed: {100 * SEED_REDUCTION:.0f} % from N = {n0} to {SEED_BOUNDARY}")
    ax.plot([SEED_BOUNDARY, Ns.max()], [target, target], "k:", lw=1.2,
            label="the seed: flat beyond N = 30")
    ax.axvline(SEED_BOUNDARY, color="0.5", lw=0.8, ls=":")
    if np.nanmin(v) > 0 and np.nanmax(v) > 5 * np.nanmin(v):
        ax.set_yscale("log")
    honest_ylim(ax, np.concatenate([np.ravel(v), [target]]))
    ax.set_xlabel("N (neurons)")
    ax.set_ylabel(metric.replace("_", " "))
    ax.set_title(f"{ds.attrs.get('scenario', '')} Fig. 5b" + (f", {title}" if title else ""),
                 fontsize=9)
    ax.legend(**LEGEND_OUT)
    fig.tight_layout()
    return _save(fig, path)
