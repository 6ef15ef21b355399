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
