"""The documentation is generated from the code and checked against it.

* ``docs/cli.md`` and ``docs/summary-keys.md`` are what ``docs/make_api.py`` writes today;
* the CLI reference names every command and option that ``--help`` shows;
* every key of real runs' summaries is documented, and every documented key is produced;
* the curated API page holds every name of ``neuroedge.__all__``;
* the README's and the pages' relative links point at files that exist;
* the built site (where mkdocs is installed: ``make docs``) has no raw Sphinx role left.
"""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import typer

import neuroedge as ne

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
spec = importlib.util.spec_from_file_location("make_api", DOCS / "make_api.py")
make_api = importlib.util.module_from_spec(spec)
spec.loader.exec_module(make_api)


@pytest.mark.parametrize("name", sorted(make_api.COMMITTED))
def test_generated_pages_are_current(name):
    assert (DOCS / name).read_text() == make_api.COMMITTED[name](), (
        f"docs/{name} is out of date: run python docs/make_api.py")


def test_the_cli_reference_has_every_command_and_option():
    from neuroedge.cli.main import app

    page = (DOCS / "cli.md").read_text()
    n = 0
    for path, cmd in make_api._commands(typer.main.get_command(app), "neuroedge"):
        assert f"`{path}`" in page, path
        for p in cmd.params:
            for opt in getattr(p, "opts", []):
                if opt.startswith("-") and not getattr(p, "hidden", False):
                    assert f"`{opt}" in page, (path, opt)
                    n += 1
    assert n > 60


def test_the_cli_reference_matches_help_output():
    out = subprocess.run([sys.executable, "-m", "neuroedge.cli.main", "sweep", "--help"],
                         capture_output=True, text=True, cwd=ROOT)
    if out.returncode != 0 or "Usage" not in out.stdout:  # not runnable as a module
        out = subprocess.run([sys.executable, "-c", "from neuroedge.cli.main import main; "
                              "main(['sweep', '--help'])"], capture_output=True, text=True,
                             cwd=ROOT)
    page = (DOCS / "cli.md").read_text()
    section = page.split("`neuroedge sweep`", 1)[1].split("\n## ", 1)[0]
    for opt in re.findall(r"^\s+(--[a-zA-Z][\w-]*)", out.stdout, flags=re.M):
        if opt != "--help":
            assert f"`{opt}" in section, opt


def _documented() -> dict[str, str]:
    return {k: v for _, keys in make_api.summary_keys() for k, v in keys.items()}


def _real_summaries() -> list[dict]:
    """Summaries of real runs: every built-in scenario at seed 0 (the golden file, which
    tests/test_golden.py keeps equal to today's runs), and short runs with the parts the
    built-in scenarios leave off (the edge shield, silenced neurons)."""
    golden = json.loads((ROOT / "tests" / "data" / "summaries_seed0.json").read_text())
    out = list(golden.values())
    out.append(ne.run("linear-autonomy", overrides={
        "simulation.duration": 4.0, "network.silence": 0.2, "network.silence_at": 3.5}).summary)
    out.append(ne.run("rendezvous-static-autonomy", overrides={
        "shield.enabled": True, "simulation.duration": 25.0, "teaching.episodes": 2}).summary)
    return out


def test_every_summary_key_of_a_real_run_is_documented():
    documented = _documented()
    seen = set()
    for s in _real_summaries():
        seen |= set(s)
    missing = sorted(seen - set(documented))
    assert not missing, f"undocumented summary keys (add them to docs/summary_keys.toml): " \
                        f"{missing}"
    assert {"shield_interventions", "neurons_silenced", "verdict"} <= seen


def test_every_documented_key_is_produced():
    source = "\n".join(p.read_text() for p in (ROOT / "neuroedge").rglob("*.py"))
    suffixed = re.compile(r"^(.*)_(live|rehearsal)$")
    for key, meaning in _documented().items():
        assert meaning.strip(), key
        if f'"{key}"' in source:
            continue
        m = suffixed.match(key)  # written as f"{k}_live" for each of the energy counts
        assert m and f'"{m.group(1)}"' in source and f'f"{{k}}_{m.group(2)}"' in source, key


def test_the_api_page_holds_the_whole_public_api():
    grouped = [n for _, names in make_api.GROUPS for n in names]
    assert sorted(grouped) == sorted(ne.__all__)
    page = make_api.public_page()
    for n in ne.__all__:
        assert f"::: {make_api.canonical(n)}\n" in page, n


LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


@pytest.mark.parametrize("page", [ROOT / "README.md", *sorted(DOCS.glob("*.md"))],
                         ids=lambda p: p.name)
def test_relative_links_point_at_files(page):
    # pages the build writes: the changelog and the examples (docs/hooks.py), the API pages
    generated = {DOCS / "changelog.md", DOCS / "examples.md", DOCS / "api" / "index.md",
                 *(DOCS / "api" / f"{top}.md" for top in make_api.module_groups())}
    for target in LINK.findall(page.read_text()):
        if re.match(r"[a-z]+:", target):  # https:, mailto:
            continue
        path = (page.parent / target).resolve()
        assert path.exists() or path in generated, f"{page.name}: {target}"


def test_the_readme_is_short():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 150


ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj|math):(?:`|<code>)")


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None or
                    importlib.util.find_spec("mkdocstrings") is None,
                    reason="mkdocs is in the docs extra (make docs)")
def test_the_built_site_has_no_raw_role(tmp_path):
    site = tmp_path / "site"
    subprocess.run([sys.executable, str(DOCS / "make_api.py")], check=True, cwd=ROOT)
    res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                          str(site)], capture_output=True, text=True, cwd=ROOT,
                         env={**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"})
    assert res.returncode == 0, res.stderr[-3000:]
    pages = list(site.rglob("*.html"))
    assert len(pages) > 30
    raw = [(p.relative_to(site), m.group()) for p in pages for m in ROLE.finditer(p.read_text())]
    assert not raw, raw[:20]
    assert not (site / "make_api.py").exists()
    links = sum(p.read_text().count("autorefs-internal") for p in pages)
    assert links > 300  # the roles became links


def _first_run_blocks() -> tuple[list[str], str]:
    """The README's first-run commands and its Python snippet, as a newcomer copies them."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## A first run", 1)[1].split("\n## ", 1)[0]
    shell, python = re.findall(r"```\n(.*?)```", section, re.S)[0], re.findall(
        r"```python\n(.*?)```", section, re.S)[0]
    commands = [line.split("#")[0].strip() for line in shell.splitlines() if line.strip()]
    return commands, python


def test_the_readme_first_run_works_as_written(tmp_path, monkeypatch, capsys):
    from neuroedge.cli.main import main

    commands, python = _first_run_blocks()
    assert commands and all(c.startswith("neuroedge ") for c in commands)
    monkeypatch.chdir(tmp_path)
    for c in commands:
        assert main(c.split()[1:]) == 0, c
    assert (tmp_path / "results" / "linear" / "summary.json").is_file()
    exec(compile(python, "README.md", "exec"), {})  # noqa: S102 - the README's own code
    out = capsys.readouterr().out
    assert "degraded" in out  # what the README says the user gets
    assert (tmp_path / "results" / "linear" / "result.nc").is_file()


def test_the_readme_first_run_numbers_are_the_runs():
    s = json.loads((ROOT / "tests" / "data" / "summaries_seed0.json").read_text())["linear"]
    section = (ROOT / "README.md").read_text().split("## A first run", 1)[1].split("\n## ")[0]
    text = " ".join(section.split())
    assert f"normalized control error {s['normalized_control_error']:.3f}" in text
    assert f"{s['spikes']:,} spikes" in text
    assert f"link duty cycle {100 * s['link_duty_cycle']:.1f} %" in text
    assert f"(`{s['verdict']}`" in text
