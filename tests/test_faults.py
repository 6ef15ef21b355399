"""``neuroedge faults``: fault grids through the sweep machinery, rows, files, figures."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from neuroedge import NeuroedgeError
from neuroedge.cli.main import main
from neuroedge.studies.faults import faults, parse_outage, setting_label, write_faults

SHORT = {"simulation.duration": 1.0, "link.schedule": "teach:0.5",
         "network.k_anneal": [0.25, 0.5]}


@pytest.mark.parametrize("text, want", [("1:2", (1.0, 2.0)), ("-5:0.5", (-5.0, 0.5)),
                                        ("none", None)])
def test_parse_outage(text, want):
    assert parse_outage(text) == want


@pytest.mark.parametrize("text", ["2:1", "1", "a:b", "1:1", "1:inf"])
def test_parse_outage_rejects(text):
    with pytest.raises(NeuroedgeError, match="outage"):
        parse_outage(text)


def test_grid_rows_files_and_resume(tmp_path):
    rows = faults("linear-autonomy", loss=[0.0, 0.5], latency_steps=[0, 3],
                  outage=[None, (0.2, 0.3)], seeds=2, overrides=SHORT, out=tmp_path)
    assert len(rows) == 2 * 2 * 2 * 2
    assert {r["label"] for r in rows} == {
        setting_label({"loss": a, "latency_steps": b, "outage": c})
        for a in (0.0, 0.5) for b in (0, 3) for c in (None, (0.2, 0.3))}
    for r in rows:
        for k in ("seed", "normalized_control_error_after_cut", "messages_lost",
                  "link_retries", "verdict"):
            assert k in r
    clean = [r for r in rows if r["loss"] == 0 and r["latency_steps"] == 0
             and r["outage"] is None]
    assert all(r["messages_lost"] == 0 for r in clean)
    assert all(r["messages_lost"] > 0 for r in rows if r["loss"] == 0.5)
    # the runs are stored by the sweep machinery; a rerun reuses them (same rows)
    again = faults("linear-autonomy", loss=[0.0, 0.5], latency_steps=[0, 3],
                   outage=[None, (0.2, 0.3)], seeds=2, overrides=SHORT, out=tmp_path)
    assert again == rows
    write_faults(rows, tmp_path, "linear-autonomy")
    saved = json.loads((tmp_path / "faults.json").read_text())
    assert saved["rows"] == json.loads(json.dumps(rows))
    ds = xr.open_dataset(tmp_path / "faults.nc")
    assert ds.sizes == {"setting": 8, "seed": 2}
    got = ds["messages_lost"].values
    want = np.array([[r["messages_lost"] for r in rows if r["setting"] == s] for s in range(8)])
    np.testing.assert_array_equal(got, want)


def test_a_bad_fault_setting_fails_before_anything_runs(tmp_path):
    with pytest.raises(NeuroedgeError, match="link.loss"):
        faults("linear-autonomy", loss=[0.0, 1.0], seeds=1, overrides=SHORT, out=tmp_path)
    assert not (tmp_path / "settings").exists()


def test_cli_writes_table_files_and_figures(tmp_path, capsys):
    out = tmp_path / "f"
    args = ["faults", "linear-autonomy", "--loss", "0,0.3", "--seeds", "2", "--out", str(out)]
    for s in [f"{k}={v}" for k, v in SHORT.items()]:
        args += ["--set", s]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "loss=0.3" in text and "runs not ok" in text
    assert (out / "faults.json").exists() and (out / "faults.nc").exists()
    assert (out / "faults_normalized_control_error_after_cut_vs_loss.png").stat().st_size > 0
    assert main(["faults", "linear-autonomy", "--latency", "1.5", "--out", str(out)]) == 2
