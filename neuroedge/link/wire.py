"""The wire format and its security checks (docs/protocol.md is the specification).

One datagram, little-endian, version 2 (version 1 had the same layout; its ``ack`` was the
highest seq seen, not the request acknowledged)::

    magic "NE" | version u8 | kind u8 | edge u16 | session u32 | seq u32 | ack u32 |
    step i32 | t f64 | n u16 | payload n x f64 | tag 16 bytes

``tag`` is the first 16 bytes of HMAC-SHA256(key, everything before it). A receiver checks, in
this order, and counts the first failure by reason: what it can read without the key, the
length, magic, version, kind, direction, edge id and exact payload length (``malformed``: a
datagram that cannot be valid costs no MAC), the tag (``bad_mac``), session and sequence
number against a sliding replay window (``replay``; an authentic datagram of another
session is dropped and counted apart, not as a rejection), the message time against its own
clock (``stale``), the payload's finiteness and declared bounds (``out_of_bounds``). A
rejected datagram changes nothing but the counter.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import os
import re
import struct
import sys
from dataclasses import dataclass
from enum import IntEnum
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

import numpy as np

from neuroedge.errors import NeuroedgeError

MAGIC = b"NE"
VERSION = 2
_HEADER = struct.Struct("<2sBBHIIIidH")
HEADER_BYTES = _HEADER.size  # 32
TAG_BYTES = 16
OVERHEAD_BYTES = HEADER_BYTES + TAG_BYTES
MAX_PAYLOAD = 0xFFFF  # floats (n is a u16)
MAX_RANGES = 128  # ranges in one rehearsal request
REASONS = ("malformed", "bad_mac", "replay", "stale", "out_of_bounds")
KEY_ENV = "NEUROEDGE_LINK_KEY"


class Kind(IntEnum):
    """Message kinds. Kinds below 16 go up (edge -> cloud), the others down."""

    HELLO = 1  # edge -> cloud: open (or re-open) a session
    SUBSCRIBE = 2  # stream u every step (teaching on); acked
    UNSUBSCRIBE = 3  # stop the stream (teaching off); acked
    REQUEST = 4  # a threshold check: "send me u for this step"; answered by CONTROL
    STATE = 5  # the plant's measured state; answered by CONTROL (measured mode)
    REHEARSAL_REQUEST = 6  # send these rehearsal samples: (first, count) ranges
    HEARTBEAT_UP = 7
    READOUT = 8  # the learned readout and state, for the cloud's readiness check
    WELCOME = 16  # cloud -> edge: session opened; ack = the HELLO's seq
    ACK = 17  # ack = the seq of the request acknowledged
    CONTROL = 18  # u for a step (the header's step)
    REHEARSAL = 19  # one sample: episode, index, state, u
    HEARTBEAT_DOWN = 20
    CONFIG = 21  # the network's configuration chosen by the cloud (set-up)
    READY = 22  # the readiness check's answer


BLOB_KINDS = (Kind.READOUT, Kind.CONFIG, Kind.READY)  # any length up to MAX_PAYLOAD


class Frame(IntEnum):
    """The network transport's own datagrams (docs/protocol.md, "The zenoh transport"): the
    same header and tag as a :class:`Kind`, their own sequence numbers and replay window.
    Below 16 up (edge -> cloud), the others down."""

    PROBE = 12  # find the cloud and open a transport epoch (session = the edge's epoch)
    CLOCK = 13  # the edge's clock reached the header's step
    BYE = 14  # the edge is done
    ATTACH = 28  # answer to a PROBE: session = the epoch's nonce, ack = the PROBE's seq
    DONE = 29  # the cloud is done with the header's step: next event, counters


#: DONE's payload: the cloud's next unprompted step, then its counters of rejected input:
#: protocol datagrams by reason and of another session, then transport frames the same way
DONE_FIELDS = ("next", *REASONS, "other_session", *(f"frame_{r}" for r in REASONS),
               "frame_other_session")


UP_KINDS = tuple(k for k in Kind if k < 16)
DOWN_KINDS = tuple(k for k in Kind if k >= 16)
UP_FRAMES = tuple(k for k in Frame if k < 16)
DOWN_FRAMES = tuple(k for k in Frame if k >= 16)
_KIND_OF = {int(k): k for k in Kind}
_FRAME_OF = {int(k): k for k in Frame}
_MAX_BYTES = OVERHEAD_BYTES + 8 * MAX_PAYLOAD
_LITTLE = sys.byteorder == "little"
_INFS = (math.inf, -math.inf)
_ANY, _RANGES = -2, -3  # payload lengths: any (a blob), (first, count) ranges (ints: picklable)
_HELLO, _WELCOME = int(Kind.HELLO), int(Kind.WELCOME)
_CONTROL, _STATE, _REQUEST, _REHEARSAL = Kind.CONTROL, Kind.STATE, Kind.REQUEST, Kind.REHEARSAL
_F8 = np.dtype(np.float64)  # native float64: its arrays are already the wire's bytes


def message_bytes(payload_len: int) -> int:
    """Size on the wire of a message with ``payload_len`` floats.

    Parameters
    ----------
    payload_len : int

    Returns
    -------
    int
        ``48 + 8 * payload_len``.
    """
    return OVERHEAD_BYTES + 8 * int(payload_len)


@dataclass(frozen=True)
class Dims:
    """What the receiver knows about lengths and bounds (both sides derive it from the scenario).

    Parameters
    ----------
    nx, m : int
        Plant states and inputs.
    measured : bool
        The cloud computes u from the measured state (REQUEST carries the state).
    u_max : float
        Bound on every component of a received u.
    x_max : float
        Bound on every component of a received state.
    episodes, samples : int
        Rehearsal table: episodes and samples per episode (0 without rehearsal).
    """

    nx: int
    m: int
    measured: bool = False
    u_max: float = math.inf
    x_max: float = 1e12
    episodes: int = 0
    samples: int = 0

    def payload_len(self, kind: Kind, n: int) -> bool:
        """Whether ``n`` floats is the exact payload length of ``kind``.

        Parameters
        ----------
        kind : Kind
        n : int

        Returns
        -------
        bool
        """
        want = self._lengths.get(kind, 0)  # every other kind carries nothing
        if want >= 0:
            return n == want
        if want == _ANY:
            return True
        if want == _RANGES:
            return n % 2 == 0 and 2 <= n <= 2 * MAX_RANGES and self.episodes > 0
        return False  # -1: never valid

    @cached_property
    def _lengths(self) -> dict:
        """Kind -> its exact payload length (-1: never valid), ``_ANY`` or ``_RANGES``."""
        out = {Kind.REQUEST: self.nx if self.measured else 0, Kind.STATE: self.nx,
               Kind.CONTROL: self.m,
               Kind.REHEARSAL: 2 + self.nx + self.m if self.episodes > 0 else -1,
               Kind.REHEARSAL_REQUEST: _RANGES}
        out.update(dict.fromkeys(BLOB_KINDS, _ANY))
        out[Kind.READY] = 1  # the one blob kind of a fixed length
        return out

    def in_bounds(self, kind: Kind, p: np.ndarray) -> bool:
        """Whether the payload ``p`` of a ``kind`` message is finite and within bounds.

        Parameters
        ----------
        kind : Kind
        p : ndarray
            The payload.

        Returns
        -------
        bool
        """
        if p.size <= 32:  # the common, small payloads, without numpy overhead
            v = p.tolist()
            if kind == _CONTROL:
                return _within(v, self.u_max)
            if kind == _STATE or kind == _REQUEST:
                return _within(v, self.x_max)
            if kind == _REHEARSAL:
                e, i, nx = v[0], v[1], self.nx
                return (_within(v[:2], math.inf) and e == int(e) and 0 <= e < self.episodes
                        and i == int(i) and 0 <= i < self.samples
                        and _within(v[2:2 + nx], self.x_max) and _within(v[2 + nx:], self.u_max))
        if not np.all(np.isfinite(p)):
            return False
        if kind == Kind.CONTROL:
            return bool(np.all(np.abs(p) <= self.u_max))
        if kind in (Kind.STATE, Kind.REQUEST):
            return bool(np.all(np.abs(p) <= self.x_max))
        if kind == Kind.REHEARSAL:
            e, i = p[0], p[1]
            return (e == int(e) and 0 <= e < self.episodes and i == int(i)
                    and 0 <= i < self.samples and bool(np.all(np.abs(p[2:2 + self.nx])
                                                            <= self.x_max))
                    and bool(np.all(np.abs(p[2 + self.nx:]) <= self.u_max)))
        if kind == Kind.REHEARSAL_REQUEST:
            total = self.episodes * self.samples
            first, count = p[0::2], p[1::2]
            return bool(np.all(first == np.floor(first)) and np.all(count == np.floor(count))
                        and np.all(first >= 0) and np.all(count >= 1)
                        and np.all(first + count <= total))
        return True


class FrameDims:
    """Payload lengths and bounds of the transport's frames (:class:`Frame`), with the
    interface of :class:`Dims` (a :class:`Codec` of frames checks them the same way)."""

    def payload_len(self, kind: int, n: int) -> bool:
        """Whether ``n`` floats is a valid payload length of frame ``kind``.

        Parameters
        ----------
        kind : int
        n : int

        Returns
        -------
        bool
        """
        if kind == Frame.DONE:
            return n == len(DONE_FIELDS)
        if kind == Frame.ATTACH:
            return n >= 2  # the edge's epoch, the text's length, the text
        return n == 0

    def in_bounds(self, kind: int, p: np.ndarray) -> bool:
        """Whether the payload ``p`` of frame ``kind`` holds what it must: whole, finite
        numbers (DONE), an epoch and a text length that fit (ATTACH).

        Parameters
        ----------
        kind : int
        p : ndarray

        Returns
        -------
        bool
        """
        if kind == Frame.DONE:
            return all(-2.0 ** 53 <= v <= 2.0 ** 53 and v == int(v) for v in p.tolist())
        if kind == Frame.ATTACH:
            epoch, nb = float(p[0]), float(p[1])
            return (0 <= epoch < 2.0 ** 32 and epoch == int(epoch) and 0 <= nb
                    <= 8 * (p.size - 2) and nb == int(nb))
        return True


def pack_text(text: bytes) -> np.ndarray:
    """Bytes as float64 payload words (a :class:`Frame` ATTACH's text), padded with zeros.

    Parameters
    ----------
    text : bytes

    Returns
    -------
    ndarray
    """
    pad = -len(text) % 8
    return np.frombuffer(bytes(text) + bytes(pad), dtype="<f8")


def unpack_text(words: np.ndarray, nbytes: int) -> bytes:
    """The first ``nbytes`` bytes of the payload words (:func:`pack_text` reversed).

    Parameters
    ----------
    words : ndarray
    nbytes : int

    Returns
    -------
    bytes
    """
    return np.ascontiguousarray(words, dtype="<f8").tobytes()[:int(nbytes)]


def _within(values: list, bound: float) -> bool:
    """Whether every value is finite and within ``[-bound, bound]`` (NaN fails the comparison).

    Parameters
    ----------
    values : list of float
    bound : float

    Returns
    -------
    bool
    """
    for v in values:
        if not -bound <= v <= bound or v in _INFS:
            return False
    return True


class Message(NamedTuple):
    """One decoded, verified message (immutable).

    Attributes
    ----------
    kind : Kind
    edge : int
        The edge's id.
    session : int
        The session id.
    seq : int
        The sender's sequence number.
    ack : int
        The acknowledgement field.
    step : int
        The step the message concerns.
    t : float
        The sender's time (s).
    payload : ndarray
        The payload floats (read-only view of the datagram).
    """

    kind: Kind
    edge: int
    session: int
    seq: int
    ack: int
    step: int
    t: float
    payload: np.ndarray


KEY_BYTES = 32  # the shortest key a file or the environment may hold
_HEX_ONLY = re.compile(r"[0-9A-Fa-f]+")


def _key_text(raw: bytes, where: str) -> bytes:
    """The key that ``raw`` (a file's or the environment's text) holds as hex, else a
    one-line error that says what is accepted and what was found (never the text itself)."""
    try:
        text = raw.decode("ascii").strip()
    except UnicodeDecodeError:
        text = None
    if text == "":
        raise NeuroedgeError(f"{where} is empty")
    need = (f"it must hold the key as hex digits only, at least {KEY_BYTES} bytes "
            f"({2 * KEY_BYTES} digits), as `neuroedge keygen` writes it")
    if text is None or not _HEX_ONLY.fullmatch(text):
        raise NeuroedgeError(f"{where} is not hex: {need}")
    if len(text) % 2:
        raise NeuroedgeError(f"{where} is not hex: its {len(text)} hex digits do not pair into "
                             f"whole bytes; {need}")
    if len(text) < 2 * KEY_BYTES:
        raise NeuroedgeError(f"{where} holds a key of {len(text) // 2} bytes, too short: {need}")
    return bytes.fromhex(text)


def load_key(key_file: str | Path | None = None, env: str | None = KEY_ENV) -> bytes | None:
    """The per-edge key: from ``key_file`` if given, else from the environment variable ``env``.

    Either holds the key as hex digits only (surrounding white space ignored), at least
    :data:`KEY_BYTES` bytes (``neuroedge keygen`` writes such a file). A key file must not be
    readable by other users (mode 0600). Returns None when neither is set; anything else is a
    one-line error that never shows the key.

    Parameters
    ----------
    key_file : str or Path, optional
    env : str, optional
        Name of the environment variable read when no file is given.

    Returns
    -------
    bytes or None
    """
    if key_file is not None:
        p = Path(key_file)
        where = f"link key file {str(p)!r}"
        if p.is_dir():
            raise NeuroedgeError(f"{where} is a directory, not a key file")
        if not p.is_file():
            raise NeuroedgeError(f"{where} does not exist")
        mode = p.stat().st_mode
        if os.name == "posix" and mode & 0o004:
            raise NeuroedgeError(f"{where} is readable by every user (mode {mode & 0o777:o}): "
                                 f"chmod 600 it")
        return _key_text(p.read_bytes(), where)
    if env and os.environ.get(env) is not None:
        return _key_text(os.environ[env].encode("utf-8", "replace"),
                         f"environment variable {env}")
    return None


def write_key(path: str | Path) -> Path:
    """Write a fresh random key of :data:`KEY_BYTES` bytes, as hex, to a new file of mode
    0600 (``neuroedge keygen``); an existing file is an error (a key is never overwritten).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Path
    """
    import secrets

    p = Path(path)
    if p.is_dir():
        raise NeuroedgeError(f"{str(p)!r} is a directory: give the key file's name")
    if not p.parent.is_dir():
        raise NeuroedgeError(f"the folder of {str(p)!r} does not exist")
    try:
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise NeuroedgeError(f"{str(p)!r} exists: a key is never overwritten (remove it "
                             "first)") from None
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(KEY_BYTES) + "\n")
    os.chmod(p, 0o600)  # whatever the umask
    return p


class ReplayWindow:
    """Sliding window over sequence numbers (the IPsec / SDLS anti-replay scheme).

    A number is fresh if it is above the highest seen, or within ``size`` below it and not yet
    seen. :meth:`accept` records it; :meth:`fresh` only tests.

    Parameters
    ----------
    size : int
        Window length (numbers that may arrive out of order).
    """

    def __init__(self, size: int = 64):
        self.size = int(size)
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new session)."""
        self.highest = 0
        self.mask = 0

    def fresh(self, seq: int) -> bool:
        """Whether ``seq`` has not been seen and is not too old.

        Parameters
        ----------
        seq : int

        Returns
        -------
        bool
        """
        if seq == 0:
            return False
        if seq > self.highest:
            return True
        off = self.highest - seq
        return off < self.size and not (self.mask >> off) & 1

    def accept(self, seq: int) -> None:
        """Record ``seq`` as seen (call only after :meth:`fresh` and every other check).

        Parameters
        ----------
        seq : int
        """
        if seq > self.highest:
            shift = seq - self.highest
            self.mask = ((self.mask << shift) | 1) & ((1 << self.size) - 1)
            self.highest = seq
        else:
            self.mask |= 1 << (self.highest - seq)

    def accept_ascending(self, seqs) -> None:
        """:meth:`accept` of each of ``seqs`` in turn, for numbers rising strictly from above
        the highest seen (an in-order stream), in one pass.

        Parameters
        ----------
        seqs : sequence of int
            Strictly increasing, the first above :attr:`highest`.
        """
        if len(seqs) == 0:
            return
        last, k = int(seqs[-1]), len(seqs)
        mask = self.mask << (last - self.highest)  # the bits past the window fall off below
        if last - int(seqs[0]) == k - 1:  # consecutive numbers: the k lowest bits
            mask |= (1 << k) - 1
        else:
            for q in seqs[max(k - self.size, 0):]:
                mask |= 1 << (last - int(q))
        self.mask = mask & ((1 << self.size) - 1)
        self.highest = last


class Codec:
    """Seals outgoing and verifies incoming datagrams of one side of one edge's link.

    Parameters
    ----------
    key : bytes
        The edge's key (shared by the edge and the cloud).
    side : {"edge", "cloud"}
        Which side this codec is on: it sends the kinds of its direction and accepts only the
        other direction's.
    dims : Dims
    edge_id : int
    max_age : float
        A message older than this (receiver's clock minus message time, s) is stale.
    skew : float
        A message from further in the future than this is stale too.
    window : int
        Replay window length.
    frames : bool
        A codec of the network transport's frames (:class:`Frame`, :class:`FrameDims`)
        instead of the protocol's kinds.
    """

    def __init__(self, key: bytes, side: str, dims: Dims, edge_id: int = 0,
                 max_age: float = 1.0, skew: float = 0.0, window: int = 64,
                 frames: bool = False):
        if side not in ("edge", "cloud"):
            raise NeuroedgeError(f"side must be 'edge' or 'cloud', got {side!r}")
        self.rekey(key)
        self.side, self.dims, self.edge_id = side, dims, int(edge_id)
        self.max_age, self.skew = float(max_age), float(skew)
        if frames:  # the transport's own frames (Frame), not the protocol's kinds
            self.accepts = DOWN_FRAMES if side == "edge" else UP_FRAMES
            self._kind_of = _FRAME_OF
        else:
            self.accepts = DOWN_KINDS if side == "edge" else UP_KINDS
            self._kind_of = _KIND_OF
        self._accepts = frozenset(int(k) for k in self.accepts)
        self.window = ReplayWindow(window)
        self.seq = 0  # last sequence number sent
        self.rejected = dict.fromkeys(REASONS, 0)
        self.other_session = 0  # authentic datagrams of another session, dropped

    def rekey(self, key: bytes) -> None:
        """Seal and verify with ``key`` from now on (a new transport epoch's key).

        Parameters
        ----------
        key : bytes
            At least 16 bytes.
        """
        if not isinstance(key, bytes | bytearray) or len(key) < 16:
            raise NeuroedgeError("the link key must be at least 16 bytes")
        self.key = bytes(key)
        mac = hmac.new(self.key, digestmod=hashlib.sha256)  # keyed once, copied per use
        # OpenSSL's HMAC object itself when it backs the module (the same copy, update and
        # digest, without hmac.HMAC's Python wrapper around each call)
        self._mac = getattr(mac, "_hmac", None) or mac

    def __repr__(self) -> str:  # never show the key
        return f"Codec(side={self.side!r}, edge={self.edge_id})"

    def seal(self, kind: Kind, session: int, step: int, t: float, payload=(), ack: int = 0
             ) -> tuple[bytes, int]:
        """Encode and authenticate one message (the next sequence number of this side).

        Parameters
        ----------
        kind : Kind
        session : int
        step : int
            The step the message concerns.
        t : float
            The sender's time (s).
        payload : array_like
            Floats (default none).
        ack : int

        Returns
        -------
        data : bytes
            The datagram.
        seq : int
            Its sequence number.
        """
        self.seq = seq = self.seq + 1
        if (_LITTLE and type(payload) is np.ndarray and payload.dtype is _F8
                and payload.ndim == 1):
            pb, n = payload.tobytes(), payload.size  # the common case: already the wire's
        elif isinstance(payload, tuple) and not payload:
            pb, n = b"", 0
        else:
            p = np.ascontiguousarray(payload, dtype="<f8").reshape(-1)
            pb, n = p.tobytes(), p.size
        body = _HEADER.pack(MAGIC, VERSION, int(kind), self.edge_id, session & 0xFFFFFFFF, seq,
                            ack & 0xFFFFFFFF, int(step), float(t), n) + pb
        mac = self._mac.copy()
        mac.update(body)
        return body + mac.digest()[:TAG_BYTES], seq

    def reject(self, reason: str) -> None:
        """Count one rejection.

        Parameters
        ----------
        reason : str
            One of :data:`REASONS`.
        """
        self.rejected[reason] += 1

    def open(self, data: bytes, now: float, session: int | None) -> Message | None:
        """Verify one datagram at receiver time ``now`` and record its sequence number.

        The replay window is updated only for an accepted message.

        Parameters
        ----------
        data : bytes
        now : float
            The receiver's clock (s).
        session : int or None
            The session the receiver is in (None: accept any).

        Returns
        -------
        Message or None
            None if rejected (counted by reason) or of another session (counted apart).
        """
        msg = self.check(data, now, session)
        if msg is not None:
            self.window.accept(msg.seq)
        return msg

    def authentic(self, data: bytes) -> bool:
        """Whether ``data`` is a well-formed datagram of this edge with a valid tag (the
        first checks of :meth:`check`, counting nothing).

        Parameters
        ----------
        data : bytes

        Returns
        -------
        bool
        """
        n_data = len(data)
        if type(data) is not bytes or not OVERHEAD_BYTES <= n_data <= _MAX_BYTES:
            return False
        magic, ver, _, edge, _, _, _, _, _, n = _HEADER.unpack_from(data)
        if (magic != MAGIC or ver != VERSION or n_data != OVERHEAD_BYTES + 8 * n
                or edge != self.edge_id):
            return False
        return self._tag_ok(data)

    @property
    def frames(self) -> bool:
        """Whether this codec handles the transport's frames (:class:`Frame`)."""
        return self._kind_of is _FRAME_OF

    def screen(self, data: bytes) -> tuple | None:
        """The checks of a datagram that need no state: first those that need no key either
        (length, magic, version, kind, edge id, payload length: a frame that cannot be valid
        costs no MAC), then the tag. The header's fields, or None (counted by reason).

        Parameters
        ----------
        data : bytes

        Returns
        -------
        tuple or None
        """
        n_data = len(data)
        if n_data < OVERHEAD_BYTES or n_data > _MAX_BYTES:
            return self.reject("malformed")
        head = _HEADER.unpack_from(data)
        magic, ver, kind, edge, n = head[0], head[1], head[2], head[3], head[9]
        if (magic != MAGIC or ver != VERSION or n_data != OVERHEAD_BYTES + 8 * n
                or kind not in self._accepts or edge != self.edge_id
                or not self.dims.payload_len(kind, n)):
            return self.reject("malformed")
        if not self._tag_ok(data):
            return self.reject("bad_mac")
        return head

    def _tag_ok(self, data: bytes) -> bool:
        """Whether the datagram's last 16 bytes are the tag of the rest."""
        mac = self._mac.copy()
        mac.update(data[:-TAG_BYTES])
        return hmac.compare_digest(mac.digest()[:TAG_BYTES], data[-TAG_BYTES:])

    def check(self, data: bytes, now: float, session: int | None) -> Message | None:
        """As :meth:`open` without recording the sequence number.

        Parameters
        ----------
        data, now, session
            As for :meth:`open`.

        Returns
        -------
        Message or None
        """
        if type(data) is not bytes:
            if not isinstance(data, bytes | bytearray | memoryview):
                return self.reject("malformed")
            data = bytes(data)  # an immutable copy: the payload view must not change later
        head = self.screen(data)
        if head is None:
            return None
        _, _, kind, edge, sess, seq, ack, step, t, n = head
        if kind == _HELLO:  # opens a session: any session field, seq still fresh
            if not self.window.fresh(seq):
                return self.reject("replay")
        elif kind == _WELCOME and sess != session:
            pass  # a new session: fresh by its ack of our HELLO, checked by the edge
        elif session is not None and sess != session:
            # authentic, but of a session the receiver is not in: one whose WELCOME has not
            # arrived yet, one closed by a re-handshake, or a replay from another session.
            # Dropped, and counted apart: not a rejection
            self.other_session += 1
            return None
        elif not self.window.fresh(seq):
            return self.reject("replay")
        if not math.isfinite(t) or now - t > self.max_age or t - now > self.skew:
            return self.reject("stale")
        kind = self._kind_of[kind]
        p = np.frombuffer(data, dtype="<f8", count=n, offset=HEADER_BYTES)
        if not self.dims.in_bounds(kind, p):
            return self.reject("out_of_bounds")
        return Message(kind, edge, sess, seq, ack, step, t, p)
