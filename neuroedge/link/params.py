"""The protocol's settings (the scenario's ``[link]`` keys beyond schedule and faults)."""

from __future__ import annotations

from neuroedge._checks import Integer, Number, param, spec
from neuroedge.errors import NeuroedgeError


@spec("link")
class LinkParams:
    """Timers, bounds and identity of the link protocol (docs/protocol.md)."""

    heartbeat_s: Number = param(
        1.0, "A side that has sent nothing for this long sends a heartbeat.", gt=0)
    timeout_s: Number = param(
        3.0, "The edge declares the link lost after receiving nothing valid for this long, "
        "then re-opens the session (HELLO, retried with backoff) and re-sends what it wants.",
        gt=0)
    max_age_s: Number = param(
        1.0, "A message older than this on the receiver's clock is rejected as stale.", gt=0)
    retry_s: Number = param(0.05, "First retry of an unacknowledged request.", gt=0)
    retry_max_s: Number = param(0.25, "Cap of the retry's doubling backoff.", gt=0)
    replay_window: Integer = param(
        64, "Sequence numbers that may arrive out of order (sliding anti-replay window).",
        ge=1, le=1024)
    u_max: Number | None = param(
        None, "Bound on every component of a received u (None: 1000 x "
        "``network.output_scale``).", gt=0)
    x_max: Number = param(1e12, "Bound on every component of a received state.", gt=0)
    edge_id: Integer = param(0, "This edge's id, in every header.", ge=0, le=0xFFFF)
    key_file: str | None = param(
        None, "File holding this edge's key (hex). Without it the key is read from the "
        "environment variable ``NEUROEDGE_LINK_KEY``; in-process runs with neither use a fresh "
        "random key.")
    rehearsal_window_s: Number | None = param(
        None, "How long before t = 0 the rehearsal download starts (None: three times the time "
        "the samples take at one per control step, plus one second).", gt=0)
    open_s: Number | None = param(
        None, "How long before t = 0 the session opens when there is no rehearsal download "
        "(None: 0.5 s; 3 s for an edge the cloud configures, network.config = \"auto\", whose "
        "handshake and CONFIG must both arrive before t = 0 through the same faults).", gt=0)
    hold_s: Number = param(
        0.03, "While taught, a streamed u that does not arrive is replaced by the last one "
        "received if that is at most this old (0: no hold; the step is then untaught).", ge=0)

    def __post_init__(self):
        if self.timeout_s <= self.heartbeat_s:
            raise NeuroedgeError(
                f"link.timeout_s ({self.timeout_s:g}) must exceed link.heartbeat_s "
                f"({self.heartbeat_s:g}), else a quiet healthy link is declared lost")
        if self.retry_max_s < self.retry_s:
            raise NeuroedgeError("link.retry_max_s must be >= link.retry_s")

    @classmethod
    def from_table(cls, table: dict) -> LinkParams:
        """The settings found in a ``[link]`` table (other keys ignored).

        Parameters
        ----------
        table : dict

        Returns
        -------
        LinkParams
        """
        return cls(**{k: v for k, v in table.items() if k in cls.field_names()})
