"""Figures of a sweep over N (seed Fig. 5b and 5c), drawn from the sweep's dataset alone.

The region boundary
-------------------
The seed splits Fig. 5b at N = 30 into region 1 (more neurons, lower error) and region 2 (the
error "remains nearly constant"). :func:`region_boundary` puts the boundary where *our* data
does: the plateau is the median, over the largest third of the grid's sizes, of the per-N
median over seeds; the boundary is the smallest N from which on every size's median is at most
``(1 + tol)`` times the plateau (``tol`` = 10 %). Being below the plateau counts as settled, so a
curve that never falls has its boundary at the smallest N (no region 1).

The reduction
-------------
:func:`reduction` is the signed relative change of the median over seeds,
``median(metric at n_to) / median(metric at n_from) - 1``: the seed's "96 % reduction" of the
normalized error from N = 5 to N = 30 is ``-0.96``. It depends on the metric: the MSE falls
roughly as the square of the normalized error.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from neuroedge.errors import NeuroedgeError
from neuroedge.io import save_figure
from neuroedge.report.axes import LEGEND_OUT, honest_ylim

ERROR = "normalized_control_error"
MSE = "control_mse"
ENERGY = "energy_pJ"
SEED_BOUNDARY_N = 30  # the seed's region 1 / region 2 boundary in Fig. 5b


def _pyplot():
    """matplotlib's pyplot on the Agg backend, imported when a figure is drawn (0.5 s: the
    numbers of this module, the boundary and the reductions, need none of it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _median(ds: xr.Dataset, metric: str) -> xr.DataArray:
    """xarray's median over the seeds (NaN seeds skipped), or a one-line error."""
    if metric not in ds.data_vars:
        raise NeuroedgeError(f"the sweep has no metric {metric!r}")
    return ds[metric].median("seed")


def seed_band(ds: xr.Dataset, metric: str, lo: float = 0.10, hi: float = 0.90):
    """Per-N median and ``lo``-``hi`` quantiles of ``metric`` over the seeds.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep (dimensions ``N``, ``seed``).
    metric : str
    lo, hi : float
        Quantiles of the band.

    Returns
    -------
    N, median, q_lo, q_hi : numpy.ndarray
        NaN where every seed of a size lacks the metric.
    """
    med = _median(ds, metric).values
    vals = ds[metric].transpose("N", "seed").values
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        qlo = np.nanquantile(vals, lo, axis=1)
        qhi = np.nanquantile(vals, hi, axis=1)
    return ds.N.values, med, qlo, qhi


def _medians(ds: xr.Dataset, metric: str) -> tuple[np.ndarray, np.ndarray]:
    med = _median(ds, metric)
    ok = np.isfinite(med.values)
    if not ok.any():
        raise NeuroedgeError(f"the sweep has no finite values of {metric!r}")
    return med.N.values[ok], med.values[ok]


def region_boundary(ds: xr.Dataset, metric: str = ERROR, tol: float = 0.10) -> int:
    """The region 1 / region 2 boundary of the seed's Fig. 5b, where this sweep puts it.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep (dimensions ``N``, ``seed``).
    metric : str
        Default: the normalized control error.
    tol : float
        Relative tolerance above the plateau (0.10: within 10 %).

    Returns
    -------
    int
        The smallest N such that the median over seeds of ``metric`` is at most
        ``(1 + tol) * plateau`` at N and at every larger size, the plateau being the median of
        the per-N medians over the largest third of the sizes (at least one). Sizes whose
        seeds all lack the metric are skipped. If the largest size is itself above the
        tolerance, the largest size is returned.

    Raises
    ------
    NeuroedgeError
        If the metric is missing or has no finite value.
    """
    Ns, med = _medians(ds, metric)
    top = max(1, math.ceil(len(Ns) / 3))
    plateau = float(np.median(med[-top:]))
    settled = med <= (1.0 + tol) * abs(plateau)
    boundary = int(Ns[-1])
    for i in range(len(Ns) - 1, -1, -1):
        if not settled[i]:
            break
        boundary = int(Ns[i])
    return boundary


def plateau(ds: xr.Dataset, metric: str = ERROR) -> float:
    """The plateau of :func:`region_boundary`: median of the per-N medians, largest third.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep (dimensions ``N``, ``seed``).
    metric : str
        A data variable.

    Returns
    -------
    float
    """
    Ns, med = _medians(ds, metric)
    return float(np.median(med[-max(1, math.ceil(len(Ns) / 3)):]))


def nearest_N(ds: xr.Dataset, n: int) -> int:
    """The grid's size closest to ``n`` (the smaller one on a tie).

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep (dimension ``N``).
    n : int

    Returns
    -------
    int
    """
    Ns = np.asarray(ds.N.values)
    return int(Ns[np.lexsort((Ns, np.abs(Ns - n)))[0]])


def reduction(ds: xr.Dataset, metric: str, n_from: int, n_to: int) -> float:
    """Signed relative change of the median over seeds from ``N = n_from`` to ``N = n_to``.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep (dimensions ``N``, ``seed``).
    metric : str
        e.g. ``"normalized_control_error"``, ``"control_mse"``, ``"energy_pJ"``.
    n_from, n_to : int
        Sizes of the grid (use :func:`nearest_N` for the closest one).

    Returns
    -------
    float
        ``median(n_to) / median(n_from) - 1``: ``-0.96`` is a 96 % reduction. NaN when the
        median at ``n_from`` is 0 or either median is NaN.

    Raises
    ------
    NeuroedgeError
        If the metric is missing or a size is not in the grid.
    """
    med = _median(ds, metric)
    Ns = [int(n) for n in med.N.values]
    for n in (n_from, n_to):
        if int(n) not in Ns:
            raise NeuroedgeError(f"N = {n} is not in the sweep's grid ({Ns[0]} ... {Ns[-1]})")
    a = float(med.sel(N=int(n_from)))
    b = float(med.sel(N=int(n_to)))
    if not (math.isfinite(a) and math.isfinite(b)) or a == 0:
        return float("nan")
    return b / a - 1.0


def _band(ax, ds, metric, color, label):
    Ns, med, qlo, qhi = seed_band(ds, metric)
    ax.fill_between(Ns, qlo, qhi, color=color, alpha=0.2, lw=0,
                    label=f"10-90 % over {ds.sizes['seed']} seeds")
    vals = ds[metric].transpose("N", "seed").values
    for j in range(vals.shape[1]):
        ax.plot(Ns, vals[:, j], "x", color=color, ms=3.5, mew=0.8, alpha=0.45, zorder=3,
                label="single seeds" if j == 0 else None)
    ax.plot(Ns, med, "o-", color=color, ms=4, lw=1.5, label=label)


def _sizes_with(ds: xr.Dataset, metric: str) -> np.ndarray:
    """The sizes N at which some seed has a finite ``metric`` (all of them if none has)."""
    ok = np.isfinite(ds[metric].transpose("N", "seed").values).any(axis=1)
    return ds.N.values[ok] if ok.any() else ds.N.values


def _regions(ax, boundary: int, Ns) -> None:
    lo, hi = float(np.min(Ns)), float(np.max(Ns))
    ax.axvline(boundary, color="k", ls="--", lw=1, zorder=1, label=f"our boundary N = {boundary}")
    if boundary > lo:
        ax.axvspan(lo, boundary, color="0.93", lw=0, zorder=0)
    ax.axvline(SEED_BOUNDARY_N, color="tab:gray", ls=":", lw=1, zorder=1,
               label=f"seed's boundary N = {SEED_BOUNDARY_N}")
    tr = ax.get_xaxis_transform()
    if boundary > lo:
        ax.text((lo + boundary) / 2, 0.97, "region 1", transform=tr, ha="center", va="top",
                fontsize=8)
        r2 = "region 2"
    else:
        r2 = f"region 2 from N = {boundary} (no region 1)"
    ax.text((boundary + hi) / 2 if boundary < hi else hi, 0.97, r2, transform=tr,
            ha="center", va="top", fontsize=8)


def _reduction_text(ds, metric, n0, n30) -> str:
    r = reduction(ds, metric, n0, n30)
    return f"N={n0} -> N={n30}: {r:+.2%}" if math.isfinite(r) else f"N={n0} -> N={n30}: n/a"


def fig_error_vs_N(ds: xr.Dataset, path: str | Path) -> Path:
    """Seed Fig. 5b: normalized control error (top) and control MSE (bottom) against N.

    Median over seeds with the 10-90 % band and the single seeds as dots; the region 1 /
    region 2 boundary of :func:`region_boundary` (dashed, region 1 shaded; the seed's N = 30
    dotted) and the measured :func:`reduction` from the smallest N to N = 30 (or the closest
    size) in both metrics.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep with ``normalized_control_error`` (and ``control_mse`` for the lower panel).
    path : str or Path
        PNG to write (atomically).

    Returns
    -------
    Path
    """
    path = Path(path)
    Ns = _sizes_with(ds, ERROR)  # a size whose every run failed has no point to place
    boundary = region_boundary(ds, ERROR)
    n0, n30 = int(Ns.min()), nearest_N(ds, SEED_BOUNDARY_N)
    fig, axes = _pyplot().subplots(2, 1, figsize=(6.5, 6.2), sharex=True)
    for ax, metric, color, ylabel in (
        (axes[0], ERROR, "tab:red", r"$\|u-\hat u\| / \|u\|$"),
        (axes[1], MSE, "tab:blue", r"control MSE $\langle (u-\hat u)^2 \rangle$"),
    ):
        if metric not in ds.data_vars or not np.isfinite(ds[metric].values).any():
            ax.text(0.5, 0.5, f"no {metric} in this sweep", transform=ax.transAxes,
                    ha="center")
            continue
        _band(ax, ds, metric, color, "median")
        _regions(ax, boundary, Ns)
        ax.set_ylabel(ylabel)
        ax.text(1.02, 0.0, _reduction_text(ds, metric, n0, n30) + " (median)",
                transform=ax.transAxes, ha="left", va="bottom", fontsize=8,
                bbox=dict(boxstyle="round", fc="white", ec="0.7"))  # beside the data
        v = ds[metric].values
        if np.nanmin(v) > 0 and np.nanmax(v) > 5 * np.nanmin(v):
            ax.set_yscale("log")  # single failing seeds span decades
        else:  # a narrow range: plain ticks, offset notation off, and 0 on the axis
            ax.ticklabel_format(axis="y", style="plain", useOffset=False)
            honest_ylim(ax, v)
        if metric == ERROR:
            ax.axhline(plateau(ds, ERROR), color=color, lw=0.8, ls="-.", alpha=0.6,
                       label="plateau (median, largest third of N)")
    axes[0].legend(**LEGEND_OUT)
    axes[0].set_title(f"{ds.attrs.get('scenario', '')}: control error vs N; region 2: median "
                      f"within 10 % of the plateau from N = {boundary} on", fontsize=9)
    axes[1].set_xlabel("N (neurons)")
    fig.tight_layout()
    return save_figure(fig, path)


def fig_energy_vs_N(ds: xr.Dataset, path: str | Path) -> Path:
    """Seed Fig. 5c: energy at the seed's 23.6 pJ per spike (``energy_pJ``) against N.

    Median over seeds with the 10-90 % band, the region boundary of :func:`region_boundary`
    (when the sweep has the normalized control error) and the measured change of the median
    energy from N = 50 to N = 30 (the seed's "reduce the neuron count from 50 to 30"; the
    closest sizes of the grid).

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep with ``energy_pJ``.
    path : str or Path
        PNG to write (atomically).

    Returns
    -------
    Path
    """
    path = Path(path)
    if ENERGY not in ds.data_vars:
        raise NeuroedgeError(f"the sweep has no metric {ENERGY!r}")
    Ns = _sizes_with(ds, ERROR if ERROR in ds.data_vars else ENERGY)
    fig, ax = _pyplot().subplots(figsize=(6.5, 3.6))
    _band(ax, ds, ENERGY, "tab:green", "median")
    if ERROR in ds.data_vars and np.isfinite(ds[ERROR].values).any():
        _regions(ax, region_boundary(ds, ERROR), Ns)
    n50, n30 = nearest_N(ds, 50), nearest_N(ds, SEED_BOUNDARY_N)
    if n50 != n30:
        ax.text(1.02, 0.0, _reduction_text(ds, ENERGY, n50, n30) + " (median)",
                transform=ax.transAxes, ha="left", va="bottom", fontsize=8,
                bbox=dict(boxstyle="round", fc="white", ec="0.7"))  # beside the data
    ax.set_xlabel("N (neurons)")
    ax.set_ylabel("energy_pJ: spikes x pJ per spike")
    honest_ylim(ax, ds[ENERGY].values)
    ax.legend(**LEGEND_OUT)
    ax.set_title(f"{ds.attrs.get('scenario', '')}: energy vs N", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)
