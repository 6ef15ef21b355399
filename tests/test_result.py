"""neuroedge.sim.result: the labelled dataset, summary.json written last, result.nc compressed
by default with the per-neuron per-step arrays optional."""

import json

import h5py
import numpy as np
import pytest
import xarray as xr

import neuroedge as ne
from neuroedge.sim.result import write_result


@pytest.fixture(scope="module")
def short():
    return ne.run("linear", overrides={"simulation.duration": 0.5})


def test_dataset_carries_every_parameter(short):
    ds = short.dataset
    assert ds.attrs["scenario"] == "linear"
    assert ds.attrs["network.N"] == short.scenario.network.N
    assert ds.sizes["time"] == 50 and ds.x.dims == ("time", "state")
    assert json.loads(ds.attrs["scenario_toml_json"])["name"] == "linear"


def test_summary_is_written_last(tmp_path, short):
    out = write_result(short, tmp_path / "ok")
    assert json.loads((out / "summary.json").read_text())["steps"] == 50

    def broken(ds, where):
        raise RuntimeError("figure failed")

    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "summary.json").write_text("{}")  # a stale one from an earlier run
    with pytest.raises(RuntimeError):
        write_result(short, tmp_path / "bad", extra=broken)
    assert not (tmp_path / "bad" / "summary.json").exists()  # no result that looks complete


@pytest.fixture(scope="module")
def long_run():
    return ne.run("linear", overrides={"simulation.duration": 30.0})  # 3,000 steps


def test_result_nc_is_compressed_and_reads_back_exactly(long_run, tmp_path):
    long_run.write(tmp_path / "z")
    long_run.write(tmp_path / "plain", compress=False)
    z, plain = tmp_path / "z" / "result.nc", tmp_path / "plain" / "result.nc"
    with h5py.File(z) as f:
        assert f["u_hat"].compression == "gzip" and f["u_hat"].shuffle
    with h5py.File(plain) as f:
        assert f["u_hat"].compression is None
    assert z.stat().st_size < plain.stat().st_size
    with xr.open_dataset(z, engine="h5netcdf") as ds:
        for v in long_run.dataset.data_vars:
            np.testing.assert_array_equal(ds[v].values, long_run.dataset[v].values)
        assert ds.attrs["summary.spikes"] == long_run.summary["spikes"]


def test_per_neuron_per_step_arrays_are_optional(long_run, tmp_path):
    long_run.write(tmp_path / "light", per_neuron_steps=False)
    with xr.open_dataset(tmp_path / "light" / "result.nc", engine="h5netcdf") as ds:
        assert "spikes" not in ds and "omega_s_row0" not in ds
        assert "u_hat" in ds and "omega_s" in ds  # per-step and final arrays stay
        assert "spikes" in ds.attrs["omitted_variables"]
    assert (tmp_path / "light" / "summary.json").exists()
    assert "spikes" in long_run.dataset  # the result in memory is untouched


def test_dataset_is_built_on_first_access_from_the_run_as_it_ended():
    res = ne.run("linear", overrides={"simulation.duration": 1.0})
    assert res._dataset is None  # nothing built yet
    verdict = res.summary["verdict"]
    res.summary["verdict"] = "changed after the run"
    ds = res.dataset
    assert ds is res.dataset  # built once
    assert ds.attrs["summary.verdict"] == verdict
    assert ds["spikes"].values.sum() == res.summary["spikes"]
    assert ds["u_hat"].dims == ("time", "input")


def test_importing_the_package_leaves_the_heavy_libraries_out():
    # python-control, scipy.signal and .sparse, xarray (and dask) are imported where they are
    # used; a run's summary needs none of them
    import subprocess
    import sys

    code = ("import sys, neuroedge as ne; r = ne.run('linear', overrides="
            "{'simulation.duration': 0.2}); print(sorted(m for m in ('control', 'scipy.signal', "
            "'scipy.sparse', 'xarray', 'dask') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    assert out == "[]"


def test_json_files_hold_no_nan_token(tmp_path):
    """JSON has no NaN or Infinity: write_json writes null for them (NumPy's too), so strict
    parsers read every file the project writes."""
    import json

    import numpy as np

    from neuroedge.io import write_json

    p = write_json(tmp_path / "x.json", {"a": float("nan"), "b": [np.float64("inf"), 1.5],
                                         "c": np.float32(2.5), "d": {"e": -np.inf}, "f": 3})
    doc = json.loads(p.read_text(), parse_constant=lambda c: pytest.fail(c))
    assert doc == {"a": None, "b": [None, 1.5], "c": 2.5, "d": {"e": None}, "f": 3}


def test_every_variable_of_a_result_is_labelled():
    """result.nc: every variable and coordinate has a long_name; the energies, the time and
    the counts name their units; the package version is an attribute."""
    import neuroedge as ne

    ds = ne.run("linear", overrides={"simulation.duration": 0.3}).dataset
    assert [v for v in ds.variables if "long_name" not in ds[v].attrs] == []
    assert ds["time"].attrs["units"] == "s" and ds["energy_per_step_pJ"].attrs["units"] == "pJ"
    assert ds.attrs["neuroedge_version"] == ne.__version__


@pytest.mark.parametrize("scenario", ["linear", "rendezvous-static"])
def test_result_nc_reads_back_as_xarray_writes_it_without_importing_xarray(scenario, tmp_path):
    """result.nc is written through h5netcdf, not xarray: xarray.open_dataset reads back the
    dataset in memory (every variable, coordinate and attribute, identical), and the file is
    the one xarray's own to_netcdf writes (each HDF5 object's type, dtype, compression,
    chunks and attribute names), obstacles' extra variables included."""
    import subprocess
    import sys

    from neuroedge.sim.result import COMPRESSION

    code = (f"import sys, neuroedge as ne\nr = ne.run({scenario!r}, overrides="
            "{'simulation.duration': 2.0})\n"
            f"r.write({str(tmp_path / 'sub')!r})\nprint('xarray' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[-1] == "False"
    res = ne.run(scenario, overrides={"simulation.duration": 2.0})
    res.write(tmp_path / "ours")
    res.write(tmp_path / "light", per_neuron_steps=False)
    ds = res.dataset
    ds.to_netcdf(tmp_path / "theirs.nc", engine="h5netcdf", encoding={
        v: dict(COMPRESSION) for v in ds.data_vars if ds[v].ndim > 0})
    with (xr.open_dataset(tmp_path / "ours" / "result.nc", engine="h5netcdf") as a,
          xr.open_dataset(tmp_path / "theirs.nc", engine="h5netcdf") as b):
        assert a.identical(b) and a.identical(ds)
        assert a["taught"].dtype == ds["taught"].dtype
        if scenario == "rendezvous-static":
            assert "obstacle_position" in a and "obstacle" in a.sizes
    with xr.open_dataset(tmp_path / "light" / "result.nc", engine="h5netcdf") as light:
        assert light.identical(ds.drop_vars(["spikes", "omega_s_row0"]).assign_attrs(
            omitted_variables="spikes, omega_s_row0"))

    def layout(path):
        with h5py.File(path) as f:
            seen = {"/": sorted(f.attrs)}
            f.visititems(lambda n, o: seen.__setitem__(n, (
                type(o).__name__, str(getattr(o, "dtype", "")), getattr(o, "compression", None),
                getattr(o, "shuffle", None), getattr(o, "chunks", None), sorted(o.attrs))))
        return seen

    assert layout(tmp_path / "ours" / "result.nc") == layout(tmp_path / "theirs.nc")


def test_contents_without_a_builder_come_from_the_dataset(short, tmp_path):
    """A RunResult made from a dataset (not a run's builder) writes the same file."""
    from neuroedge.sim.result import RunResult

    again = RunResult(short.scenario, short.dataset, short.summary, short.records)
    again.write(tmp_path / "again")
    with xr.open_dataset(tmp_path / "again" / "result.nc", engine="h5netcdf") as a:
        assert a.identical(short.dataset)
