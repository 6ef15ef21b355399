"""Packaging: what a plain ``pip install neuroedge`` gives, and what the extras add.

python-control, eclipse-zenoh and clarabel are not runtime dependencies: the package imports
and runs without them (each test below blocks them in a fresh interpreter, as if they were
not installed), and the parts that need one name the extra to install in one line.
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OPTIONAL = ("control", "zenoh", "clarabel")

# a fresh interpreter in which the optional packages cannot be imported
BLOCK = "import sys\nfor _m in {mods!r}: sys.modules[_m] = None\n"


def _python(code: str, *blocked: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", BLOCK.format(mods=blocked) + code],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


def test_the_optional_packages_are_extras_not_dependencies():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    deps = " ".join(meta["dependencies"])
    extras = meta["optional-dependencies"]
    for pkg in ("control", "eclipse-zenoh", "clarabel"):
        assert pkg not in deps, pkg
        assert pkg in " ".join(extras["dev"]), pkg  # the tests use each
    assert extras["zenoh"] == [d for d in extras["dev"] if d.startswith("eclipse-zenoh")]
    assert extras["clarabel"] == [d for d in extras["dev"] if d.startswith("clarabel")]


def test_every_module_imports_without_the_optional_packages():
    code = """
import importlib, pkgutil, neuroedge
bad = []
for info in pkgutil.walk_packages(neuroedge.__path__, "neuroedge."):
    if info.name.startswith("neuroedge.peers"):  # Nengo: its own extra
        continue
    try:
        importlib.import_module(info.name)
    except ImportError as exc:
        bad.append(f"{info.name}: {exc}")
print("\\n".join(bad) or "ok")
"""
    res = _python(code, *OPTIONAL)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok", res.stdout


def test_a_run_needs_none_of_them(tmp_path):
    code = f"""
import neuroedge as ne
res = ne.run("linear", overrides={{"simulation.duration": 0.5}})
res.write({str(tmp_path / "run")!r})
print(res.summary["steps"])
"""
    res = _python(code, *OPTIONAL)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[-1] == "50"
    assert (tmp_path / "run" / "summary.json").is_file()


def test_the_zenoh_transport_names_its_extra():
    code = """
from neuroedge.errors import LinkError, NeuroedgeError
from neuroedge.link.zenoh_transport import open_session
try:
    open_session(listen="tcp/127.0.0.1:7447")
except LinkError as exc:
    assert isinstance(exc, NeuroedgeError) and isinstance(exc, ValueError)
    print(exc)
"""
    res = _python(code, "zenoh")
    assert res.returncode == 0, res.stderr
    line = res.stdout.strip()
    assert "\n" not in line and "pip install 'neuroedge[zenoh]'" in line, line


def test_the_clarabel_solver_names_its_extra():
    code = """
from neuroedge.errors import BuildError
import neuroedge as ne
try:
    ne.run("rendezvous-static", overrides={"controller.solver": "clarabel",
                                           "simulation.duration": 0.1})
except BuildError as exc:
    print(exc)
"""
    res = _python(code, "clarabel")
    assert res.returncode == 0, res.stderr
    line = res.stdout.strip()
    assert "\n" not in line and "pip install 'neuroedge[clarabel]'" in line, line


def test_run_over_zenoh_without_it_is_one_line(tmp_path):
    code = f"""
from neuroedge.cli.main import main
print("rc", main(["run", "linear-autonomy", "--transport", "zenoh", "--no-figures",
                  "--out", {str(tmp_path / "z")!r}]))
"""
    res = _python(code, "zenoh")
    assert res.returncode == 0 and res.stdout.split()[-1] == "2", res.stdout + res.stderr
    err = res.stderr.strip()
    assert err == ("neuroedge: error: the zenoh transport needs the zenoh extra "
                   "(eclipse-zenoh): pip install 'neuroedge[zenoh]'"), err
