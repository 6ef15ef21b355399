"""neuroedge.sim.result: the labelled dataset, and summary.json written last."""

import json

import pytest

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
