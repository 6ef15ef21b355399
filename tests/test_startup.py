"""Start-up: ``import neuroedge`` and ``neuroedge --help`` import none of the heavy libraries
(numba, SciPy, xarray, matplotlib, pandas); the public names still resolve on first use."""

import json
import subprocess
import sys

import pytest

HEAVY = ("numba", "scipy", "xarray", "matplotlib", "pandas", "h5py", "osqp")


def _loaded(code: str) -> dict:
    """Run ``code`` in a fresh interpreter; which of :data:`HEAVY` it left in sys.modules, and
    what it printed before."""
    probe = (f"{code}\nimport json, sys\n"
             f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout
    *before, last = out.strip().splitlines()
    return {"heavy": json.loads(last), "out": "\n".join(before)}


def test_import_neuroedge_imports_no_heavy_library():
    assert _loaded("import neuroedge")["heavy"] == []


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["--version"]])
def test_help_imports_no_heavy_library(argv):
    got = _loaded("from neuroedge.cli.main import main\n"
                  f"rc = main({argv!r})\nassert rc == 0, rc")
    assert got["heavy"] == [], got
    assert ("Usage" in got["out"]) if "--version" not in argv else "neuroedge" in got["out"]


def test_public_names_resolve_on_first_use():
    """Each name of ``neuroedge.__all__`` is the object its module defines, and a submodule is
    reachable as an attribute (``ne.sim.assembly``) without importing it first."""
    code = ("import importlib, neuroedge as ne\n"
            "bad = [n for n in ne.__all__ if getattr(ne, n) is not getattr(\n"
            "    importlib.import_module(ne._PUBLIC[n]), n)]\n"
            "assert not bad, bad\n"
            "assert ne.sim.assembly.build_plant\n"
            "assert set(ne.__all__) <= set(dir(ne))")
    subprocess.run([sys.executable, "-c", code], check=True)
    import neuroedge as ne

    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        ne.nothing  # noqa: B018
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        ne.sim.nothing  # noqa: B018


def test_run_still_imports_the_engine():
    """The laziness is of the import, not of the work: a name used imports its module."""
    assert "numba" in _loaded("import neuroedge\nneuroedge.run")["heavy"]


def test_warm_up_runs_every_builtin_scenario_and_variant_for_a_few_steps(monkeypatch):
    """`neuroedge warmup` (make venv) runs every built-in scenario and each listed option
    (valid scenarios, all of them) for STEPS steps; its kernels are then in numba's cache."""
    import neuroedge.sim.runner as runner
    from neuroedge.config.scenario import builtin_names, load_scenario
    from neuroedge.studies import warmup

    calls = []
    monkeypatch.setattr(runner, "run", lambda name, overrides: calls.append((name, overrides)))
    done = warmup.warm_up()
    assert len(done) == len(calls) == len(builtin_names()) + len(warmup.VARIANTS)
    assert {n for n, _ in calls} == set(builtin_names())
    for name, ov in calls:
        dt = load_scenario(name, ov).dt
        assert ov["simulation.duration"] == warmup.STEPS * dt
    shield = [ov for n, ov in calls if ov.get("shield.enabled")]
    event = [ov for n, ov in calls if ov.get("network.integrator") == "event"]
    assert shield and event


def test_a_run_without_figures_imports_neither_xarray_nor_matplotlib_nor_osqp(tmp_path):
    """`neuroedge run` of an obstacle scenario, --no-figures: result.nc is written through
    h5netcdf, the one-sphere CBF is the closed form; xarray, pandas, matplotlib and OSQP stay
    out of the process."""
    out = tmp_path / "o"
    got = _loaded("from neuroedge.cli.main import main\n"
                  "rc = main(['run', 'rendezvous-static', '--set', 'simulation.duration=0.5', "
                  f"'--no-figures', '--out', {str(out)!r}])\nassert rc == 0, rc\n"
                  "import sys; print(sorted(m for m in ('xarray', 'matplotlib', 'pandas', "
                  "'osqp') if m in sys.modules))")
    assert got["out"].splitlines()[-1] == "[]", got
    assert (out / "result.nc").is_file() and (out / "summary.json").is_file()
