"""Two readings of the seed, as scenario overlays applied in one place.

The seed's text and its figures disagree (docs/readings.md). A *reading* fixes every choice
the seed leaves open on an axis of :data:`AXES`; it is applied to a scenario as dotted
overrides (:func:`reading_overrides`), under the caller's own overrides (``--set`` wins).

``text`` is the seed as written, with sound numerics: the scenario files as they are (the
communication-saving schedule, the causal plant read, the greedy spike rule, the decoder's
"covariance" read as its variance). ``figures`` is the reading that reproduces the most of the
seed's workbench claims, found by the reading search (``neuroedge readings``): the capped
spike rule, the threshold gating learning only (the cloud's u streamed at every step: no
communication is saved, against the seed's claim), the plant holding the end-of-step
``u_hat`` (the naive simulation order: not causal) and the decoder's "covariance" read as its
standard deviation.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from neuroedge.errors import NeuroedgeError

Overlay = Mapping[str, Any] | Callable[[Any], Mapping[str, Any]]


def _std(scn) -> dict:
    """The seed's "covariance" of the decoder read as the std of each entry: var = value^2."""
    return {"network.decoder_var": float(scn.network.decoder_var) ** 2}


def _k_tenth(scn) -> dict:
    return {"network.k": float(scn.network.k) / 10.0}


#: axis -> value -> overlay (dotted overrides, or a function of the scenario returning them);
#: the first value of each axis is the scenario as written
AXES: dict[str, dict[str, Overlay]] = {
    "substeps": {"scenario": {}, "seed-literal": {"network.scheme": "seed-literal"}},
    "spike_increment": {"scenario": {}, "1": {"network.spike_increment": 1.0}},
    "spike_rule": {"scenario": {}, "capped": {"network.spike_rule": "capped"},
                   "one": {"network.spike_rule": "one"}},
    "decoder": {"variance": {}, "std": _std},
    "k": {"printed": {}, "tenth": _k_tenth},
    "schedule": {"scenario": {}, "gated": {"link.schedule": "gated"},
                 "always": {"link.schedule": "always"}},
    "plant_reads": {"start": {}, "end": {"network.plant_reads": "end"}},
}
#: what each axis means, for the report and the docs
AXIS_DOCS = {
    "substeps": "the network's step: 1 ms sub-steps (scenario) or the seed's literal scheme "
                "(one Euler step per 10 ms, every neuron above threshold fires)",
    "spike_increment": "what a spike adds to r: dt (scenario) or 1 (delta spikes)",
    "spike_rule": "greedy (scenario), capped (greedy, each neuron at most once per sub-step) "
                  "or one (one spike per sub-step)",
    "decoder": "the seed's decoder \"covariance\" read as the variance (scenario) or the "
               "standard deviation of each entry",
    "k": "the feedback gain as printed or a tenth of it",
    "schedule": "seed (scenario: no u between checks), gated (u and feedback every step, the "
                "check gates learning only) or always (teacher every step, learning always)",
    "plant_reads": "the plant holds u_hat from the start of the step (causal) or from its end "
                   "(naive simulation order, not causal)",
}
#: the two named readings (axis -> value; axes left out keep the scenario's value)
READINGS: dict[str, dict[str, str]] = {
    "text": {},
    "figures": {"spike_rule": "capped", "schedule": "gated", "plant_reads": "end",
                "decoder": "std"},
}


def check_reading(reading) -> dict[str, str]:
    """A reading's axis values: a name of :data:`READINGS` or a dict axis -> value.

    Parameters
    ----------
    reading : str or dict

    Returns
    -------
    dict

    Raises
    ------
    NeuroedgeError
        An unknown reading, axis or value.
    """
    if isinstance(reading, str):
        if reading not in READINGS:
            raise NeuroedgeError(f"reading must be one of {tuple(READINGS)}, got {reading!r}")
        return dict(READINGS[reading])
    if not isinstance(reading, Mapping):
        raise NeuroedgeError(f"reading must be a name {tuple(READINGS)} or a dict of axis -> "
                             f"value, got {type(reading).__name__}")
    for axis, value in reading.items():
        if axis not in AXES:
            raise NeuroedgeError(f"unknown reading axis {axis!r}; axes: {', '.join(AXES)}")
        if value not in AXES[axis]:
            raise NeuroedgeError(f"reading axis {axis!r} has no value {value!r}; values: "
                                 f"{', '.join(AXES[axis])}")
    return dict(reading)


def reading_overrides(reading, scenario) -> dict:
    """The dotted overrides that put ``scenario`` under ``reading``.

    Parameters
    ----------
    reading : str or dict
        ``"text"``, ``"figures"`` or a dict axis -> value (:data:`AXES`).
    scenario : Scenario
        The scenario before the overlay (some overlays depend on its values).

    Returns
    -------
    dict
        Dotted keys (empty for ``text``).
    """
    out: dict[str, Any] = {}
    for axis, value in check_reading(reading).items():
        ov = AXES[axis][value]
        out.update(ov(scenario) if callable(ov) else ov)
    return out


def label(reading) -> str:
    """A reading as one short text (``spike_rule=capped, schedule=gated``; ``text``).

    Parameters
    ----------
    reading : str or dict

    Returns
    -------
    str
    """
    if isinstance(reading, str):
        return reading
    parts = [f"{a}={v}" for a, v in reading.items() if v != next(iter(AXES[a]))]
    return ", ".join(parts) or "as written"
