"""Compile every variant of the compiled kernels once, so that numba's on-disk caches hold
them and a user's first run loads them instead of compiling (several seconds per variant).

``make venv`` calls it (``neuroedge warmup``) after installing the package. A variant is a
set of argument types of one compiled function: the runs below reach each one that the
built-in scenarios and their documented options reach (every built-in scenario, the edge
shield, the event integrator, both basis inputs), each for a few steps.
"""

from __future__ import annotations

import time
import warnings

#: (scenario, overrides) of each warm-up run, besides every built-in scenario as it is
VARIANTS = (
    ("rendezvous-static-autonomy", {"shield.enabled": True}),
    ("rendezvous-moving-autonomy", {"shield.enabled": True}),
    ("linear", {"network.basis_input": "state", "network.integrator": "event"}),
    ("rendezvous", {"network.basis_input": "state", "network.integrator": "event"}),
    ("linear", {"network.basis_input": "rate"}),
    ("linear", {"network.basis_input": "state"}),
)
#: control steps of each warm-up run
STEPS = 20


def warm_up(progress=None) -> list[tuple[str, dict, float]]:
    """Run every built-in scenario and each of :data:`VARIANTS` for :data:`STEPS` steps.

    Parameters
    ----------
    progress : callable, optional
        ``progress(name, overrides, seconds)`` after each run.

    Returns
    -------
    list of (str, dict, float)
        Each run's scenario, overrides and wall time (s).
    """
    from neuroedge.config.scenario import builtin_names, load_scenario
    from neuroedge.sim.runner import run

    done = []
    for name, overrides in [*((n, {}) for n in builtin_names()), *VARIANTS]:
        dt = load_scenario(name, overrides).dt
        t0 = time.perf_counter()
        with warnings.catch_warnings():  # a key without effect in so short a run is no news
            warnings.simplefilter("ignore")
            run(name, overrides={**overrides, "simulation.duration": STEPS * dt})
        done.append((name, overrides, time.perf_counter() - t0))
        if progress is not None:
            progress(*done[-1])
    return done
