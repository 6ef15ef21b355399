"""The two readings (scenario overlays) and the reading search."""

from __future__ import annotations

import json

import numpy as np
import pytest

import neuroedge as ne
from neuroedge import NeuroedgeError
from neuroedge.cli.main import main
from neuroedge.config.readings import AXES, READINGS, label, reading_overrides
from neuroedge.config.scenario import load_scenario


def test_text_is_the_scenario_as_written_and_figures_its_four_choices():
    lin, rv = load_scenario("linear"), load_scenario("rendezvous")
    assert reading_overrides("text", lin) == {}
    assert reading_overrides("figures", lin) == {
        "network.spike_rule": "capped", "link.schedule": "gated",
        "network.plant_reads": "end", "network.decoder_var": 100.0}
    # the decoder's "covariance" read as the std of each entry: the scenario's value squared
    assert reading_overrides({"decoder": "std"}, rv)["network.decoder_var"] == pytest.approx(1e-6)
    assert set(READINGS["figures"]) <= set(AXES)
    assert label({"decoder": "variance", "schedule": "gated"}) == "schedule=gated"


@pytest.mark.parametrize("bad, msg", [("paper", "reading must be one of"),
                                      ({"speed": "fast"}, "unknown reading axis"),
                                      ({"schedule": "never"}, "has no value"),
                                      (3, "reading must be a name")])
def test_a_bad_reading_is_named(bad, msg):
    with pytest.raises(NeuroedgeError, match=msg):
        ne.run("linear", reading=bad, overrides={"simulation.duration": 0.1})


def test_the_api_reading_is_the_overlay_and_overrides_win():
    ov = {"simulation.duration": 1.0, "network.N": 10}
    a = ne.run("linear", reading="figures", overrides=ov).summary
    b = ne.run("linear", overrides={**reading_overrides("figures", load_scenario("linear")),
                                    **ov}).summary
    assert a["spikes"] == b["spikes"] and a["link_schedule"] == "gated"
    assert a["normalized_control_error"] == b["normalized_control_error"]
    c = ne.run("linear", reading="figures", overrides={**ov, "link.schedule": "seed"}).summary
    assert c["link_schedule"] == "seed"


def test_run_and_sweep_take_reading_on_the_command_line(tmp_path):
    assert main(["run", "linear", "--reading", "figures", "--set", "simulation.duration=0.5",
                 "--no-figures", "--out", str(tmp_path / "r")]) == 0
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["link_schedule"] == "gated" and s["link_duty_cycle"] == 1.0
    assert main(["sweep", "linear", "--N", "5,10", "--seeds", "1", "--reading", "figures",
                 "--set", "simulation.duration=0.3", "--no-figures",
                 "--out", str(tmp_path / "s")]) == 0
    assert main(["run", "linear", "--reading", "fig", "--out", str(tmp_path / "x")]) != 0


def test_the_search_is_a_labelled_dataset_and_resumes(tmp_path):
    from neuroedge.studies.readings import search

    lines = []
    grid = {"plant_reads": ("start", "end")}
    res = search(tmp_path, grid, seeds=5, jobs=1, rendezvous=False, progress=lines.append)
    ds = res["dataset"]
    assert ds.sizes["reading"] == 2 and ds.sizes["claim"] == 16 and ds.sizes["metric"] == 4
    assert list(ds.plant_reads.values) == ["end", "start"] or list(
        ds.plant_reads.values) == ["start", "end"]
    assert (ds.reproduced.values == ds.claim_reproduced.sum("claim").values).all()
    assert (tmp_path / "readings.nc").is_file()
    # the end-of-step read changes which u the plant held, not the end-of-step error
    rec = {r["label"]: r for r in res["workbench"]}
    a, b = rec["as written"]["scores"]["control"], rec["plant_reads=end"]["scores"]["control"]
    key = "Fig. 5b: normalized tracking error falls 96 % from N = 5 to 30"
    assert a["claims"][key][1] == pytest.approx(b["claims"][key][1])
    lines.clear()
    search(tmp_path, grid, seeds=5, jobs=1, rendezvous=False, progress=lines.append)
    assert "2 already in" in lines[0] and "0 to run" in lines[0]
    with pytest.raises(NeuroedgeError, match="seeds must be"):
        search(tmp_path, grid, seeds=3, rendezvous=False)
    assert np.isfinite(ds.measured.values).any()
