"""The command line end to end: files written, and one-line errors on bad input."""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np
import pytest
import xarray as xr

from neuroedge.cli.main import main

SUMMARY_KEYS = {
    "scenario", "N", "seed", "steps", "substeps", "normalized_control_error", "control_mse",
    "state_deviation_rel", "state_deviation_max", "spikes", "spike_fraction", "energy_pJ",
    "messages_down", "messages_up", "link_duty_cycle", "weight_updates", "wall_s",
}
CUT_KEYS = {"normalized_control_error_after_cut", "state_deviation_max_after_cut"}
FIGURES = ["fig3_states.png", "fig4_control.png", "fig5a_raster_energy.png", "fig6_weights.png"]
#: each PNG with its vector twin beside it
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SHORT = ["--set", "simulation.duration=1.0"]


def test_run_writes_dataset_summary_and_figures(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["run", "linear", *SHORT, "--N", "12", "--seed", "3", "--out", str(out)])
    assert rc == 0
    captured = capsys.readouterr()
    assert "spikes" in captured.out and captured.err == ""
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert (summary["scenario"], summary["N"], summary["seed"], summary["steps"],
            summary["substeps"]) == ("linear", 12, 3, 100, 10)
    assert summary["energy_pJ"] == pytest.approx(23.6 * summary["spikes"])
    with xr.open_dataset(out / "result.nc", engine="h5netcdf") as ds:
        assert {"time", "neuron", "input", "state"} <= set(ds.sizes)
        assert (ds.sizes["time"], ds.sizes["neuron"], ds.sizes["input"],
                ds.sizes["state"]) == (100, 12, 1, 2)
        assert int(ds.attrs["network.N"]) == 12 and int(ds.attrs["network.seed"]) == 3
        assert int(ds.spikes.values.sum()) == summary["spikes"]
        u, uh = ds.u.values, ds.u_hat.values
        assert summary["normalized_control_error"] == pytest.approx(
            np.linalg.norm(u - uh) / np.linalg.norm(u), rel=1e-9)
    for name in FIGURES:
        data = (out / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000
    # nothing left behind by the atomic writes, and PNG only (the report writes the SVGs)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["result.nc", "summary.json", *FIGURES])


@pytest.mark.parametrize("schedule", ["cut:0.5", "teach:0.5"])
def test_cut_runs_report_after_cut_metrics(tmp_path, schedule):
    out = tmp_path / "cut"
    rc = main(["run", "linear-autonomy", *SHORT, "--link", schedule, "--no-figures",
               "--out", str(out)])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert (SUMMARY_KEYS | CUT_KEYS) <= set(summary)
    assert all(math.isfinite(summary[k]) for k in CUT_KEYS)
    assert not any((out / f).exists() for f in FIGURES)
    with xr.open_dataset(out / "result.nc", engine="h5netcdf") as ds:
        assert ds.attrs["link.schedule"] == schedule
        assert int(ds.messages_down.values[50:].sum()) == 0


def test_eta_and_link_options_reach_the_scenario(tmp_path):
    out = tmp_path / "o"
    assert main(["run", "linear", *SHORT, "--eta", "0", "--link", "always", "--no-figures",
                 "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["eta"] == 0 and s["weight_updates"] == 0 and s["link_schedule"] == "always"
    # a u per step, plus the session's WELCOME and the SUBSCRIBE's ACK
    assert s["messages_down"] == 100 + 2 and s["link_duty_cycle"] == 1.0


def test_a_table_given_to_set_is_merged_into_the_scenario_table(tmp_path):
    """``--set 'network={N=10}'`` is ``--set network.N=10``: the scenario's other [network]
    keys (spike_rule = "greedy", not the default "one") stay."""
    out = tmp_path / "o"
    assert main(["run", "linear", *SHORT, "--set", "network={N=10}", "--no-figures",
                 "--out", str(out)]) == 0
    with xr.open_dataset(out / "result.nc", engine="h5netcdf") as ds:
        assert int(ds.attrs["network.N"]) == 10
        assert ds.attrs["network.spike_rule"] == "greedy"
        assert float(ds.attrs["network.k"]) == 500.0


def test_scenario_file_as_positional_argument(tmp_path):
    text = (resources.files("neuroedge.config") / "scenarios" / "linear.toml").read_text()
    f = tmp_path / "mine.toml"
    f.write_text(text.replace('name = "linear"', 'name = "mine"'))
    out = tmp_path / "o"
    assert main(["run", str(f), *SHORT, "--no-figures", "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["scenario"] == "mine"


def test_scenarios_command_lists_builtins(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "linear" in out and "linear-autonomy" in out


def _bad_toml(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text('name = "broken"\n[plant\nA = [[0.0, 1.0]]\n')
    return f


BAD = {
    "A-not-square": (["--set", "plant.A=[[0.0, 1.0]]"], "A must be square"),
    "B-rows": (["--set", "plant.B=[[0.0], [1.0], [2.0]]"], "B has shape"),
    "x0-nan": (["--set", "plant.x0=[nan, 2.0]"], "plant.x0"),
    "x0-length": (["--set", "plant.x0=[1.0, 2.0, 3.0]"], "x0 has length 3"),
    "dt-zero": (["--set", "simulation.dt=0"], "simulation.dt"),
    "dt-negative": (["--set", "simulation.dt=-0.01"], "simulation.dt"),
    "unknown-key": (["--set", "network.bogus=1"], "network.bogus"),
    "unknown-section": (["--set", "bogus.key=1"], "bogus.key"),
    "unknown-schedule": (["--link", "sometimes"], "sometimes"),
    "unknown-option": (["--bogus"], "--bogus"),
    "bad-int": (["--N", "many"], "--N"),
    "bad-N": (["--N", "0"], "--N must be >= 1, got 0"),
    "set-syntax": (["--set", "network.N"], "KEY=VALUE"),
    "bad-loss": (["--set", "link.loss=2"], "link.loss"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_input_is_one_line_on_stderr_and_no_summary(name, tmp_path, capsys):
    args, what = BAD[name]
    out = tmp_path / "out"
    rc = main(["run", "linear", *SHORT, *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc != 0
    lines = err.strip("\n").split("\n")
    assert len(lines) == 1, err
    assert lines[0].startswith("neuroedge: error:")
    assert what in lines[0]
    assert not (out / "summary.json").exists()


MALFORMED = [
    pytest.param("link.outages=[1.0, 2.0]", "outages"),
    pytest.param("link.outages=[[1.0, 'a']]", "outages"),
    pytest.param("network.state_scale=5", "state_scale"),
    pytest.param("network.state_scale=['a', 1.0]", "state_scale"),
    pytest.param("network.k_anneal=5", "k_anneal"),
    pytest.param("controller.Q=[[1.0, 2.0], [3.0]]", "Q"),
    pytest.param("controller.R='a'", "R"),
    pytest.param("obstacles=3", "obstacles"),
]


@pytest.mark.parametrize("setting, what", MALFORMED)
def test_malformed_values_are_one_line_errors(setting, what, tmp_path, capsys):
    out = tmp_path / "out"
    try:
        rc = main(["run", "linear", *SHORT, "--set", setting, "--no-figures", "--out", str(out)])
    except Exception as exc:  # a traceback is a bug: report it as a failed assertion
        pytest.fail(f"main() raised {type(exc).__name__}: {exc}")
    err = capsys.readouterr().err.strip().split("\n")
    assert rc != 0 and len(err) == 1, err
    assert err[0].startswith("neuroedge: error:") and what in err[0]
    assert not (out / "summary.json").exists()


def test_unknown_scenario_name(tmp_path, capsys):
    rc = main(["run", "no-such-scenario", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().split("\n")
    assert rc != 0 and len(err) == 1
    assert err[0].startswith("neuroedge: error:") and "no-such-scenario" in err[0]
    assert not (tmp_path / "o" / "summary.json").exists()


def test_malformed_toml_file(tmp_path, capsys):
    f = _bad_toml(tmp_path)
    for argv in (["run", str(f)], ["run", "--scenario", str(f)]):
        rc = main([*argv, "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err.strip().split("\n")
        assert rc != 0 and len(err) == 1, err
        assert err[0].startswith("neuroedge: error:")
        assert "malformed TOML" in err[0] and "broken.toml" in err[0]
        assert not (tmp_path / "o" / "summary.json").exists()


def test_scenario_option_takes_the_place_of_the_positional(tmp_path, capsys):
    f = _bad_toml(tmp_path)
    rc = main(["run", "--scenario", str(f), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().split("\n")
    assert rc != 0 and len(err) == 1, err
    assert err[0].startswith("neuroedge: error:") and "malformed TOML" in err[0]
    text = (resources.files("neuroedge.config") / "scenarios" / "linear.toml").read_text()
    good = tmp_path / "good.toml"
    good.write_text(text.replace('name = "linear"', 'name = "good"'))
    out = tmp_path / "g"
    assert main(["run", "--scenario", str(good), *SHORT, "--no-figures", "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["scenario"] == "good"
    err = capsys.readouterr().err.strip().split("\n")  # a deprecated spelling: it warns
    assert err == ["neuroedge: warning: --scenario FILE is deprecated and will be removed: give "
                   "the file as SCENARIO (neuroedge run FILE)"], err
    out2 = tmp_path / "g2"  # the positional: the same run, no warning
    assert main(["run", str(good), *SHORT, "--no-figures", "--out", str(out2)]) == 0
    assert capsys.readouterr().err == ""
    assert (json.loads((out2 / "summary.json").read_text())["normalized_control_error"]
            == json.loads((out / "summary.json").read_text())["normalized_control_error"])


def test_run_without_a_scenario_is_an_error(tmp_path, capsys):
    rc = main(["run", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().split("\n")
    assert rc != 0 and len(err) == 1 and err[0].startswith("neuroedge: error:"), err
    assert not (tmp_path / "o" / "summary.json").exists()


def test_stale_summary_is_removed_before_a_new_result_is_written(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "summary.json").write_text('{"stale": true}')
    assert main(["run", "linear", *SHORT, "--no-figures", "--out", str(out)]) == 0
    assert "stale" not in json.loads((out / "summary.json").read_text())


def test_realtime_overruns_are_a_warning_and_the_latency_is_shown(capsys):
    """A real-time run whose steps overran says so on the terminal, with the wall-clock
    latency of u in the summary table (a run without overruns prints no such warning)."""
    from neuroedge.cli.main import print_summary, print_verdict

    s = {"verdict": "ok", "realtime": True, "realtime_steps": 301, "realtime_overruns": 11,
         "realtime_overrun_max_s": 0.052, "realtime_unanswered_steps": 17,
         "u_wall_latency_p50_s": 0.0005, "u_wall_latency_p99_s": 0.118}
    print_summary(s, "t")
    print_verdict(s)
    out = " ".join(capsys.readouterr().out.split())
    assert "p99 (s) │ 0.118 │" in out and "overran their period │ 11" in out
    assert "warning: real time: 11 of 301 steps overran their period (at most 52.0 ms late)" in out
    print_verdict({**s, "realtime_overruns": 0})
    assert "warning" not in capsys.readouterr().out


def test_a_run_into_a_folder_with_an_earlier_runs_figures_says_so(tmp_path, capsys):
    """--no-figures into a folder of an earlier run left its figures beside the new results
    without a word."""
    import os

    out = tmp_path / "rr"
    assert main(["run", "linear", "--set", "simulation.duration=0.5", "--out", str(out)]) == 0
    for f in out.glob("fig*.png"):  # written a while ago
        os.utime(f, (f.stat().st_atime - 60, f.stat().st_mtime - 60))
    capsys.readouterr()
    assert main(["run", "linear", "--set", "simulation.duration=0.5", "--no-figures",
                 "--out", str(out)]) == 0
    assert f"{out} still holds an earlier run's fig3_states.png" in " ".join(
        capsys.readouterr().out.split())


def test_version_and_the_scenario_list_line_up(capsys):
    from neuroedge import __version__, builtin_names

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"neuroedge {__version__}"
    assert main(["scenarios"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip()]
    width = max(len(n) for n in builtin_names())
    assert {ln[width] for ln in lines} == {" "} and {ln[width + 1] for ln in lines} != {" "}
    assert "SPEC.md" not in "".join(lines)  # a file users do not have


def test_run_prints_its_summary_before_drawing_the_figures_and_plot_draws_them_later(
        tmp_path, capsys):
    """The summary and the verdict come as soon as the run is done (result.nc and
    summary.json written), the figures after them; with --no-figures none is drawn, and
    `neuroedge plot RUN_DIR` draws the same figures from result.nc alone."""
    out = tmp_path / "out"
    assert main(["run", "linear", *SHORT, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.index("spikes") < text.index("verdict") < text.index("drawing the figures")
    drawn = {p.name: p.stat().st_size for p in out.glob("fig*.png")}
    assert sorted(drawn) == sorted(FIGURES)
    bare = tmp_path / "bare"
    assert main(["run", "linear", *SHORT, "--no-figures", "--out", str(bare)]) == 0
    assert "drawing" not in capsys.readouterr().out
    assert sorted(p.name for p in bare.iterdir()) == ["result.nc", "summary.json"]
    assert main(["plot", str(bare)]) == 0
    assert "wrote 4 figures" in capsys.readouterr().out
    for name in FIGURES:
        data = (bare / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000
    elsewhere = tmp_path / "figs"
    assert main(["plot", str(bare), "--out", str(elsewhere)]) == 0
    assert sorted(p.name for p in elsewhere.iterdir()) == sorted(FIGURES)


def test_plot_of_a_folder_without_a_run_is_a_one_line_error(tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("neuroedge: error:") and "holds no result.nc" in err
    (tmp_path / "result.nc").write_text("not netCDF")
    assert main(["plot", str(tmp_path)]) == 2
    assert "cannot be read as a run's result" in capsys.readouterr().err
    assert not list(tmp_path.glob("fig*.png"))
    light = tmp_path / "light"
    assert main(["run", "linear", *SHORT, "--no-figures", "--out", str(light)]) == 0
    import neuroedge as ne

    ne.run("linear", overrides={"simulation.duration": 0.3}).write(light,
                                                                   per_neuron_steps=False)
    capsys.readouterr()
    assert main(["plot", str(light)]) == 2
    assert "without the per-neuron per-step arrays" in capsys.readouterr().err


def test_the_obstacle_free_twin_runs_only_on_request(tmp_path):
    """`neuroedge run` of an obstacle scenario runs its obstacle-free twin (and reports the
    energy against it) only with --compare-free; the other keys are the same run's."""
    short = ["--set", "simulation.duration=2", "--no-figures"]
    assert main(["run", "rendezvous-static", *short, "--out", str(tmp_path / "a")]) == 0
    assert main(["run", "rendezvous-static", *short, "--compare-free",
                 "--out", str(tmp_path / "b")]) == 0
    a, b = (json.loads((tmp_path / d / "summary.json").read_text()) for d in "ab")
    twin = {"energy_pJ_free", "spikes_free", "energy_increase_vs_free"}
    assert not twin & set(a) and twin <= set(b)
    assert (a["spikes"], a["energy_pJ"]) == (b["spikes"], b["energy_pJ"])
    import neuroedge as ne

    free = ne.run("rendezvous-static", overrides={"simulation.duration": 2}).summary
    assert b["energy_increase_vs_free"] == pytest.approx(free["energy_increase_vs_free"])


# ------------------------------------------------------------------ one command-line grammar

def _help(argv, capsys) -> str:
    assert main([*argv, "--help"]) == 0
    return capsys.readouterr().out


def _command_tree():
    """Every command of ``neuroedge`` (groups included), as (path, click command, context)."""
    import typer

    from neuroedge.cli.main import app

    def walk(cmd, path, parent=None):
        ctx = cmd.context_class(cmd, info_name=path.split()[-1], parent=parent)
        yield path, cmd, ctx
        for name in getattr(cmd, "list_commands", lambda ctx: [])(ctx):
            yield from walk(cmd.get_command(ctx, name), f"{path} {name}", ctx)

    return list(walk(typer.main.get_command(app), "neuroedge"))


@pytest.mark.parametrize("argv, shown", [
    (["run"], ["--transport <inprocess|zenoh>", "--reading <text|figures>", "--N <int range>",
               "x>=1"]),
    (["sweep"], ["--backend <loky|dask|ray>", "--reading <text|figures>"]),
    (["faults"], ["--backend <loky|dask|ray>", "--reading <text|figures>", "x>=1"]),
    (["autonomy"], ["--schedule <teach|cut>", "--design <list[live|rehearsal|probe]>", "x>=1"]),
    (["animate"], ["--format <gif|mp4>", "x>=2"]),
    (["edge", "run"], ["--reading <text|figures>"]),
])
def test_help_shows_the_choices_and_bounds(argv, shown, capsys):
    text = " ".join(_help(argv, capsys).split())
    for want in shown:
        assert want in text, (argv, want)


@pytest.mark.parametrize("argv, want", [
    (["run", "linear", "--transport", "zmq"],
     "unknown transport 'zmq' for --transport; choose one of inprocess, zenoh"),
    (["run", "linear", "--reading=fig"],
     "unknown reading 'fig' for --reading; choose one of text, figures"),
    (["sweep", "linear", "--N", "5", "--backend", "mpi"],
     "unknown backend 'mpi' for --backend; choose one of loky, dask, ray"),
    (["faults", "linear", "--backend", "spark"], "unknown backend 'spark' for --backend"),
    (["autonomy", "linear", "--cut", "3", "--design", "live", "--design", "dream"],
     "unknown design 'dream' for --design; choose one of live, rehearsal, probe"),
    (["autonomy", "linear", "--cut", "3", "--schedule", "always"],
     "unknown schedule 'always' for --schedule; choose one of teach, cut"),
    (["animate", "somewhere", "--format", "avi"], "unknown format 'avi' for --format"),
    (["run", "linear", "--N", "0"], "--N must be >= 1, got 0"),
    (["run", "linear", "--N", "ten"], "--N expects an integer >= 1, got 'ten'"),
    (["faults", "linear", "--seeds", "0"], "--seeds must be >= 1, got 0"),
    (["suite", "--seeds", "-1"], "--seeds must be >= 1, got -1"),
    (["readings", "--seeds", "3"], "--seeds must be >= 5, got 3"),
    (["animate", "somewhere", "--fps", "0"], "--fps must be >= 1, got 0"),
    (["cloud", "serve", "linear", "--listen", "tcp/127.0.0.1:1", "--edges", "0"],
     "--edges must be >= 1, got 0"),
])
def test_a_bad_choice_or_count_is_one_line_naming_the_option_and_exit_2(argv, want, tmp_path,
                                                                         capsys):
    rc = main([*argv, *(["--out", str(tmp_path / "o")] if argv[0] not in
                        ("animate", "cloud") else [])])
    err = capsys.readouterr().err.strip("\n").split("\n")
    assert rc == 2 and len(err) == 1, err
    assert err[0] == f"neuroedge: error: {want}" or (err[0].startswith("neuroedge: error: ")
                                                     and want in err[0]), err
    assert not (tmp_path / "o").exists()  # refused before anything ran


def test_no_command_help_holds_raw_markup():
    n = 0
    for path, cmd, ctx in _command_tree():
        text = cmd.get_help(ctx)
        n += 1
        for raw in ("``", ":func:`", ":class:`", ":meth:`", ":data:`", ":mod:`", ":attr:`",
                    "\f", "Parameters\n"):
            assert raw not in text, (path, raw)
    assert n > 15  # every command and group was walked


def test_plain_strips_rst_markup():
    from neuroedge.cli import plain

    assert plain("as ``neuroedge run`` does; :func:`~neuroedge.sim.run` and "
                 ":data:`neuroedge.sim.verdict.EXIT_CODES`, `plot`") == (
        "as neuroedge run does; run and neuroedge.sim.verdict.EXIT_CODES, `plot`")


def test_top_level_help_groups_the_commands_in_order(capsys):
    text = _help([], capsys)
    heads = ["Running scenarios:", "Studies:", "The link:", "Inspecting and rendering:"]
    at = [text.index(h) for h in heads]
    assert at == sorted(at)
    ends = [*at[1:], len(text)]
    sections = {h: text[a:b] for h, a, b in zip(heads, at, ends, strict=True)}
    for head, names in (("Running scenarios:", ["run", "sweep", "faults", "warmup"]),
                        ("Studies:", ["reproduce", "autonomy", "compare", "zoo", "suite",
                                      "readings"]),
                        ("The link:", ["cloud", "edge", "keygen", "attack"]),
                        ("Inspecting and rendering:", ["scenarios", "plot", "animate"])):
        listed = [line.split()[0] for line in sections[head].splitlines()[1:] if line.strip()]
        assert listed == names, (head, listed)
    listed = {p.split()[1] for p, _, _ in _command_tree() if len(p.split()) == 2}
    assert listed == {n for h in heads for n in sections[h].split() if n in listed}


@pytest.mark.parametrize("argv", [["sweep", "linear"], ["faults", "linear"],
                                  ["autonomy", "linear", "--cut", "3"]])
def test_the_scenario_running_commands_share_jobs_seeds_set_figures_out(argv, capsys):
    text = _help(argv[:1], capsys)
    for opt in ("--seeds", "--set", "--figures", "--no-figures", "--out"):
        assert opt in text, (argv[0], opt)
    if argv[0] != "autonomy":  # its study runs in this process
        assert "--jobs" in text
