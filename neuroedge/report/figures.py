"""Figures of one run, in the seed's layout, drawn from the run's dataset alone (as NumPy
arrays: indexing the dataset's variables one by one cost more than drawing them), in the
report's shared style (:mod:`neuroedge.report.style`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from neuroedge.report.style import CLOUD, EDGE, LEGEND, UNTAUGHT, figure, plt, save

if TYPE_CHECKING:
    import xarray as xr



def _untaught_spans(ds: xr.Dataset) -> list[tuple[float, float]]:
    """The (start, end) times of each stretch the edge ran on its own (no teacher)."""
    t = ds.time.values
    taught = ds.taught.values.astype(bool)
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    edges = np.flatnonzero(np.diff(np.r_[0, (~taught).astype(np.int8), 0]))
    return [(t[a], t[b - 1] + dt) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _shade_untaught(ax, ds: xr.Dataset) -> None:
    """Grey where the edge ran on its own (no teacher); a line at the cut."""
    for a, b in _untaught_spans(ds):
        ax.axvspan(a, b, **UNTAUGHT)
    cut = ds.attrs.get("summary.cut_time")
    if cut is not None:
        ax.axvline(float(cut), color="k", ls=":", lw=1)


def fig_states(ds: xr.Dataset, path: Path, labels=None) -> Path:
    """Seed Fig. 3 / 9: plant states under u_hat against the cloud's reference.

    Parameters
    ----------
    ds : xarray.Dataset
        A run (:func:`neuroedge.sim.result.to_dataset`).
    path : Path
        The PNG to write.
    labels : list of str, optional
        One label per state.

    Returns
    -------
    Path
    """
    nx = ds.sizes["state"]
    t, x, x_ref = ds.time.values, ds.x.values, ds.x_ref.values
    fig, axes = figure(nx, 1, figsize=(7, 1.9 * nx + 0.5), sharex=True, squeeze=False)
    for q, ax in enumerate(axes[:, 0]):
        ax.plot(t, x_ref[:, q], **CLOUD)
        ax.plot(t, x[:, q], **EDGE)
        ax.set_ylabel(labels[q] if labels else f"$x_{q + 1}$")
        _shade_untaught(ax, ds)
    axes[0, 0].legend(**LEGEND)
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].set_title(f"{ds.attrs['scenario']}: plant states (grey: edge on its own)")
    return save(fig, path)


def _control_rows(ds: xr.Dataset, sharex: bool):
    """A figure with one row per input: u against u_hat on the left (with the legend), an
    empty axis for the error on the right; returns the figure and its (m, 2) axes."""
    m = ds.sizes["input"]
    t, u, u_hat = ds.time.values, ds.u.values, ds.u_hat.values
    fig, axes = figure(m, 2, figsize=(12, 2.8 * m + 0.9), sharex=sharex, squeeze=False,
                       gridspec_kw={"width_ratios": [3, 2]})
    for j in range(m):
        axes[j, 0].plot(t, u[:, j], **{**CLOUD, "label": "u (cloud)"})
        axes[j, 0].plot(t, u_hat[:, j], **{**EDGE, "label": r"$\hat u$ (SNN)"})
    axes[0, 0].legend(**{**LEGEND, "fontsize": 9})
    return fig, axes


def fig_control(ds: xr.Dataset, path: Path) -> Path:
    """Seed Fig. 4 / 10: u from the cloud against u_hat from the edge network, and the error;
    one row per input (u and u_hat on the left, the error on the right).

    Parameters
    ----------
    ds : xarray.Dataset
        A run (:func:`neuroedge.sim.result.to_dataset`): ``u`` and ``u_hat`` of shape
        (time, input); the title quotes its ``summary.normalized_control_error`` (end of step)
        and ``summary.normalized_control_error_applied`` (causal) attributes.
    path : Path
        The PNG to write.

    Returns
    -------
    Path
    """
    fig, axes = _control_rows(ds, sharex=True)
    t, e = ds.time.values, ds.u.values - ds.u_hat.values
    for j in range(ds.sizes["input"]):
        ax = axes[j, 0]
        ax.set_ylabel(f"$u_{j + 1}$")
        _shade_untaught(ax, ds)
        ax2 = axes[j, 1]
        ax2.plot(t, e[:, j], color="k", lw=0.8)
        ax2.set_ylabel(f"$e_{j + 1} = u_{j + 1} - \\hat u_{j + 1}$")
        _shade_untaught(ax2, ds)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    nce = float(ds.attrs.get("summary.normalized_control_error", float("nan")))
    nca = float(ds.attrs.get("summary.normalized_control_error_applied", float("nan")))
    fig.suptitle(f"{ds.attrs.get('scenario', '')}: control signal, normalized error {nce:.3f} "
                 f"(end of step), {nca:.3f} (causal); grey: edge on its own")
    return save(fig, path)


def fig_raster(ds: xr.Dataset, path: Path) -> Path:
    """Seed Fig. 5a / 11a: spike raster, with energy per step and cumulative energy.

    Parameters
    ----------
    ds : xarray.Dataset
        A run (:func:`neuroedge.sim.result.to_dataset`).
    path : Path
        The PNG to write.

    Returns
    -------
    Path
    """
    spk = ds.spikes.values
    n_idx, i_idx = np.nonzero(spk)
    t = ds.time.values
    fig, axes = figure(3, 1, figsize=(7, 6.5), sharex=True,
                       gridspec_kw={"height_ratios": [3, 1, 1]})
    axes[0].scatter(t[n_idx], i_idx, s=2, marker="|", color="k")
    axes[0].set_ylabel("neuron")
    total = int(spk.sum())
    frac = total / spk.size
    axes[0].set_title(f"{total} spikes ({100 * frac:.2f} % of N x steps)")
    axes[1].plot(t, ds.energy_per_step_pJ.values, color="tab:orange", lw=0.8)
    axes[1].set_ylabel("pJ / step")
    axes[2].plot(t, ds.energy_cumulative_pJ.values, color="tab:green")
    axes[2].set_ylabel("cumulative pJ")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        _shade_untaught(ax, ds)
    return save(fig, path)


def fig_weights(ds: xr.Dataset, path: Path) -> Path:
    """Seed Fig. 6: the first row of Omega_s over time.

    Parameters
    ----------
    ds : xarray.Dataset
        A run (:func:`neuroedge.sim.result.to_dataset`).
    path : Path
        The PNG to write.

    Returns
    -------
    Path
    """
    fig, ax = figure(figsize=(7, 3.2))
    ax.plot(ds.time.values, ds.omega_s_row0.values, lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$\Omega_s[0, :]$")
    ax.set_title(f"slow weights of neuron 0 (N = {ds.sizes['neuron']}, "
                 f"eta = {ds.attrs.get('network.eta')})")
    _shade_untaught(ax, ds)
    return save(fig, path)


def _sphere(ax, c, r, **kw):
    uu, vv = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
    ax.plot_wireframe(c[0] + r * np.cos(uu) * np.sin(vv), c[1] + r * np.sin(uu) * np.sin(vv),
                      c[2] + r * np.cos(vv), lw=0.4, **kw)


def fig_trajectory3d(ds: xr.Dataset, path: Path) -> Path:
    """Seed Fig. 8 / 12 / 16: the chaser's path in 3D, cloud against plant, with obstacles.

    Parameters
    ----------
    ds : xarray.Dataset
        A run (:func:`neuroedge.sim.result.to_dataset`).
    path : Path
        The PNG to write.

    Returns
    -------
    Path
    """
    fig = plt.figure(figsize=(6.5, 5.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot(*ds.x_ref.values[:, :3].T, **CLOUD)
    ax.plot(*ds.x.values[:, :3].T, **EDGE)
    ax.scatter([0], [0], [0], color="k", marker="*", s=60, label="target")
    if "obstacle_position" in ds:
        win = _interaction_index(ds)
        for j in range(ds.sizes["obstacle"]):
            c = ds.obstacle_position.values[win, j]
            _sphere(ax, c, float(ds.obstacle_radius[j]), color="0.4")
            path_c = ds.obstacle_position.values[:, j]
            if np.ptp(path_c, axis=0).max() > 1e-9:
                ax.plot(*path_c.T, color="0.5", lw=0.8, ls=":", label="obstacle centre")
    pts = [ds.x_ref.values[:, :3], ds.x.values[:, :3]]
    if "obstacle_position" in ds:
        win = _interaction_index(ds)
        for j in range(ds.sizes["obstacle"]):
            c, r = ds.obstacle_position.values[win, j], float(ds.obstacle_radius[j])
            pts.append(np.array([c - r, c + r]))
    stretched = _equal_box(ax, np.vstack(pts))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(**LEGEND)
    ax.set_title(f"{ds.attrs['scenario']}: trajectory"
                 + (" (flat axis stretched)" if stretched else ""))
    return save(fig, path)


def _equal_box(ax, pts: np.ndarray) -> bool:
    """Equal scale on the three axes, except that a flat axis is stretched to 35 % of the
    longest; returns whether one was."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ratio = span / span.max()
    ax.set_box_aspect(np.maximum(ratio, 0.35))  # flat paths stay readable
    return bool(np.any(ratio < 0.35))


def _interaction_index(ds: xr.Dataset) -> int:
    """Step of closest approach of the plant to the first obstacle."""
    d = np.linalg.norm(ds.x.values[:, None, :3] - ds.obstacle_position.values, axis=2)
    return int(np.argmin(d[:, 0]))


def _finite_attr(ds: xr.Dataset, key: str) -> float | None:
    """A number from the dataset's attributes, or None when absent or not a finite number
    (a summary's None, such as the window of a run the filter never acted in, is stored as
    the JSON string ``"null"``)."""
    try:
        v = float(ds.attrs.get(key))
    except (TypeError, ValueError):
        return None
    return v if np.isfinite(v) else None


def _shade_interaction(ax, ds: xr.Dataset) -> None:
    a = _finite_attr(ds, "summary.interaction_start_s")
    b = _finite_attr(ds, "summary.interaction_end_s")
    if a is not None and b is not None:
        ax.axvspan(a, b, color="tab:orange", alpha=0.15, lw=0)


def fig_control_window(ds: xr.Dataset, path: Path) -> Path:
    """Seed Fig. 10 / 14 / 18: u and u_hat with the interaction window shaded, and the error
    over the first 5 s (error convergence); one row per input.

    Parameters
    ----------
    ds : xarray.Dataset
        A run (:func:`neuroedge.sim.result.to_dataset`) of a rendezvous: ``u`` and ``u_hat``
        (time, input) in m/s^2; the window comes from its ``summary.interaction_start_s`` and
        ``summary.interaction_end_s`` attributes (none shaded when absent or nan).
    path : Path
        The PNG to write.

    Returns
    -------
    Path
    """
    fig, axes = _control_rows(ds, sharex=False)
    t, e = ds.time.values, ds.u.values - ds.u_hat.values
    early = t <= 5.0
    for j in range(ds.sizes["input"]):
        ax = axes[j, 0]
        _shade_interaction(ax, ds)
        ax.set_ylabel(f"$u_{j + 1}$ (m/s$^2$)")
        ax2 = axes[j, 1]
        ax2.plot(t[early], e[early, j], color="k", lw=0.8)
        ax2.set_ylabel(f"$e_{j + 1}$ (m/s$^2$)")
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 1].set_xlabel("time (s), first 5 s")
    fig.suptitle(f"{ds.attrs.get('scenario', '')}: control inputs (orange: interaction "
                 "window) and the error over the first 5 s")
    return save(fig, path)


def run_figures(ds: xr.Dataset, out: Path) -> list[Path]:
    """All figures of one run into ``out``.

    Parameters
    ----------
    ds : xarray.Dataset
        A run.
    out : Path
        The folder.

    Returns
    -------
    list of Path
    """
    out = Path(out)
    figs = [
        fig_states(ds, out / "fig3_states.png"),
        fig_control(ds, out / "fig4_control.png"),
        fig_raster(ds, out / "fig5a_raster_energy.png"),
        fig_weights(ds, out / "fig6_weights.png"),
    ]
    if ds.sizes["state"] == 6:
        figs.append(fig_trajectory3d(ds, out / "fig_trajectory3d.png"))
        figs.append(fig_control_window(ds, out / "fig_control_window.png"))
    return figs
