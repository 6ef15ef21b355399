"""The scenario's specs that belong to no leaf package: ``[teaching]``, ``[safety]``.

(The network's spec, :class:`~neuroedge.snn.NetworkParams`, lives with the network; the link's
faults and schedule with the link; the energy model with the energy models.)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from neuroedge.errors import NeuroedgeError

DESIGNS = ("live", "rehearsal", "probe")


@dataclass(frozen=True)
class TeachingParams:
    """The scenario's ``[teaching]`` table.

    Parameters
    ----------
    design : {"live", "rehearsal", "probe"}
    episodes : int
        Rehearsal: number of episodes.
    episode_duration : float
        Rehearsal: length of one episode (s).
    sample_hz : float
        Rehearsal: samples per second sent down the link.
    state_range : list of float
        Rehearsal: initial states drawn uniformly in ``[-range_i, range_i]`` per state.
    pause_after_jump : float
        Rehearsal: learning is off for this long after the start of each episode (s).
    rehearsal_k, rehearsal_eta : float
        Rehearsal: feedback gain and learning rate (None: the network's eta).
    probe_amplitude : float
        Probe: amplitude of the probing input, as a fraction of max |u| of the cloud's
        reference.
    probe_freqs : list of float
        Probe: frequencies (Hz) of the multisine, each component with a random phase.
    """

    design: str = "live"
    episodes: int = 40
    episode_duration: float = 60.0
    sample_hz: float = 1.0
    state_range: tuple[float, ...] | None = None
    pause_after_jump: float = 3.0
    rehearsal_k: float = 0.0
    rehearsal_eta: float | None = None
    probe_amplitude: float = 0.5
    probe_freqs: tuple[float, ...] = (0.05, 0.13, 0.31)

    def __post_init__(self):
        def bad(name, why):
            raise NeuroedgeError(f"teaching.{name} {why}")

        if self.design not in DESIGNS:
            bad("design", f"must be one of {DESIGNS}, got {self.design!r}")
        if not isinstance(self.episodes, int) or self.episodes < 1:
            bad("episodes", f"must be a positive integer, got {self.episodes!r}")
        for name in ("episode_duration", "sample_hz"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                bad(name, f"must be a number > 0, got {v!r}")
        for name in ("pause_after_jump", "rehearsal_k", "probe_amplitude"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                bad(name, f"must be a number >= 0, got {v!r}")
        if self.rehearsal_eta is not None and not (
                isinstance(self.rehearsal_eta, int | float) and self.rehearsal_eta >= 0):
            bad("rehearsal_eta", f"must be a number >= 0, got {self.rehearsal_eta!r}")
        if self.state_range is not None:
            object.__setattr__(self, "state_range", tuple(float(v) for v in self.state_range))
        object.__setattr__(self, "probe_freqs", tuple(float(v) for v in self.probe_freqs))

    @classmethod
    def field_names(cls) -> set[str]:
        return {f.name for f in fields(cls)}

    def to_dict(self) -> dict:
        return asdict(self)


SAFE_MODES = ("zero", "hold")
@dataclass(frozen=True)
class SafetyParams:
    """The scenario's ``[safety]`` table: the edge monitor and the verdict's targets.

    Parameters
    ----------
    safe_mode : {"zero", "hold"}
        What the edge applies after a monitor event when the link is down.
    monitor : bool
        Run the monitor (False: events are never raised; the verdict is still computed).
    monitor_every : int
        Control steps between two reviews of the state by the monitor.
    envelope_factor : float
        ``left-envelope`` when some ``|z_i|`` exceeds this multiple of the taught envelope.
    growth_factor, growth_floor : float
        ``growing`` when ``|z| > growth_factor * min |z|`` since autonomy began and
        ``|z| > growth_floor * |env|``.
    max_deviation_rel : float
        Target of the verdict ``ok``: maximum deviation from the cloud's path (after the cut,
        or over the run) as a fraction of ``|x0|``.
    divergence_factor : float
        ``diverged`` when the deviation exceeds this multiple of ``|x0|``; the run ends there.
    """

    safe_mode: str = "zero"
    monitor: bool = True
    monitor_every: int = 10
    envelope_factor: float = 1.5
    growth_factor: float = 4.0
    growth_floor: float = 0.1
    max_deviation_rel: float = 0.05
    divergence_factor: float = 10.0

    def __post_init__(self):
        if self.safe_mode not in SAFE_MODES:
            raise NeuroedgeError(
                f"safety.safe_mode must be one of {SAFE_MODES}, got {self.safe_mode!r}")
        if not isinstance(self.monitor, bool):
            raise NeuroedgeError(f"safety.monitor must be true or false, got {self.monitor!r}")
        if (not isinstance(self.monitor_every, int) or isinstance(self.monitor_every, bool)
                or self.monitor_every < 1):
            raise NeuroedgeError(
                f"safety.monitor_every must be a positive integer, got {self.monitor_every!r}")
        for name in ("envelope_factor", "growth_factor", "growth_floor", "max_deviation_rel",
                     "divergence_factor"):
            v = getattr(self, name)
            if (not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v)
                    or v <= 0):
                raise NeuroedgeError(f"safety.{name} must be a finite number > 0, got {v!r}")

    @classmethod
    def field_names(cls) -> set[str]:
        return {f.name for f in fields(cls)}

    def to_dict(self) -> dict:
        return asdict(self)
