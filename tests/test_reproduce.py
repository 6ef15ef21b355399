"""``neuroedge reproduce --quick`` end to end: the claims table and the report it writes."""

import json
from html.parser import HTMLParser
from pathlib import Path

import pytest

import neuroedge as ne
from neuroedge.cli.main import main

CLAIMS = [
    "workbench N = 30: spikes", "workbench N = 30: spikes as % of N x steps",
    "workbench N = 30: energy (pJ, 23.6 pJ/spike)",
    "workbench K_c (Table 1)",
    "Fig. 3: deviation from the cloud's states 5 x larger at N = 5 than at N = 30 (x1 and x2)",
    "Fig. 4: fluctuation domain at N = 5 is 10.5 x that at N = 15",
    "Fig. 4: fluctuation domain at N = 5 is ~3 x that at N = 30",
    "Fig. 6: N = 10 weights converge in about 0.5 s",
    "Fig. 6: N = 10 weights updated again near t = 1.8 s (a threshold crossing)",
    "Fig. 5b: normalized tracking error falls 96 % from N = 5 to 30",
    "Fig. 5b: error plateaus beyond N = 30 (region 1 / region 2 boundary)",
    "Fig. 5c: energy falls from N = 50 to 30",
    "rendezvous-moving: 126 spikes during the interaction",
    "rendezvous-moving: 17 more interaction spikes than the static obstacle",
    "rendezvous-moving: +401.2 pJ over the static obstacle's interaction",
    "rendezvous-moving: the manoeuvre lasts 13.5 s longer than the static one",
    "rendezvous-static: u1 falls from 0.022 to about 0.005 in the interaction window (Fig. 14)",
    "rendezvous-static: u2 falls from 0.014 to about 0.004 in the interaction window (Fig. 14)",
    "rendezvous-static: per-step energy peaks slightly above 200 pJ in the window (Fig. 15b)",
    "rendezvous-moving: per-step energy rises to 170 pJ at t = 19 s (Fig. 19b)",
    "rendezvous-static: cumulative energy 8.1e4 pJ by t = 200 s (Fig. 15c)",
    "rendezvous: spikes", "rendezvous-static: spikes", "rendezvous-moving: spikes",
    "rendezvous: spikes as % of 1.8 M potential",
    "rendezvous-static: spikes as % of 1.8 M potential",
    "rendezvous-moving: spikes as % of 1.8 M potential",
    "rendezvous: energy (pJ)", "rendezvous-moving: energy (pJ)",
    "rendezvous-static: energy increase over the obstacle-free run (%)",
    "rendezvous-moving: energy increase over the obstacle-free run (%)",
    "rendezvous: error converges (around 2 s)",
    "rendezvous-static: interaction window (s)", "rendezvous-moving: interaction window (s)",
    "11.1e4 pJ is 0.3 % of conventional computing",
]


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.rows, self.stack, self.tables = [], 0, [], 0

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.imgs.append(dict(attrs)["src"])
        if tag == "table":
            self.claims_table = dict(attrs).get("class") == "claims"
        if tag == "tr" and getattr(self, "claims_table", False):  # the claims tables
            self.rows += 1
        if tag not in ("img", "meta", "br"):
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"unbalanced </{tag}>"
        self.stack.pop()


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    return out


@pytest.mark.xdist_group("reproduce")  # one worker runs the report once
def test_claims_json_has_every_claim_with_a_number(report):
    claims = json.loads((report / "claims.json").read_text())
    names = [c["claim"] for c in claims]
    for want in CLAIMS:
        assert want in names, want
    assert len(claims) >= 30
    for c in claims:
        assert set(c) >= {"claim", "seed_value", "measured_value", "tolerance", "verdict",
                          "cause", "normalized_control_error",
                          "normalized_control_error_applied"}
        assert c["verdict"] in ("reproduced", "differs", "not reproducible as stated")
        assert c["cause"] and c["tolerance"]
        # every verdict is backed by a number the report shows
        assert c["measured_value"] is not None
    # the seed's printed numbers, not ours: Fig. 15c says 8.1e4 pJ
    static = next(c for c in claims if c["claim"] == "rendezvous-static: energy (pJ)")
    assert static["seed_value"] == 8.1e4 and "contradicts" in static["cause"]


@pytest.mark.xdist_group("reproduce")  # one worker runs the report once
def test_report_html_is_well_formed_and_every_image_exists(report):
    page = _Page()
    page.feed((report / "report.html").read_text())
    assert not page.stack  # every element closed
    claims = json.loads((report / "claims.json").read_text())
    assert page.rows >= len(claims) + 1  # a header per figure's table and one row per claim
    assert len(page.imgs) >= 10
    for src in page.imgs:
        assert (report / src).is_file(), src
    md = (report / "report.md").read_text()
    for c in claims:
        assert c["claim"] in md
    # both errors, end of step and causal, once per run in the header of each figure's section
    # that has a claim of that run, and every claim in the table of its figure's section
    from neuroedge.report.report import GROUPS, fmt, group_of

    html_text = (report / "report.html").read_text()
    for head in ("norm. error (end of step)", "norm. error (causal: the u the plant held)"):
        assert head in md and head in html_text
    sections = {part.splitlines()[0]: part for part in md.split("\n## ")[1:]}
    for c in claims:
        sec = sections[GROUPS[group_of(c["claim"])]]
        rows = [ln for ln in sec.splitlines() if ln.startswith("| ")]
        assert any(ln.startswith(f"| {c['claim']} |") for ln in rows), c["claim"]
        head = "\n".join(ln for ln in sec.splitlines() if ln.startswith("- "))
        assert f"(end of step) {fmt(c['normalized_control_error'])}" in head, c["claim"]
        assert f"plant held) {fmt(c['normalized_control_error_applied'])}" in head
    for link in [ln.split("](")[1].rstrip(")") for ln in md.splitlines() if "](" in ln]:
        assert (report / link).is_file(), link


CHROMIUM = "/usr/bin/chromium"
#: appended to a copy of a page: on load, the images that did not load, on the body
_IMG_PROBE = ('<script>window.addEventListener("load", () => {const bad = [...document.images]'
              '.filter(i => !i.complete || i.naturalWidth === 0).map(i => i.getAttribute("src"));'
              'document.body.setAttribute("data-bad", JSON.stringify(bad));'
              'document.body.setAttribute("data-n", String(document.images.length));});'
              "</script></body>")


def _chromium(tmp: Path, *args) -> str:
    import subprocess

    res = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--no-first-run", f"--user-data-dir={tmp / 'chromium-profile'}",
         "--virtual-time-budget=10000", *args],
        capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout


@pytest.mark.xdist_group("reproduce")  # one worker runs the report once
@pytest.mark.skipif(not Path(CHROMIUM).is_file(), reason="no chromium")
def test_both_pages_render_in_chromium_and_every_image_loads(report, tmp_path):
    """The science and the engineering page, each linking the other, rendered by a browser:
    every <img> they reference is a file that decodes and that the browser loaded."""
    import re

    from PIL import Image

    for name, other in (("report.html", "engineering.html"), ("engineering.html", "report.html")):
        text = (report / name).read_text()
        assert f'href="{other}"' in text
        page = _Page()
        page.feed(text)
        assert not page.stack
        for src in page.imgs:
            with Image.open(report / src) as im:  # a file, and an image
                im.verify()
            if src.startswith(("workbench/", "rendezvous/seed/")):  # the vector figure beside
                assert (report / src).with_suffix(".svg").is_file(), src
        for svg in re.findall(r'href="([^"]+\.svg)"', text):  # every SVG linked exists
            assert (report / svg).is_file(), svg
        probe = report / f"_probe-{name}"
        probe.write_text(text.replace("</body>", _IMG_PROBE))
        try:
            dom = _chromium(tmp_path, "--dump-dom", probe.as_uri())
        finally:
            probe.unlink()
        body = re.search(r"<body[^>]*>", dom).group(0)
        assert f'data-n="{len(page.imgs)}"' in body, body
        assert 'data-bad="[]"' in body, body
        shot = tmp_path / f"{name}.png"
        _chromium(tmp_path, f"--screenshot={shot}", "--window-size=1500,4000",
                  (report / name).as_uri())
        with Image.open(shot) as im:  # the page drew something: not one flat colour
            lo, hi = im.convert("L").getextrema()
            assert hi - lo > 100, name


@pytest.mark.xdist_group("reproduce")  # one worker runs the report once
def test_the_front_page_says_when_and_from_which_code(report):
    """A front page 58 commits behind the code could not be told from a fresh one."""
    import re

    md = (report / "report.md").read_text()
    assert re.search(r"Written \d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00 by neuroedge "
                     r"\S+( at commit [0-9a-f]+(\+dirty)?)? on \S+ with \d+ CPUs\.", md)
    assert "Written " in (report / "report.html").read_text()


@pytest.mark.xdist_group("reproduce")  # one worker runs the report once
def test_the_video_and_the_sweeps_are_written(report):
    assert (report / "rendezvous-moving" / "seed" / "animation.gif").stat().st_size > 10_000
    for label in ("seed", "always"):
        assert Path(report / "workbench" / f"sweep-{label}" / "sweep.nc").is_file()
    assert Path(report / "figures" / "workbench" / "sweep-seed" / "sweep.nc").is_file()


@pytest.mark.xdist_group("reproduce")  # one worker runs the report once
def test_both_readings_side_by_side_and_every_double_difference_has_a_class(report):
    from neuroedge.studies.reproduce import CLASSES

    claims = json.loads((report / "claims.json").read_text())
    for c in claims:
        assert c["figures_verdict"] in ("reproduced", "differs", "not reproducible as stated")
        if c["verdict"] != "reproduced" and c["figures_verdict"] != "reproduced":
            assert c["cause_class"] in CLASSES.values(), c["claim"]
            assert c["cause_class_reason"]
        else:
            assert c["cause_class"] is None
    by = {c["claim"]: c for c in claims}
    red = by["Fig. 5b: normalized tracking error falls 96 % from N = 5 to 30"]
    # a claim about N: the median over at least 5 seeds, with its range, under both readings
    for sp in (red["spread"], red["figures_spread"]):
        assert sp["n_seeds"] >= 5 and sp["min"] <= sp["median"] <= sp["max"]
    # the figures reading streams u every step: the report says what that means
    md = (report / "report.md").read_text()
    assert "communication" in md.split("\n\n")[1]
    assert "4,382 / 3,434 - 1 = 27.6 %" in md and "1.03e5 pJ" in md
    assert by["workbench N = 30: spikes"]["figures_link_duty_cycle"] == 1.0


def test_the_free_twin_is_run_once_and_gives_the_same_summary():
    """The obstacle runs take their obstacle-free twin's summary from the rendezvous run of
    the same plan: it is the same run (checked), and passing it in changes no number."""
    from neuroedge.config.scenario import load_scenario
    from neuroedge.sim.runner import free_scenario
    from neuroedge.studies.reproduce import _same_run

    ov = {"simulation.duration": 3.0, "link.check": "seed"}
    static = load_scenario("rendezvous-static").with_overrides(ov)
    free = load_scenario("rendezvous").with_overrides(ov)
    assert _same_run(free_scenario(static), free)
    assert not _same_run(free_scenario(static), free.with_overrides({"network.eta": 0.0}))
    computed = ne.run(static).summary
    passed = ne.run(static, free_summary=ne.run(free).summary).summary
    for key in ("energy_pJ_free", "spikes_free", "energy_increase_vs_free", "energy_pJ"):
        assert passed[key] == computed[key], key
    # what is passed in is used (not run again)
    assert ne.run(static, free_summary={"energy_pJ": 1.0, "spikes": 1}).summary[
        "energy_pJ_free"] == 1.0


def test_an_obstacle_scenario_computes_its_cloud_reference_once():
    """The eta = 0 run of an obstacle scenario hands its cloud reference (the OSQP closed
    loop) to the seed and teacher-always runs: they use it (not computed again) and their
    summaries are what they are without it."""
    from concurrent.futures import Future

    from neuroedge.studies.reproduce import RENDEZVOUS_PLANS, RendezvousRuns

    timing = {"wall_s", "wall_s_total", "qp_mean_solve_time_s", "shield_wall_s"}
    ov = {"simulation.duration": 25.0, "link.check": "seed"}  # the filter acts from 22.6 s
    eta0 = ne.run("rendezvous-static", overrides={**ov, **RENDEZVOUS_PLANS["seed-eta0"]},
                  compare_free=False)
    ref = eta0.cloud_reference
    assert ref is not None and sum(ref.policy_logs["active_log"]) > 0
    for label in ("seed", "always"):
        o = {**ov, **RENDEZVOUS_PLANS[label]}
        alone = ne.run("rendezvous-static", overrides=o, compare_free=False)
        shared = ne.run("rendezvous-static", overrides=o, compare_free=False,
                        cloud_reference=ref)
        assert {k: v for k, v in shared.summary.items() if k not in timing} == {
            k: v for k, v in alone.summary.items() if k not in timing}
        assert shared.cloud_reference.digest == ref.digest
    # the reference is used: a different one with the same digest shows through
    fake = type(ref)(ref.digest, ref.x, ref.u, {**ref.policy_logs, "qp_failures": 7})
    assert ne.run("rendezvous-static", overrides=ov, compare_free=False,
                  cloud_reference=fake).summary["qp_failures"] == 7

    class Recorder:  # a pool that runs nothing: it records what each job is given
        def __init__(self):
            self.args, self.futures = {}, {}

        def submit(self, fn, name, label, out, free, ref=None):
            self.args[(name, label)] = ref
            self.futures[(name, label)] = fut = Future()
            return fut

        def finish(self, name, label):
            self.futures[(name, label)].set_result(
                ({"energy_pJ": 1.0, "spikes": 1}, None, f"ref of {name}"))

    pool = Recorder()
    rv = RendezvousRuns(Path("unused"), pool)
    first = set(pool.args)
    rv.submit_obstacle_runs(wait=False)  # nothing is done yet: nothing more is submitted
    assert set(pool.args) == first
    moving, static = "rendezvous-moving", "rendezvous-static"
    for key in [(moving, "seed-eta0"), ("rendezvous", "seed"), ("rendezvous", "always")]:
        pool.finish(*key)
    rv.submit_obstacle_runs(wait=False)  # the moving obstacle's runs are ready
    assert set(pool.args) - first == {(moving, "seed"), (moving, "always")}
    pool.finish(static, "seed-eta0")
    rv.submit_obstacle_runs()
    for n in rv.obstacle_names:
        assert pool.args[(n, "seed-eta0")] is None
        assert pool.args[(n, "seed")] == pool.args[(n, "always")] == f"ref of {n}"


def test_workers_are_forked_unless_a_thread_runs():
    """Forked workers (nothing to import again) when this process is single-threaded;
    fresh interpreters otherwise (forking a threaded process can deadlock). Both compute."""
    import subprocess
    import sys
    import threading

    from neuroedge.studies.reproduce import _executor

    def start_method(pool):
        return pool._mp_context.get_start_method()

    # a fresh, single-threaded process (this one may hold threads of earlier tests' pools)
    code = ("from neuroedge.studies.reproduce import _executor\n"
            "pool = _executor(2)\n"
            "print(pool._mp_context.get_start_method(), pool.submit(sum, [1, 2]).result())\n"
            "pool.shutdown()\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["fork", "3"]
    stop = threading.Event()
    th = threading.Thread(target=stop.wait)
    th.start()
    try:
        pool = _executor(2)
        assert start_method(pool) == "spawn"
        assert pool.submit(sum, [1, 2]).result() == 3
        pool.shutdown()
    finally:
        stop.set()
        th.join()


def test_jobs_must_be_a_count(tmp_path):
    from neuroedge import NeuroedgeError
    from neuroedge.studies.reproduce import reproduce

    with pytest.raises(NeuroedgeError, match="jobs"):
        reproduce(tmp_path / "r", quick=True, jobs=0)
    assert not (tmp_path / "r").exists()
