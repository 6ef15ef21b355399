"""What a run produced: :class:`RunResult`, its labelled dataset, and writing it to disk.

No figures here: :func:`neuroedge.report.write_run` writes a run with its figures.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from neuroedge.config.scenario import Scenario
from neuroedge.errors import NeuroedgeError
from neuroedge.io import atomic_write, check_output_dir, write_json
from neuroedge.link.messages import UP_KINDS
from neuroedge.sim.records import Records

if TYPE_CHECKING:
    import xarray as xr


class RunResult:
    """What one run produced: the labelled dataset and its summary.

    Parameters
    ----------
    scenario : Scenario
    dataset : xarray.Dataset or callable
        The dataset, or a function of no arguments that builds it: it is then built on first
        access (a run whose caller reads only the summary, as a sweep's, never pays for it).
    summary : dict
    records : Records
    cloud_reference : CloudReference or None
        The cloud's reference of this run, for another run with the same cloud
        (``run(..., cloud_reference=)``); None when the policy cannot name what it depends on.
    """

    def __init__(self, scenario: Scenario, dataset, summary: dict, records: Records,
                 cloud_reference: object = None):
        self.scenario, self.summary, self.records = scenario, summary, records
        self.cloud_reference = cloud_reference
        self._dataset, self._build = (None, dataset) if callable(dataset) else (dataset, None)

    @property
    def dataset(self) -> xr.Dataset:
        """The run as a labelled dataset (:func:`to_dataset`), every parameter in its
        attributes."""
        if self._dataset is None:
            self._dataset, self._build = self._build(), None
        return self._dataset

    def contents(self) -> Contents:
        """The run's variables, coordinates and attributes as plain arrays (what
        ``result.nc`` holds), without building the dataset, so without importing xarray.

        Returns
        -------
        Contents
        """
        if self._dataset is None and isinstance(self._build, DatasetBuilder):
            return self._build.contents()
        ds = self.dataset
        return Contents({k: (v.dims, v.values, dict(v.attrs)) for k, v in ds.data_vars.items()},
                        {k: (v.dims, v.values, dict(v.attrs)) for k, v in ds.coords.items()},
                        dict(ds.attrs))

    def write(self, out: str | Path, *, compress: bool = True,
              per_neuron_steps: bool = True) -> Path:
        """Write ``result.nc`` and, last, ``summary.json`` (no figures: those are drawn by
        :func:`neuroedge.report.write_run`, which the CLI uses).

        Parameters
        ----------
        out : str or Path
            Output folder.
        compress : bool
            netCDF zlib compression (level 4, with byte shuffle) of every variable.
        per_neuron_steps : bool
            Also write the per-neuron per-step arrays (``spikes``, ``omega_s_row0``), the
            largest part of a long run's file.

        Returns
        -------
        Path
        """
        return write_result(self, out, compress=compress, per_neuron_steps=per_neuron_steps)


def _attr(v):
    """netCDF attributes hold numbers and strings; everything else goes as JSON."""
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, int | float | str):
        return v
    return json.dumps(v, default=float)


def dataset_builder(scn, rec, u_eval, x_ref, net, link, summary, extra=None):
    """A :class:`DatasetBuilder` of the run as it is now: what may change after the run (the
    network's weights, the link's log, the summary) is copied at once, the rest is built on
    the call.

    Parameters
    ----------
    scn, rec, u_eval, x_ref, summary
        As for :func:`to_dataset`.
    net : EdgeNetwork
    link : Link
    extra : dict, optional
        More variables ``name -> (dims, values)``.

    Returns
    -------
    DatasetBuilder
    """
    view = NetworkView(net.params, net.Omega_s.copy(), net.D.copy(), net.T.copy())
    return DatasetBuilder((scn, rec, u_eval, x_ref, view, link.log.table(),
                           copy.deepcopy(summary)), dict(extra or {}))


class DatasetBuilder:
    """The run's contents (:func:`contents`) on request, or as an ``xarray.Dataset`` when
    called: writing ``result.nc`` needs only the first, and so does not import xarray.

    Parameters
    ----------
    args : tuple
        :func:`contents`'s arguments.
    extra : dict
        More variables ``name -> (dims, values)``.
    """

    def __init__(self, args: tuple, extra: dict):
        self.args, self.extra = args, extra

    def contents(self) -> Contents:
        """The run's variables, coordinates and attributes as plain arrays.

        Returns
        -------
        Contents
        """
        c = contents(*self.args)
        for name, (dims, values) in self.extra.items():
            c.data_vars[name] = (dims, np.asarray(values), {})
        return c

    def __call__(self) -> xr.Dataset:
        return as_dataset(self.contents())


class NetworkView(NamedTuple):
    """What a dataset shows of the network (an :class:`EdgeNetwork` has the same attributes)."""

    params: object
    Omega_s: np.ndarray
    D: np.ndarray
    T: np.ndarray


class Contents(NamedTuple):
    """A run's labelled contents in plain arrays: what :func:`to_dataset` wraps in an
    ``xarray.Dataset`` and :func:`write_netcdf` writes. ``data_vars`` and ``coords`` map a
    name to ``(dims, values, attrs)``."""

    data_vars: dict
    coords: dict
    attrs: dict


def to_dataset(scn, rec, u_eval, x_ref, net, log, summary) -> xr.Dataset:
    """The run as a labelled dataset, every parameter in its attributes.

    Parameters
    ----------
    scn, rec, u_eval, x_ref, net, log, summary
        As for :func:`contents`.

    Returns
    -------
    xarray.Dataset
    """
    return as_dataset(contents(scn, rec, u_eval, x_ref, net, log, summary))


def as_dataset(c: Contents) -> xr.Dataset:
    """:class:`Contents` as an ``xarray.Dataset``.

    Parameters
    ----------
    c : Contents

    Returns
    -------
    xarray.Dataset
    """
    import xarray as xr  # here, not at import: xarray (and dask, when installed) take ~0.7 s

    ds = xr.Dataset(c.data_vars, coords=c.coords)
    ds.attrs.update(c.attrs)
    return ds


def contents(scn, rec, u_eval, x_ref, net, log, summary) -> Contents:
    """The run's variables, coordinates and attributes, every parameter in its attributes.

    Parameters
    ----------
    scn : Scenario
    rec : Records
        The steps run.
    u_eval : ndarray, shape (n, m)
        The cloud's ``u`` at every step (the error reference).
    x_ref : ndarray, shape (n + 1, nx)
        The cloud's states.
    net : EdgeNetwork or NetworkView
    log : ndarray
        The link's message log (:meth:`MessageLog.table`).
    summary : dict

    Returns
    -------
    Contents
    """
    n = rec.t.size
    p = net.params
    e_step = rec.spikes.sum(axis=1) * scn.energy.pJ_per_spike
    log = log[(log["step"] >= 0) & (log["step"] < n)]  # the manoeuvre's steps
    up = np.isin(log["kind"], [int(k) for k in UP_KINDS])
    msg_up = np.bincount(log["step"][up], minlength=n)[:n]
    msg_down = np.bincount(log["step"][~up], minlength=n)[:n]
    data_vars = {
        "x": (("time", "state"), rec.x[:-1], {"long_name": "plant state"}),
        "x_ref": (("time", "state"), x_ref[:-1], {"long_name": "cloud reference state"}),
        "x_final": (("state",), rec.x[-1], {"long_name": "plant state after the last step"}),
        "x_ref_final": (("state",), x_ref[-1],
                        {"long_name": "cloud reference state after the last step"}),
        "u": (("time", "input"), u_eval, {"long_name": "cloud control u"}),
        "u_hat": (("time", "input"), rec.u_hat,
                  {"long_name": "edge output u_hat (eq. 1) at the end of each step"}),
        "u_applied": (("time", "input"), rec.u_applied,
                      {"long_name": "edge output held on the plant over each step"}),
        "u_received": (("time", "input"), rec.u_teacher,
                       {"long_name": "teacher u the edge received (0 where none)"}),
        "u_plant": (("time", "input"), rec.u_plant,
                    {"long_name": "u held on the plant (u_applied after the edge shield)"}),
        "taught": (("time",), rec.taught, {"long_name": "feedback and learning on"}),
        "received": (("time",), rec.received, {"long_name": "u arrived from the cloud"}),
        "checks": (("time",), rec.checks,
                   {"long_name": "the edge checked its error against the cloud's u"}),
        "k": (("time",), rec.k, {"long_name": "feedback gain k (eq. 9)"}),
        "spikes": (("time", "neuron"), rec.spikes,
                   {"long_name": "spikes per neuron and control step", "units": "1"}),
        "energy_per_step_pJ": (("time",), e_step,
                               {"long_name": "spike energy per control step", "units": "pJ"}),
        "energy_cumulative_pJ": (("time",), np.cumsum(e_step),
                                 {"long_name": "cumulative spike energy", "units": "pJ"}),
        "omega_s_row0": (("time", "basis"), rec.omega_row,
                         {"long_name": "first row of Omega_s (eq. 10)"}),
        "omega_s": (("neuron", "basis"), net.Omega_s.copy(),
                    {"long_name": "slow weights Omega_s at the end (eq. 10)"}),
        "decoder": (("input", "neuron"), net.D, {"long_name": "decoder D (eq. 1)"}),
        "threshold": (("neuron",), net.T, {"long_name": "thresholds T (eq. 5)"}),
        "messages_up": (("time",), msg_up.astype(np.int32),
                        {"long_name": "datagrams sent edge -> cloud per control step",
                         "units": "1"}),
        "messages_down": (("time",), msg_down.astype(np.int32),
                          {"long_name": "datagrams sent cloud -> edge per control step",
                           "units": "1"}),
    }
    coords = {
        "time": ("time", rec.t, {"units": "s", "long_name": "time from the start of the run"}),
        "neuron": ("neuron", np.arange(p.N), {"long_name": "neuron index"}),
        "basis": ("basis", np.arange(p.nb), {"long_name": "basis function index"}),
        "input": ("input", np.arange(rec.u_hat.shape[1]), {"long_name": "plant input index"}),
        "state": ("state", np.arange(rec.x.shape[1]), {"long_name": "plant state index"}),
    }
    from neuroedge import __version__

    attrs = {}
    attrs["scenario"] = scn.name
    attrs["neuroedge_version"] = __version__
    attrs["scenario_toml_json"] = json.dumps(scn.raw, default=float)
    # the state the run started from: your own plant's (it may differ from the TOML's x0, e.g.
    # a plant object run again without reset())
    attrs["x0"] = np.asarray(rec.x[0], dtype=float)
    for k, v in p.to_dict().items():
        attrs[f"network.{k}"] = _attr(v)
    attrs["link.schedule"] = str(scn.schedule)
    attrs["simulation.cloud"] = summary.get("network_config", {}).get("cloud", scn.cloud)
    for k, v in summary.items():
        attrs[f"summary.{k}"] = _attr(v)
    return Contents(data_vars, coords, attrs)


#: netCDF encoding of every variable of ``result.nc`` (zlib through h5netcdf, byte shuffle:
#: a 360 s rendezvous goes from 27 MB to 13 MB, 6 MB without the per-neuron per-step arrays)
COMPRESSION = {"zlib": True, "complevel": 4, "shuffle": True}
#: the per-neuron (or per-basis) per-step arrays, optional in ``result.nc``
PER_NEURON_STEP_VARIABLES = ("spikes", "omega_s_row0")


def write_netcdf(path: str | Path, c: Contents, *, compress: bool = True) -> None:
    """Write :class:`Contents` as a netCDF-4 file through h5netcdf, encoded as xarray encodes
    a dataset (booleans as int8 with a ``dtype = "bool"`` attribute, floats with a NaN
    ``_FillValue``), so that ``xarray.open_dataset`` reads back the same variables,
    coordinates and attributes; xarray itself is not imported.

    Parameters
    ----------
    path : str or Path
    c : Contents
    compress : bool
        :data:`COMPRESSION` on every variable with at least one dimension.
    """
    import h5netcdf

    def named(dims):  # a coordinate's dims may be one name
        return (dims,) if isinstance(dims, str) else tuple(dims)

    sizes = {}
    for dims, values, _ in [*c.coords.values(), *c.data_vars.values()]:
        for dim, size in zip(named(dims), np.shape(values), strict=True):
            if sizes.setdefault(dim, size) != size:
                raise NeuroedgeError(f"dimension {dim!r} has sizes {sizes[dim]} and {size}")
    with h5netcdf.File(path, "w") as f:
        f.dimensions = sizes
        for name, (dims, values, attrs) in [*c.coords.items(), *c.data_vars.items()]:
            values, attrs = np.asarray(values), dict(attrs)
            if values.dtype == bool:
                values, attrs["dtype"] = values.astype(np.int8), "bool"
            kw = {}
            if values.dtype.kind == "f":
                kw["fillvalue"] = np.nan
            if compress and values.ndim > 0 and values.size > 0 and name not in c.coords:
                kw.update(compression="gzip", compression_opts=COMPRESSION["complevel"],
                          shuffle=COMPRESSION["shuffle"])
            var = f.create_variable(name, named(dims), data=values, **kw)
            var.attrs.update(attrs)
        f.attrs.update(c.attrs)


def write_result(res: RunResult, out: str | Path, extra=None, *, compress: bool = True,
                 per_neuron_steps: bool = True) -> Path:
    """Write a run: ``result.nc`` (and whatever ``extra`` draws) first, ``summary.json`` last
    (its presence marks a complete result). A stale ``summary.json`` is removed first.

    Parameters
    ----------
    res : RunResult
    out : str or Path
        Output folder (created).
    extra : callable, optional
        ``extra(dataset, out)`` called after ``result.nc`` and before ``summary.json``
        (:func:`neuroedge.report.write_run` passes the figures); it gets the whole dataset.
    compress : bool
        Compress every variable (:data:`COMPRESSION`).
    per_neuron_steps : bool
        Write the per-neuron per-step arrays (:data:`PER_NEURON_STEP_VARIABLES`); without
        them the file's ``omitted_variables`` attribute names what was left out.

    Returns
    -------
    Path
        ``out``.
    """
    if not isinstance(out, str | Path):
        raise NeuroedgeError(f"out must be a folder's path, got {type(out).__name__}")
    out = check_output_dir(out, "out")  # a file there was a FileExistsError
    out.mkdir(parents=True, exist_ok=True)
    summary_path = out / "summary.json"
    if summary_path.exists():
        summary_path.unlink()
    c = res.contents()
    if not per_neuron_steps:
        drop = [v for v in PER_NEURON_STEP_VARIABLES if v in c.data_vars]
        c = Contents({k: v for k, v in c.data_vars.items() if k not in drop}, c.coords,
                     {**c.attrs, "omitted_variables": ", ".join(drop)})
    atomic_write(out / "result.nc", lambda p: write_netcdf(p, c, compress=compress))
    if extra is not None:
        extra(res.dataset, out)
    write_json(summary_path, res.summary)
    return out
