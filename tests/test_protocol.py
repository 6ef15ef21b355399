"""The wire format's security checks, one reason at a time, and an attack on a running edge.

Every rejected datagram is counted under the first check it fails (docs/protocol.md,
"Receiving"): malformed, bad_mac, replay, stale, out_of_bounds. A rejected datagram must
change nothing the edge does: the attack test compares u_hat with the same run unattacked.
"""

from __future__ import annotations

import re
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import neuroedge as ne
from neuroedge import NeuroedgeError
from neuroedge.link import InProcessLink, Kind, LinkSetup
from neuroedge.link.wire import (
    _HEADER,
    HEADER_BYTES,
    KEY_ENV,
    REASONS,
    TAG_BYTES,
    VERSION,
    Codec,
    Dims,
    ReplayWindow,
    load_key,
)

KEY = bytes(range(32))
DIMS = Dims(nx=2, m=1, u_max=10.0)
SESSION = 77


def pair():
    """A cloud-side sender and an edge-side receiver sharing KEY."""
    return Codec(KEY, "cloud", DIMS), Codec(KEY, "edge", DIMS, max_age=1.0, skew=0.005)


def only(codec: Codec) -> dict:
    return {k: v for k, v in codec.rejected.items() if v}


def test_a_valid_message_is_accepted_once():
    tx, rx = pair()
    data, _ = tx.seal(Kind.CONTROL, SESSION, 3, 0.03, [1.5])
    assert rx.open(data, 0.03, SESSION).payload.tolist() == [1.5]
    assert rx.open(data, 0.03, SESSION) is None
    assert only(rx) == {"replay": 1}


def _resealed(data: bytes, key: bytes = KEY, **fields) -> bytes:
    """``data`` with header fields replaced and a valid tag (a peer that has the key)."""
    names = ("magic", "ver", "kind", "edge", "session", "seq", "ack", "step", "t", "n")
    h = dict(zip(names, _HEADER.unpack_from(data), strict=True))
    h.update(fields)
    import hashlib
    import hmac

    body = _HEADER.pack(*h.values()) + data[HEADER_BYTES:-TAG_BYTES]
    return body + hmac.digest(key, body, hashlib.sha256)[:TAG_BYTES]


@pytest.mark.parametrize("case, reason", [
    ("truncated", "malformed"), ("empty", "malformed"), ("oversized", "malformed"),
    ("trailing garbage", "malformed"), ("bad magic", "malformed"), ("bad version", "malformed"),
    ("flipped bit", "bad_mac"), ("wrong key", "bad_mac"), ("up kind sent down", "malformed"),
    ("unknown kind", "malformed"), ("wrong edge", "malformed"),
    ("wrong payload length", "malformed"), ("other session", None), ("stale", "stale"),
    ("from the future", "stale"), ("NaN u", "out_of_bounds"), ("inf u", "out_of_bounds"),
    ("forged u = 1e9", "out_of_bounds"), ("not a time", "stale"),
])
def test_each_defect_is_rejected_for_its_reason(case, reason):
    tx, rx = pair()
    now = 1.0
    good, _ = tx.seal(Kind.CONTROL, SESSION, 100, now, [1.0])
    bad = {
        "truncated": good[:-1],
        "empty": b"",
        "oversized": good + bytes(8 * 600),
        "trailing garbage": good + b"x",
        "bad magic": b"XX" + good[2:],
        "bad version": good[:2] + bytes([VERSION - 1]) + good[3:],  # version 1: other acks
        "flipped bit": good[:25] + bytes([good[25] ^ 1]) + good[26:],
        "wrong key": _resealed(good, key=bytes(32)),
        "up kind sent down": _resealed(good, kind=int(Kind.SUBSCRIBE)),
        "unknown kind": _resealed(good, kind=99),
        "wrong edge": _resealed(good, edge=3),
        "other session": _resealed(good, session=SESSION + 1),
        "stale": tx.seal(Kind.CONTROL, SESSION, 0, now - 1.01, [1.0])[0],
        "from the future": tx.seal(Kind.CONTROL, SESSION, 200, now + 0.5, [1.0])[0],
        "not a time": tx.seal(Kind.CONTROL, SESSION, 200, float("nan"), [1.0])[0],
        "NaN u": tx.seal(Kind.CONTROL, SESSION, 100, now, [np.nan])[0],
        "inf u": tx.seal(Kind.CONTROL, SESSION, 100, now, [np.inf])[0],
        "forged u = 1e9": tx.seal(Kind.CONTROL, SESSION, 100, now, [1e9])[0],
        "wrong payload length": tx.seal(Kind.CONTROL, SESSION, 100, now, [1.0, 2.0])[0],
    }[case]
    assert rx.open(bad, now, SESSION) is None
    if reason is None:  # authentic, of another session: dropped, counted apart
        assert only(rx) == {} and rx.other_session == 1
    else:
        assert only(rx) == {reason: 1}
    # the rejection consumed nothing: the genuine message is still accepted
    assert rx.open(good, now, SESSION) is not None


def test_replay_window_accepts_late_ones_once_and_rejects_too_old():
    w = ReplayWindow(8)
    for s in (1, 2, 5):
        assert w.fresh(s)
        w.accept(s)
    assert w.fresh(3) and w.fresh(4) and not w.fresh(5) and not w.fresh(0)
    w.accept(4)
    assert not w.fresh(4)
    w.accept(20)
    assert not w.fresh(12) and w.fresh(13) and not w.fresh(20)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_arbitrary_bytes_never_pass_and_never_raise(data):
    _, rx = pair()
    assert rx.open(data, 1.0, SESSION) is None
    assert sum(rx.rejected.values()) == 1


def _key_file(path, text):
    path.write_text(text)
    path.chmod(0o600)
    return path


def test_key_from_file_or_environment(tmp_path, monkeypatch):
    f = _key_file(tmp_path / "edge.key", KEY.hex() + "\n")
    assert load_key(f) == KEY
    monkeypatch.setenv(KEY_ENV, KEY.hex())
    assert load_key() == KEY
    monkeypatch.delenv(KEY_ENV)
    assert load_key() is None
    with pytest.raises(NeuroedgeError, match="empty"):
        load_key(_key_file(tmp_path / "empty.key", "\n"))
    with pytest.raises(NeuroedgeError, match="does not exist"):
        load_key(tmp_path / "missing.key")
    with pytest.raises(NeuroedgeError, match="holds a key of 2 bytes, too short: it must hold "
                       "the key as hex digits only, at least 32 bytes"):
        load_key(_key_file(tmp_path / "short.key", "abcd"))
    assert KEY.hex() not in repr(Codec(KEY, "edge", DIMS))


@pytest.mark.parametrize("text, why", [
    ("short-passphrase", "is not hex"), ("z" * 40, "is not hex"),
    ("00" * 16, "holds a key of 16 bytes, too short"),
    ("0" * 65, "its 65 hex digits do not pair"), ("00 " * 32, "is not hex"),
    (bytes(range(256)), "is not hex")])
def test_a_key_must_be_hex_of_at_least_32_bytes(tmp_path, monkeypatch, text, why):
    """16 ASCII characters or 40 x "z" were taken as a raw key: a key is now hex of at least
    32 bytes, in a file or the environment, and the error never shows the text."""
    f = tmp_path / "edge.key"
    f.write_bytes(text if isinstance(text, bytes) else text.encode())
    f.chmod(0o600)
    with pytest.raises(NeuroedgeError, match=re.escape(why)) as err:
        load_key(f)
    assert "at least 32 bytes (64 digits)" in str(err.value)
    if isinstance(text, str) and len(text) > 4:
        assert text.strip() not in str(err.value)
        monkeypatch.setenv(KEY_ENV, text)
        with pytest.raises(NeuroedgeError, match="environment variable NEUROEDGE_LINK_KEY"):
            load_key()


def test_a_key_file_readable_by_others_or_a_directory_is_refused(tmp_path):
    f = tmp_path / "edge.key"
    f.write_text(KEY.hex())
    f.chmod(0o644)
    with pytest.raises(NeuroedgeError, match=r"is readable by every user \(mode 644\): "
                       "chmod 600 it"):
        load_key(f)
    with pytest.raises(NeuroedgeError, match="is a directory, not a key file"):
        load_key(tmp_path)


def test_keygen_writes_a_fresh_key_of_mode_600_and_never_overwrites(tmp_path, capsys):
    from neuroedge.cli.main import main

    f = tmp_path / "edge.key"
    assert main(["keygen", str(f)]) == 0
    out = capsys.readouterr()
    assert f.stat().st_mode & 0o777 == 0o600
    key = load_key(f)
    assert len(key) == 32 and key.hex() not in out.out + out.err
    assert main(["keygen", str(f)]) == 2  # exists: never overwritten
    assert load_key(f) == key
    assert main(["keygen", str(tmp_path / "g.key")]) == 0
    assert load_key(tmp_path / "g.key") != key  # random


def test_scenario_key_file_errors_name_the_file(tmp_path):
    _key_file(tmp_path / "empty.key", "")
    with pytest.raises(NeuroedgeError, match="empty"):
        ne.run("linear", overrides={"simulation.duration": 0.2,
                                    "link.key_file": str(tmp_path / "empty.key")})


# ------------------------------------------------------------------ an attack on a running edge


class Attacker:
    """Sees every datagram the edge receives and injects defective ones after each batch.

    Without the key it forges tags, replays, reorders, truncates, pads and sends garbage;
    with the key (a misbehaving or compromised peer) it sends stale times, NaN and
    out-of-bounds payloads, wrong kinds, edges, lengths and sessions. Each injection's
    expected reason is recorded.
    """

    def __init__(self, key: bytes, dims: Dims, dt: float, seed: int = 0):
        self.key, self.dt = key, dt
        self.rng = np.random.default_rng(seed)
        self.seen: list[bytes] = []
        self.expected = dict.fromkeys((*REASONS, "other_session"), 0)
        self.forger = Codec(key, "cloud", dims)
        self.n = 0

    def _keyed(self, kind, session, step, t, payload, **fields):
        head = _HEADER.unpack_from(self.seen[-1])
        self.forger.seq = head[5] + 100_000  # a fresh sequence number
        data, _ = self.forger.seal(kind, session, step, t, payload)
        return _resealed(data, **fields) if fields else data

    def __call__(self, step: int, got: list[bytes]) -> list[bytes]:
        self.seen.extend(got)
        out = []
        for _ in range(3):
            out += self._batch(step)
        for reason, _ in out:
            self.expected[reason] += 1
        self.n += len(out)
        return [d for _, d in out]

    def _batch(self, step: int) -> list[tuple[str, bytes]]:
        last = self.seen[-1]
        head = _HEADER.unpack_from(last)
        session, now = head[4], step * self.dt
        old = self.seen[int(self.rng.integers(len(self.seen)))]
        return [
            ("bad_mac", last[:22] + bytes([last[22] ^ 0x40]) + last[23:]),
            ("bad_mac", _resealed(last, key=bytes(32))),
            ("replay", old),
            ("replay", last),
            ("malformed", last[: int(self.rng.integers(0, len(last)))]),
            ("malformed", last + bytes(int(self.rng.integers(1, 64)))),
            ("malformed", self.rng.bytes(int(self.rng.integers(1, 120)))),
            ("stale", self._keyed(Kind.CONTROL, session, step, now - 5.0, [0.1])),
            ("out_of_bounds", self._keyed(Kind.CONTROL, session, step, now,
                                          [[np.nan, np.inf, -1e9, 1e9][step % 4]])),
            ("malformed", self._keyed(Kind.SUBSCRIBE, session, step, now, [])),
            ("malformed", self._keyed(Kind.CONTROL, session, step, now, [0.1, 0.2])),
            ("malformed", self._keyed(Kind.CONTROL, session, step, now, [0.1], edge=9)),
            ("other_session", self._keyed(Kind.CONTROL, session ^ 1, step, now, [0.1])),
        ]


def _run(attacker_seed=None, loss=0.1):
    links, attackers = [], []

    def make_link(cloud, faults, seed):
        setup = LinkSetup(cloud.link_setup.params, cloud.link_setup.dims, KEY)
        lk = InProcessLink(cloud, faults, seed=seed, setup=setup)
        if attacker_seed is not None:
            attackers.append(Attacker(KEY, setup.dims, cloud.dt, attacker_seed))
            lk.tap = attackers[-1]
        links.append(lk)
        return lk

    res = ne.run("linear-autonomy", link=make_link, overrides={"link.loss": loss})
    return res, (attackers[0] if attackers else None)


def test_an_attack_of_ten_thousand_messages_is_all_rejected_and_changes_nothing():
    clean, _ = _run()
    res, att = _run(attacker_seed=1)
    assert att.n >= 10_000
    rej = dict(res.summary["messages_rejected"],
               other_session=res.summary["messages_other_session"])
    assert rej == att.expected  # 100 % dropped, each for the reason it was built with
    assert all(att.expected[r] > 0 for r in rej)
    assert sum(clean.summary["messages_rejected"].values()) == 0
    np.testing.assert_array_equal(res.records.u_hat, clean.records.u_hat)
    np.testing.assert_array_equal(res.records.spikes, clean.records.spikes)
    np.testing.assert_array_equal(res.records.taught, clean.records.taught)
    assert res.summary["normalized_control_error_after_cut"] == \
        clean.summary["normalized_control_error_after_cut"]
    for k in ("messages_up", "messages_down", "bytes_up", "bytes_down", "link_retries"):
        assert res.summary[k] == clean.summary[k]


def test_header_layout_is_the_documented_one():
    tx, _ = pair()
    data, seq = tx.seal(Kind.CONTROL, SESSION, -7, -0.07, [2.5], ack=9)
    magic, ver, kind, edge, sess, seq_, ack, step, t, n = struct.unpack_from(
        "<2sBBHIIIidH", data)
    assert (magic, ver, kind, edge, sess, seq_, ack, step, t, n) == (
        b"NE", 2, 18, 0, SESSION, seq, 9, -7, -0.07, 1)
    assert struct.unpack_from("<d", data, 32)[0] == 2.5 and len(data) == 32 + 8 + 16


@pytest.mark.parametrize("kind", [Kind.CONTROL, Kind.STATE, Kind.REHEARSAL])
def test_small_payload_bounds_check_agrees_with_numpy(kind):
    """The list-based check of small payloads (no numpy overhead) against the plain numpy
    statement of the same bounds, on valid, out-of-range, NaN and infinite payloads."""
    d = Dims(nx=3, m=2, u_max=2.0, x_max=50.0, episodes=4, samples=7)

    def numpy_rule(p):
        if not np.all(np.isfinite(p)):
            return False
        if kind == Kind.CONTROL:
            return bool(np.all(np.abs(p) <= d.u_max))
        if kind == Kind.STATE:
            return bool(np.all(np.abs(p) <= d.x_max))
        e, i = p[0], p[1]
        return bool(e == int(e) and 0 <= e < d.episodes and i == int(i) and 0 <= i < d.samples
                    and np.all(np.abs(p[2:5]) <= d.x_max) and np.all(np.abs(p[5:]) <= d.u_max))

    rng = np.random.default_rng(3)
    n = {Kind.CONTROL: 2, Kind.STATE: 3, Kind.REHEARSAL: 7}[kind]
    seen = set()
    for _ in range(400):
        p = rng.normal(0.0, 1.5 if kind == Kind.CONTROL else 40.0, n)
        if kind == Kind.REHEARSAL:
            p[0], p[1] = rng.integers(-1, 6), rng.choice([rng.integers(-1, 9), 2.5])
            p[5:] *= 1.5 / 40.0  # u on its own scale
        j = rng.integers(n)
        p[j] = rng.choice([p[j], np.nan, np.inf, -np.inf, 1e300])
        ok = d.in_bounds(kind, p)
        assert ok == numpy_rule(p), p
        seen.add(ok)
    assert seen == {True, False}


def test_payload_lengths_are_the_protocols_rule_and_survive_pickling():
    """Dims.payload_len (a table) against docs/protocol.md's rule written out, for every kind,
    length 0..40, with and without rehearsal and measured mode, before and after a pickle."""
    import pickle

    from neuroedge.link.wire import BLOB_KINDS, MAX_RANGES, Dims

    def rule(d, kind, n):
        if kind == Kind.REQUEST:
            return n == (d.nx if d.measured else 0)
        if kind == Kind.STATE:
            return n == d.nx
        if kind == Kind.CONTROL:
            return n == d.m
        if kind == Kind.REHEARSAL:
            return n == 2 + d.nx + d.m and d.episodes > 0
        if kind == Kind.REHEARSAL_REQUEST:
            return n % 2 == 0 and 2 <= n <= 2 * MAX_RANGES and d.episodes > 0
        if kind == Kind.READY:
            return n == 1
        return True if kind in BLOB_KINDS else n == 0

    for d in (Dims(nx=6, m=3), Dims(nx=2, m=1, measured=True, episodes=4, samples=9)):
        d.payload_len(Kind.CONTROL, 0)  # the table built before the pickle
        for dd in (d, pickle.loads(pickle.dumps(d))):
            for kind in Kind:
                for n in range(41):
                    assert dd.payload_len(kind, n) == rule(d, kind, n), (kind, n)
                    assert dd.payload_len(int(kind), n) == rule(d, kind, n), (kind, n)
