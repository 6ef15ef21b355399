"""Rendezvous scenarios end to end on a short horizon, and the animation."""

import json

import numpy as np
import pytest
import xarray as xr
from PIL import Image

import neuroedge as ne
from neuroedge.cli.main import main
from neuroedge.plants.cw import cw_closed_form, mean_motion

SHORT = {"simulation.duration": 30.0}


@pytest.mark.parametrize("name", ["rendezvous", "rendezvous-static", "rendezvous-moving"])
def test_cli_short_run(name, tmp_path):
    out = tmp_path / name
    rc = main(["run", name, "--set", "simulation.duration=25", "--compare-free", "--out",
               str(out)])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == 2500 and s["N"] == 50
    assert "final_position_error_m" in s
    if name != "rendezvous":
        for key in ("min_obstacle_distance_cloud", "min_obstacle_distance_plant",
                    "keepout_radius", "interaction_start_s", "interaction_end_s",
                    "qp_failures", "energy_increase_vs_free"):
            assert key in s, key
        # the filter has started acting within 25 s (the windows open near 19 s and 22.6 s)
        assert 15.0 < s["interaction_start_s"] < 25.0
    for f in ("fig_trajectory3d.png", "fig_control_window.png", "result.nc"):
        assert (out / f).is_file()


def test_cloud_reference_is_the_closed_form_lqr_loop():
    """The cloud's reference equals the exact closed loop x' = (A - BK) x, by expm."""
    from scipy.linalg import expm

    res = ne.run("rendezvous", overrides={"simulation.duration": 5.0, "link.schedule": "always"})
    ds = res.dataset
    scn = res.scenario
    plant = ne.sim.assembly.build_plant(scn.plant, scn.dt)
    K = ne.lqr(plant.A, plant.B, 1e-6 * np.eye(6), np.eye(3))
    # ZOH of u = -K x[k] held over each step: x[k+1] = (Ad - Bd K) x[k], Ad and Bd from the
    # matrix exponential of the augmented system computed here
    aug = np.zeros((9, 9))
    aug[:6, :6], aug[:6, 6:] = plant.A, plant.B
    E = expm(aug * scn.dt)
    Phi = E[:6, :6] - E[:6, 6:] @ K
    x = np.array(scn.plant["x0"], dtype=float)
    for _ in range(ds.sizes["time"]):
        x = Phi @ x
    np.testing.assert_allclose(ds.x_ref_final.values, x, rtol=1e-9, atol=1e-9)
    # and with no thrust the plant model follows the closed-form Hill solution
    free = plant.Ad @ np.array(scn.plant["x0"], dtype=float)
    np.testing.assert_allclose(free, cw_closed_form(scn.plant["x0"], [0.01], mean_motion())[0],
                               rtol=1e-9, atol=1e-9)


def test_neither_path_enters_the_keepout_on_the_static_obstacle():
    res = ne.run("rendezvous-static", overrides={"simulation.duration": 80.0},
                 compare_free=False)
    s = res.summary
    assert s["min_obstacle_distance_cloud"] > s["keepout_radius"]
    assert s["min_obstacle_distance_plant"] > s["keepout_radius"]
    assert not s["keepout_entered_plant"] and s["qp_failures"] == 0
    # check against the dataset directly
    ds = res.dataset
    d = np.linalg.norm(ds.x.values[:, :3] - ds.obstacle_position.values[:, 0], axis=1)
    assert d.min() >= s["min_obstacle_distance_plant"] - 1e-12


def test_animation_writes_a_gif_with_the_expected_frames(tmp_path, monkeypatch):
    out = tmp_path / "run"
    assert main(["run", "rendezvous-moving", "--set", "simulation.duration=3",
                 "--no-figures", "--out", str(out)]) == 0
    assert main(["animate", str(out), "--frames", "8"]) == 0
    im = Image.open(out / "animation.gif")
    assert im.n_frames == 8
    # each frame is drawn once (matplotlib's FuncAnimation.save drew each twice, plus one)
    from matplotlib.figure import Figure

    from neuroedge.report.animation import animate

    draws, seen = [], []
    real = Figure.draw
    monkeypatch.setattr(Figure, "draw", lambda self, r: draws.append(1) or real(self, r))
    animate(out, tmp_path / "again.gif", frames=8, progress=lambda k, n: seen.append((k, n)))
    assert len(draws) == 8 and seen == [(k, 8) for k in range(1, 9)]
    assert (tmp_path / "again.gif").read_bytes() == (out / "animation.gif").read_bytes()
    with xr.open_dataset(out / "result.nc") as ds:
        assert "obstacle_position" in ds
    # bad options are one line each, exit 2 (they were tracebacks, exit 1)
    (tmp_path / "afile").write_text("x")
    for args, want in ((["--fps", "0"], "fps must be >= 1"),
                       (["--out", str(tmp_path / "x.mp4")], "does not end in .gif"),
                       (["--out", str(tmp_path / "afile" / "a.gif")], "is a file"),
                       (["--frames", "100000"], "frames must be at most the run's 300 steps")):
        with pytest.raises(ne.NeuroedgeError, match=want):
            animate(out, **{"fps": 15, **{a.lstrip("-"): (int(v) if v.isdigit() else v)
                                          for a, v in [args]}})


def test_figures_of_an_obstacle_run_the_filter_never_acted_in(tmp_path):
    # 1 s: the filter never acts, the summary's window is None (stored as "null"); the
    # control-window figure used to fail on float("null") after half the figures were written
    out = tmp_path / "run"
    assert main(["run", "rendezvous-static", "--set", "simulation.duration=1",
                 "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["interaction_start_s"] is None
    assert (out / "fig_control_window.png").stat().st_size > 1000


def test_animate_refuses_an_incomplete_run(tmp_path, capsys):
    (tmp_path / "result.nc").write_bytes(b"")
    assert main(["animate", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no complete run" in err[0]


def test_animation_as_mp4_when_imageio_ffmpeg_is_installed(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "run"
    assert main(["run", "rendezvous-moving", "--set", "simulation.duration=2",
                 "--no-figures", "--out", str(out)]) == 0
    assert main(["animate", str(out), "--frames", "6", "--format", "mp4"]) == 0
    data = (out / "animation.mp4").read_bytes()
    assert len(data) > 1000 and data[4:8] == b"ftyp"  # an MP4 container
