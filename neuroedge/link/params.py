"""The protocol's settings (the scenario's ``[link]`` keys beyond schedule and faults)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from neuroedge.errors import NeuroedgeError


@dataclass(frozen=True)
class LinkParams:
    """Timers, bounds and identity of the link protocol (docs/protocol.md).

    Parameters
    ----------
    heartbeat_s : float
        A side that has sent nothing for this long sends a heartbeat.
    timeout_s : float
        The edge declares the link lost after receiving nothing valid for this long, then
        re-opens the session (HELLO, retried with backoff) and re-sends what it wants.
    max_age_s : float
        A message older than this on the receiver's clock is rejected as stale.
    retry_s, retry_max_s : float
        First retry of an unacknowledged request, and the cap of its doubling backoff.
    replay_window : int
        Sequence numbers that may arrive out of order (sliding anti-replay window).
    u_max : float or None
        Bound on every component of a received u (None: 1000 x ``network.output_scale``).
    x_max : float
        Bound on every component of a received state.
    edge_id : int
        This edge's id (0..65535), in every header.
    key_file : str or None
        File holding this edge's key (hex). Without it the key is read from the environment
        variable ``NEUROEDGE_LINK_KEY``; in-process runs with neither use a fresh random key.
    hold_s : float
        While taught, a streamed u that does not arrive is replaced by the last one received
        if that is at most this old (0: no hold; the step is then untaught).
    rehearsal_window_s : float or None
        How long before t = 0 the rehearsal download starts (None: three times the time the
        samples take at one per control step, plus one second).
    """

    heartbeat_s: float = 1.0
    timeout_s: float = 3.0
    max_age_s: float = 1.0
    retry_s: float = 0.05
    retry_max_s: float = 1.0
    replay_window: int = 64
    u_max: float | None = None
    x_max: float = 1e12
    edge_id: int = 0
    key_file: str | None = None
    rehearsal_window_s: float | None = None
    hold_s: float = 0.03

    def __post_init__(self):
        for name in ("heartbeat_s", "timeout_s", "max_age_s", "retry_s", "retry_max_s",
                     "x_max"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v > 0):
                raise NeuroedgeError(f"link.{name} must be a number > 0, got {v!r}")
        if isinstance(self.hold_s, bool) or not isinstance(self.hold_s, int | float) or not (
                math.isfinite(self.hold_s) and self.hold_s >= 0):
            raise NeuroedgeError(f"link.hold_s must be a number >= 0, got {self.hold_s!r}")
        for name in ("u_max", "rehearsal_window_s"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)
                                  or not (math.isfinite(v) and v > 0)):
                raise NeuroedgeError(f"link.{name} must be a number > 0, got {v!r}")
        if self.timeout_s <= self.heartbeat_s:
            raise NeuroedgeError(
                f"link.timeout_s ({self.timeout_s:g}) must exceed link.heartbeat_s "
                f"({self.heartbeat_s:g}), else a quiet healthy link is declared lost")
        if self.retry_max_s < self.retry_s:
            raise NeuroedgeError("link.retry_max_s must be >= link.retry_s")
        if not isinstance(self.replay_window, int) or not 1 <= self.replay_window <= 1024:
            raise NeuroedgeError(
                f"link.replay_window must be an integer in [1, 1024], got {self.replay_window!r}")
        if not isinstance(self.edge_id, int) or not 0 <= self.edge_id <= 0xFFFF:
            raise NeuroedgeError(f"link.edge_id must be an integer in [0, 65535], "
                                 f"got {self.edge_id!r}")
        if self.key_file is not None and not isinstance(self.key_file, str):
            raise NeuroedgeError("link.key_file must be a path")

    @classmethod
    def field_names(cls) -> set[str]:
        """The ``[link]`` keys this table reads."""
        return {f.name for f in fields(cls)}

    @classmethod
    def from_table(cls, table: dict) -> LinkParams:
        """The settings found in a ``[link]`` table (other keys ignored).

        Parameters
        ----------
        table : dict
        """
        return cls(**{k: v for k, v in table.items() if k in cls.field_names()})

    def to_dict(self) -> dict:
        """The settings as a dict."""
        return asdict(self)
