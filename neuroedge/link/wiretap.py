"""An attacker on the path of a zenoh link: a zenoh router between an edge and its cloud.

The edge connects to the router's endpoint, the router to the cloud's. The router forwards
every sample both ways (the link works as it would without it), keeps a copy of what it saw on
the edge's two key expressions, and publishes whatever it is told to on either: forged,
replayed, mutated or malformed samples, as an outsider who holds docs/protocol.md and the
zenoh API but not the key would. It is the harness of the attack study
(:mod:`neuroedge.studies.attack`) and of the fuzz test.
"""

from __future__ import annotations

import threading
import time
from collections import deque

from neuroedge.link.zenoh_transport import close_session, keys, open_session


class Wiretap:
    """A zenoh router between an edge and its cloud that sees and injects samples.

    Parameters
    ----------
    cloud : str
        The cloud's endpoint (the router connects to it).
    listen : str
        The router's endpoint (the edge connects to it).
    edge_id : int
    keep : int
        Samples kept per direction (the latest).

    Attributes
    ----------
    seen : dict
        ``"up"`` / ``"down"``: deques of the samples the two sides published (bytes).
    heard : dict
        How many samples the two sides published, per direction.
    sent : dict
        How many samples the wiretap injected, per direction.
    """

    def __init__(self, cloud: str, listen: str, edge_id: int = 0, keep: int = 4096):
        import zenoh

        self.session = open_session(listen=listen, connect=cloud, mode="router")
        up, down = keys(edge_id)
        block = zenoh.CongestionControl.BLOCK  # an injection is delivered, not dropped
        self.pubs = {"up": self.session.declare_publisher(up, congestion_control=block),
                     "down": self.session.declare_publisher(down, congestion_control=block)}
        self.seen = {"up": deque(maxlen=keep), "down": deque(maxlen=keep)}
        self.heard = {"up": 0, "down": 0}
        self.sent = {"up": 0, "down": 0}
        self._mine: dict[str, deque] = {"up": deque(), "down": deque()}
        self._lock = threading.Lock()
        t_end = time.monotonic() + 10.0
        while not self.pubs["up"].matching_status.matching and time.monotonic() < t_end:
            time.sleep(0.01)  # the route to the cloud's subscriber, before the edge connects
        self.subs = [self.session.declare_subscriber(up, self._saw("up")),
                     self.session.declare_subscriber(down, self._saw("down"))]

    def _saw(self, direction: str):
        def callback(sample):
            data = sample.payload.to_bytes()
            with self._lock:
                mine = self._mine[direction]
                if mine and mine[0] == data:  # its own injection, delivered to itself
                    mine.popleft()
                    return
                self.seen[direction].append(data)
                self.heard[direction] += 1
        return callback

    def inject(self, direction: str, data: bytes) -> None:
        """Publish ``data`` on the up (to the cloud) or down (to the edge) key expression.

        Parameters
        ----------
        direction : {"up", "down"}
        data : bytes
        """
        with self._lock:
            self._mine[direction].append(bytes(data))
        self.pubs[direction].put(bytes(data))
        self.sent[direction] += 1

    def last(self, direction: str, kind: int | None = None) -> bytes | None:
        """The latest sample seen in ``direction`` (of datagram ``kind`` if given).

        Parameters
        ----------
        direction : {"up", "down"}
        kind : int, optional

        Returns
        -------
        bytes or None
        """
        with self._lock:
            for d in reversed(self.seen[direction]):
                if kind is None or (len(d) > 3 and d[3] == kind):
                    return d
        return None

    def first(self, direction: str, kind: int) -> bytes | None:
        """The first sample of datagram ``kind`` still kept in ``direction``.

        Parameters
        ----------
        direction : {"up", "down"}
        kind : int

        Returns
        -------
        bytes or None
        """
        with self._lock:
            return next((d for d in self.seen[direction] if len(d) > 3 and d[3] == kind), None)

    def settle(self, quiet_s: float = 0.2, timeout_s: float = 5.0) -> None:
        """Wait until its own injections have come back to it (all routed) and nothing has
        been heard for ``quiet_s``, at most ``timeout_s``.

        Parameters
        ----------
        quiet_s, timeout_s : float
        """
        t_end = time.monotonic() + timeout_s
        last = dict(self.heard)
        quiet_since = time.monotonic()
        while time.monotonic() < t_end:
            time.sleep(0.02)
            with self._lock:
                pending = any(self._mine.values())
                now = dict(self.heard)
            if now != last:
                last, quiet_since = now, time.monotonic()
            elif not pending and time.monotonic() - quiet_since >= quiet_s:
                return

    def close(self) -> None:
        """Close the router's session."""
        close_session(self.session)
