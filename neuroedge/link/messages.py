"""Messages between cloud and edge: sequence numbers, timestamps, a fixed binary layout.

Layout (little-endian): kind u8 | seq u32 | step u32 | t f64 | n u16 | payload n x f64.
``HEADER_BYTES + 8 n`` bytes on the wire; a transport may add an authentication tag.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

import numpy as np


class Kind(IntEnum):
    REQUEST = 1  # edge -> cloud: "send me u for this step" (a threshold check)
    STATE = 2  # edge -> cloud: the plant's measured state (cloud computes u from it)
    SUBSCRIBE = 3  # edge -> cloud: start streaming u every step (teaching on)
    UNSUBSCRIBE = 4  # edge -> cloud: stop streaming (teaching off)
    CONTROL = 5  # cloud -> edge: u for a step
    REHEARSAL = 6  # cloud -> edge: one (state, u) sample of a rehearsal episode
    CONFIG = 7  # cloud -> edge: the network's configuration chosen by the cloud (set-up)
    READOUT = 8  # edge -> cloud: the learned readout and state, for the readiness check
    READY = 9  # cloud -> edge: the readiness check's answer


UP_KINDS = (Kind.REQUEST, Kind.STATE, Kind.SUBSCRIBE, Kind.UNSUBSCRIBE, Kind.READOUT)
_HEADER = struct.Struct("<BIIdH")
HEADER_BYTES = _HEADER.size


@dataclass(frozen=True)
class Message:
    """One message on the link."""

    kind: Kind
    seq: int
    step: int
    t: float
    payload: tuple[float, ...] = ()

    def encode(self) -> bytes:
        n = len(self.payload)
        return _HEADER.pack(int(self.kind), self.seq, self.step, self.t, n) + struct.pack(
            f"<{n}d", *self.payload
        )

    @classmethod
    def decode(cls, data: bytes) -> Message:
        kind, seq, step, t, n = _HEADER.unpack_from(data)
        payload = struct.unpack_from(f"<{n}d", data, HEADER_BYTES)
        return cls(Kind(kind), seq, step, t, tuple(payload))

    @property
    def nbytes(self) -> int:
        return HEADER_BYTES + 8 * len(self.payload)


def message_bytes(payload_len: int) -> int:
    """Size on the wire of a message with ``payload_len`` floats."""
    return HEADER_BYTES + 8 * payload_len


@dataclass
class LinkStats:
    """Counters of one link. ``messages_*`` count messages sent, lost ones included."""

    messages_up: int = 0
    messages_down: int = 0
    bytes_up: int = 0
    bytes_down: int = 0
    lost_up: int = 0
    lost_down: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


class MessageLog:
    """Every message that crossed (or was lost on) the link, as columns.

    Batches are appended as arrays, so a stream of thousands of messages costs no Python
    object per message.
    """

    def __init__(self):
        self._chunks: list[np.ndarray] = []

    DTYPE = np.dtype(
        [("kind", "u1"), ("seq", "u4"), ("step", "u4"), ("t", "f8"), ("nbytes", "u4"),
         ("lost", "?")]
    )

    def append(self, kind, seq, step, t, nbytes, lost) -> None:
        seq = np.atleast_1d(seq)
        rec = np.empty(seq.size, dtype=self.DTYPE)
        rec["kind"], rec["seq"], rec["step"] = kind, seq, step
        rec["t"], rec["nbytes"], rec["lost"] = t, nbytes, lost
        self._chunks.append(rec)

    def table(self) -> np.ndarray:
        if not self._chunks:
            return np.empty(0, dtype=self.DTYPE)
        return np.concatenate(self._chunks)
