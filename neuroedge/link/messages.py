"""Link counters and the message log; the wire format itself is :mod:`neuroedge.link.wire`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from neuroedge.link.wire import (  # noqa: F401 - re-exported
    DOWN_KINDS,
    HEADER_BYTES,
    OVERHEAD_BYTES,
    TAG_BYTES,
    UP_KINDS,
    Kind,
    Message,
    message_bytes,
)


@dataclass
class LinkStats:
    """Counters of one link. ``messages_*`` count messages sent, lost ones included.

    Parameters
    ----------
    messages_up, messages_down : int
        Datagrams sent edge -> cloud and cloud -> edge.
    bytes_up, bytes_down : int
        Their bytes.
    lost_up, lost_down : int
        How many of them the fault model lost.
    duplicated_up, duplicated_down, reordered_up, reordered_down : int
        How many of them it delivered twice, or held back (neither is traffic).
    """

    messages_up: int = 0
    messages_down: int = 0
    bytes_up: int = 0
    bytes_down: int = 0
    lost_up: int = 0
    lost_down: int = 0
    duplicated_up: int = 0
    duplicated_down: int = 0
    reordered_up: int = 0
    reordered_down: int = 0

    def as_dict(self) -> dict:
        """The counters as a dict.

        Returns
        -------
        dict
        """
        return dict(self.__dict__)


class MessageLog:
    """Every message that crossed (or was lost on) the link, as columns.

    ``step`` is the control step at which it was sent (negative before the manoeuvre).
    """

    DTYPE = np.dtype(
        [("kind", "u1"), ("seq", "u4"), ("step", "i4"), ("t", "f8"), ("nbytes", "u4"),
         ("lost", "?")]
    )
    _BLOCK = 4096

    def __init__(self):
        self._chunks: list[np.ndarray] = []
        self._cur: list[tuple] = []  # the newest messages, packed into a chunk every _BLOCK

    def append(self, kind, seq, step, t, nbytes, lost) -> None:
        """Record one message.

        Parameters
        ----------
        kind, seq, step, t, nbytes, lost
            The message's kind, sequence number, send step, send time, size and fate.
        """
        cur = self._cur
        cur.append((kind, seq, step, t, nbytes, lost))
        if len(cur) == self._BLOCK:
            self._chunks.append(np.array(cur, dtype=self.DTYPE))
            self._cur = []

    def extend(self, rows: np.ndarray) -> None:
        """Record many messages at once, after those already recorded.

        Parameters
        ----------
        rows : ndarray
            A structured array with the fields of :attr:`DTYPE`, in the order sent.
        """
        if self._cur:
            self._chunks.append(np.array(self._cur, dtype=self.DTYPE))
            self._cur = []
        self._chunks.append(np.asarray(rows, dtype=self.DTYPE))

    def table(self) -> np.ndarray:
        """All messages, in the order sent.

        Returns
        -------
        ndarray
            A structured array with the fields of :attr:`DTYPE`.
        """
        return np.concatenate(self._chunks + [np.array(self._cur, dtype=self.DTYPE)])
