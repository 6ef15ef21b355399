"""Test-session settings: the longest tests start first.

``make test`` runs the suite on 2 workers (pytest-xdist, ``--dist loadgroup``); started first,
the few long tests (the whole ``reproduce --quick`` report, the 360 s golden runs) run beside
the many short ones instead of last, alone. The order does not change what a test checks.
"""

#: node-id fragments of the longest tests, longest first (measured with --durations)
LONG_FIRST = (
    "test_reproduce.py::test_claims_json",
    "test_reproduce.py::test_report_html",
    "test_reproduce.py::test_the_video",
    "test_golden.py::test_summary_unchanged[rendezvous-static-autonomy]",
    "test_golden.py::test_summary_unchanged[rendezvous-moving-autonomy]",
    "test_zenoh.py::test_the_cloud_killed",
    "test_zoo.py::test_front_page_section",
    "test_golden.py::test_summary_unchanged[rendezvous-static]",
    "test_golden.py::test_summary_unchanged[rendezvous-moving]",
    "test_check.py::test_seed_check_accumulates",
    "test_shield.py::test_property_random_obstacles",
)


def pytest_collection_modifyitems(session, config, items):
    """Move the tests of :data:`LONG_FIRST` to the front, in that order (stable otherwise)."""

    def rank(item):
        for i, frag in enumerate(LONG_FIRST):
            if frag in item.nodeid:
                return i
        return len(LONG_FIRST)

    items.sort(key=rank)


#: short runs that compile every numba kernel the suite uses, in two halves (two processes)
_WARM = (
    ["linear", "rendezvous", "linear-autonomy", "auto"],
    ["rendezvous-static-autonomy", "rendezvous-moving-autonomy", "event"],
)
_WARM_CODE = """
import sys
import neuroedge as ne
short = {"simulation.duration": 0.05, "teaching.episodes": 1, "teaching.episode_duration": 0.1}
for name in sys.argv[1:]:
    if name == "event":
        ne.run("linear-autonomy", overrides={**short, "network.integrator": "event"})
    else:
        ne.run(name, overrides=short, compare_free=False)
"""


def _kernel_caches_missing() -> bool:
    """Whether a kernel has no numba cache index yet (a fresh clone)."""
    from pathlib import Path

    pkg = Path(__file__).resolve().parents[1] / "neuroedge"
    want = {"snn": ("kernel.run_steps", "event.run_events"), "control": ("cbf._rollout_one",)}
    for sub, names in want.items():
        found = [p.name for p in (pkg / sub / "__pycache__").glob("*.nbi")]
        if not all(any(f.startswith(n) for f in found) for n in names):
            return True
    return False


def pytest_configure(config):
    """With xdist workers (``make test``) on a fresh clone: compile the numba kernels once,
    here, in two processes, before the workers start; they then load the cache instead of
    each compiling the same kernels (twice the CPU, and a compile under way when a test sends
    Ctrl-C to a run)."""
    if hasattr(config, "workerinput") or not config.getoption("numprocesses", None):
        return
    import os

    if os.environ.get("NUMBA_CACHE_DIR") or not _kernel_caches_missing():
        return
    import subprocess
    import sys

    procs = [subprocess.Popen([sys.executable, "-c", _WARM_CODE, *half]) for half in _WARM]
    for p in procs:
        p.wait()
