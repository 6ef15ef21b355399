"""The in-process link's steady stream, computed a block at a time (the express path).

While the edge is taught and nothing else is going on, every step of an
:class:`~neuroedge.link.InProcessLink` is the same exchange: the cloud's tick sends CONTROL
of the step, the down channel loses or delays it, the edge checks and takes it, and every
``H + 1`` steps the edge sends a HEARTBEAT_UP, which the cloud takes. :func:`express_block`
computes a run of such steps at once, with NumPy: the same sequence numbers, loss draws (each
channel's random stream, in the same order), outages, counters, message log, replay windows,
timers, latencies and u, as the datagram-by-datagram path (:meth:`EdgeLink._stream_step
<neuroedge.link.session.EdgeLink._stream_step>`); ``tests/test_express.py`` compares the two
on every state both ends keep.

What it skips is the bytes: a CONTROL or heartbeat sent and taken within the block is not
sealed and checked, since in one process nothing can alter it between the two ends (an
attacker is a ``tap``, and a tap turns the express path off, as does any method of the
transport, its channels, endpoints or codecs replaced on the instance). The datagrams in flight
when a block starts are real bytes: each is verified (:meth:`Codec.authentic
<neuroedge.link.wire.Codec.authentic>`: format, edge id, tag) and must be a CONTROL of the
session with the next sequence numbers, else the step goes datagram by datagram. Those still in
flight when a block ends are sealed then, with their own sequence numbers and times, and the
edge checks them byte by byte when they arrive. The block ends, and the step goes datagram by
datagram, before anything that is not the steady exchange: a datagram the edge would reject
(stale, out of bounds), the edge's link-lost timeout, the cloud's silent-edge stop, the end
of the cloud's reference, or any other kind in flight.
"""

from __future__ import annotations

import numpy as np

from neuroedge.link.messages import MessageLog
from neuroedge.link.protocol import CloudEndpoint, EdgeEndpoint
from neuroedge.link.transport import FaultChannel, InProcessTransport
from neuroedge.link.wire import _HEADER, HEADER_BYTES, Codec, Kind, message_bytes

_CONTROL, _HB_UP = int(Kind.CONTROL), int(Kind.HEARTBEAT_UP)
#: shortest stream call worth a block (a threshold check streams one step)
MIN_STEPS = 4
_CHANNEL = ("offer", "due", "has_due", "next_arrival")
_ENDPOINT = ("tick", "receive", "_send", "next_event")
_CODEC = ("seal", "check", "open")


def _first(mask: np.ndarray, steps: np.ndarray, default: int) -> int:
    """The first of ``steps`` where ``mask`` holds, else ``default``."""
    i = np.flatnonzero(mask)
    return int(steps[i[0]]) if i.size else default


def _latest(at: np.ndarray, S: np.ndarray, side: str, before: int) -> np.ndarray:
    """For each step of ``S``, the latest of the ascending steps ``at`` before it (``side``
    "left") or at it ("right"), or ``before`` if none."""
    j = np.searchsorted(at, S, side=side) - 1
    return np.where(j >= 0, at[np.maximum(j, 0)] if at.size else before, before)


def _restore(ch, state) -> None:
    """Put a channel's random stream back (``state`` None: it draws nothing)."""
    if state is not None:
        ch.rng.bit_generator.state = state


def _in_outage(t: np.ndarray, outages) -> np.ndarray:
    out = np.zeros(t.shape, dtype=bool)
    for t0, t1 in outages:
        out |= (t0 <= t) & (t < t1)
    return out


def _losses(ch, n: int, t: np.ndarray, t_arrival: np.ndarray | None) -> np.ndarray:
    """What :meth:`FaultChannel.offer` decides for ``n`` datagrams sent at ``t`` (draws taken
    from the channel's stream)."""
    lost = ch.rng.random(n) < ch._loss if ch._loss > 0 else np.zeros(n, dtype=bool)
    if ch._outages:
        out = _in_outage(t, ch._outages)
        if t_arrival is not None:
            out |= _in_outage(t_arrival, ch._outages)
        lost |= out
    return lost


def _plain(obj, cls, methods) -> bool:
    """``obj`` is a ``cls`` itself, none of whose ``methods`` is replaced on the instance (a
    test's or a user's hook that the block would not call)."""
    return type(obj) is cls and vars(obj).keys().isdisjoint(methods)


def _steady(link, s: int) -> bool:
    """Whether step ``s`` (not yet pumped) starts the steady exchange."""
    e, tr = link.edge, link.transport
    if (link.tap is not None or not _plain(tr, InProcessTransport, ("send_up", "pump"))
            or link._pumped == s or tr.up.q):
        return False
    c = tr.cloud
    if not (_plain(tr.up, FaultChannel, _CHANNEL) and _plain(tr.down, FaultChannel, _CHANNEL)
            and _plain(e, EdgeEndpoint, _ENDPOINT) and _plain(c, CloudEndpoint, _ENDPOINT)
            and _plain(e.codec, Codec, _CODEC) and _plain(c.codec, Codec, _CODEC)
            and e._send_cb == tr.send_up and c._send_cb == tr.down.offer):
        return False
    if not (e.opened and e.linked and e.want_stream and e.hello is None
            and e.stream_slot is None and not e.rh_active and not e.outstanding
            and e.wall_latency is None and e.last_rx is not None and e.last_tx is not None
            and e.clock == e._step_time):
        return False
    svc = c.service
    return (c.peer and c.streaming and svc.mode == "model" and c.config_slot is None
            and not c.queue and c.last_control_step < s and c.last_rx is not None
            and c.session == e.session and c.clock == c._step_time and 0 <= s < svc.n_steps)


def express_block(link, a: int, n1: int, u: np.ndarray, ok: np.ndarray, i0: int) -> int:
    """Steps ``[a, b)`` of ``link.stream`` in one pass, their u and ok into ``u[i0:]`` and
    ``ok[i0:]``; returns ``b`` (``a``: step ``a`` is not the steady exchange).

    Parameters
    ----------
    link : InProcessLink
        Its clock already at ``a``, step ``a`` not yet pumped.
    a, n1 : int
        The first step, and the end of the stream call.
    u, ok : ndarray
        The stream call's outputs.
    i0 : int
        The index of step ``a`` in them.

    Returns
    -------
    int
    """
    if not _steady(link, a):
        return a
    e, tr = link.edge, link.transport
    c, up, down = tr.cloud, tr.up, tr.down
    svc, m, d = c.service, e.dims.m, down.delay
    b = min(n1, svc.n_steps)

    # what is in flight to the edge: CONTROLs of this session only (sealed by the cloud)
    q = list(down.q)
    k0 = len(q)
    arr0 = np.empty(k0, dtype=np.int64)
    seq0 = np.empty(k0, dtype=np.int64)
    t0 = np.empty(k0)
    u0 = np.empty((k0, m))
    for j, (s_arr, data) in enumerate(q):
        if not e.codec.authentic(data):
            return a
        _, _, kind, _, sess, seq, _, _, t, n = _HEADER.unpack_from(data)
        if kind != _CONTROL or sess != e.session or n != m:
            return a
        arr0[j], seq0[j], t0[j] = s_arr, seq, t
        u0[j] = np.frombuffer(data, dtype="<f8", count=n, offset=HEADER_BYTES)
    if k0 and (seq0[0] <= e.codec.window.highest or np.any(np.diff(seq0) <= 0)):
        return a

    # the block as if nothing ended it, then cut at the first step that is not steady
    st_up = up.rng.bit_generator.state if up._loss > 0 else None
    st_down = down.rng.bit_generator.state if down._loss > 0 else None
    S = np.arange(a, b)
    lost_c = _losses(down, b - a, S * down.dt, (S + d) * down.dt if d > 0 else None)
    Hs = np.arange(max(a, e.last_tx + e.H + 1), b, e.H + 1)
    lost_h = _losses(up, Hs.size, Hs * up.dt, None)

    # the edge's view: every datagram that reaches it (in flight first, then the block's)
    keep = ~lost_c
    u_new = np.asarray(svc.u_ref[a:b], dtype=float)
    if not lost_c.any():
        arr, t_msg = S + d, S * c.dt
    else:
        arr, t_msg, u_new = S[keep] + d, S[keep] * c.dt, u_new[keep]
    if k0:
        arr, t_msg = np.concatenate((arr0, arr)), np.concatenate((t0, t_msg))
        u_msg = np.concatenate((u0, u_new))
    else:
        u_msg = u_new
    now = arr * e.dt
    cod = e.codec
    good = (np.isfinite(t_msg) & (now - t_msg <= cod.max_age) & (t_msg - now <= cod.skew)
            & np.all(np.isfinite(u_msg) & (np.abs(u_msg) <= cod.dims.u_max), axis=1))
    b = min(b, _first(~good, arr, b))  # a datagram it would reject: datagram by datagram
    # the edge's link-lost timeout at its tick of step s (before what arrives at s)
    last_rx_e = _latest(arr[good], S, "left", e.last_rx)
    b = min(b, _first(S - last_rx_e > e.T_out, S, b))
    # the cloud's silent-edge stop at its tick of step s (after the heartbeats of s)
    last_rx_c = _latest(Hs[~lost_h], S, "right", c.last_rx)
    b = min(b, _first(S - last_rx_c > 10 * c.T_out, S, b))
    if b <= a:
        _restore(up, st_up)
        _restore(down, st_down)
        return a

    # the block [a, b): the random streams advanced by exactly its draws
    nc, nh = b - a, int(np.searchsorted(Hs, b))
    if nc < S.size:
        _restore(down, st_down)
        lost_c = _losses(down, nc, S[:nc] * down.dt, (S[:nc] + d) * down.dt if d > 0 else None)
    if nh < Hs.size:
        _restore(up, st_up)
        lost_h = _losses(up, nh, Hs[:nh] * up.dt, None)
    S, Hs = S[:nc], Hs[:nh]
    seq_c = c.codec.seq + 1 + np.arange(nc)
    seq_h = e.codec.seq + 1 + np.arange(nh)

    # the log (an edge's heartbeat is sent before the cloud's CONTROL of the same step)
    rows = np.empty(nc + nh, dtype=MessageLog.DTYPE)
    pos_h = Hs - a + np.arange(nh)  # the CONTROLs of earlier steps and the heartbeats before
    pos_c = S - a + np.searchsorted(Hs, S, side="right")
    for pos, kind, seq, steps, t, nbytes, lost in (
            (pos_c, _CONTROL, seq_c, S, S * down.dt, message_bytes(m), lost_c),
            (pos_h, _HB_UP, seq_h, Hs, Hs * up.dt, message_bytes(0), lost_h)):
        block = rows[pos] if nh else rows  # no heartbeat: the CONTROLs are the rows in order
        block["kind"], block["seq"], block["step"] = kind, seq, steps
        block["t"], block["nbytes"], block["lost"] = t, nbytes, lost
        if not nh:
            break
        rows[pos] = block
    tr.log.extend(rows)
    st = tr.stats
    st.messages_up += nh
    st.bytes_up += nh * message_bytes(0)
    st.lost_up += int(lost_h.sum())
    st.messages_down += nc
    st.bytes_down += nc * message_bytes(m)
    st.lost_down += int(lost_c.sum())

    # the cloud: its CONTROLs sent, the heartbeats that reached it taken
    got_h = Hs[~lost_h]
    c.codec.seq += nc
    c.codec.window.accept_ascending(seq_h[~lost_h])
    if got_h.size:
        c.last_rx = int(got_h[-1])
    c.last_tx = c.last_control_step = b - 1
    c.served += nc

    # the edge: its heartbeats sent, what arrived before b taken, the rest left in flight
    e.codec.seq += nh
    if nh:
        e.last_tx = int(Hs[-1])
    keep = ~lost_c
    n_in = k0 + int(keep.sum())
    arr, t_msg, u_msg = arr[:n_in], t_msg[:n_in], u_msg[:n_in]
    seq_msg = np.concatenate((seq0, seq_c[keep]))
    now = now[:n_in]
    inb = arr < b
    cod.window.accept_ascending(seq_msg[inb])
    if inb.any():
        e.last_rx = int(arr[inb][-1])
        e.latencies.extend((now[inb] - t_msg[inb]).tolist())
    _fill(link, a, b, arr[inb], u_msg[inb], u, ok, i0)
    late = np.flatnonzero(~inb)
    if late.size or k0:
        left = [q[j] for j in late[late < k0]]
        ack, sent, cod_c, top = c.ack, S[keep], c.codec, c.codec.seq
        for j in late[late >= k0]:
            s = int(sent[j - k0])
            cod_c.seq = int(seq_msg[j]) - 1  # seal with the seq it was given above
            data, _ = cod_c.seal(Kind.CONTROL, c.session, s, c.clock(s), svc.u_ref[s], ack)
            left.append((s + d, data))
        cod_c.seq = top
        down.q.clear()
        down.q.extend(left)
    link.now = link._pumped = b - 1
    return b


def _fill(link, a: int, b: int, arr: np.ndarray, u_in: np.ndarray, u: np.ndarray,
          ok: np.ndarray, i0: int) -> None:
    """``u`` and ``ok`` of steps [a, b) from the u arriving at ``arr`` (the last of a step
    wins), the last u held over a gap as :meth:`EdgeLink._stream_step` does."""
    n = b - a
    seg_u, seg_ok = u[i0:i0 + n], ok[i0:i0 + n]
    if arr.size == n and bool(np.all(arr == np.arange(a, b))):
        seg_u[:], seg_ok[:] = u_in, 1  # one arrival at every step
        if n:
            link._last_u, link._last_u_step = u_in[-1].copy(), b - 1
        return
    idx = np.full(n, -1)
    if arr.size < 2 or bool(np.all(arr[1:] > arr[:-1])):
        idx[arr - a] = np.arange(arr.size)
    else:
        np.maximum.at(idx, arr - a, np.arange(arr.size))  # the last arrival of a step wins
    has = idx >= 0
    pos = np.maximum.accumulate(np.where(has, np.arange(n), -1))
    seg_u[has], seg_ok[has] = u_in[idx[has]], 1
    hold = link.hold_steps
    if hold:
        last_step = np.where(pos >= 0, a + pos, link._last_u_step)
        have = (pos >= 0) | (link._last_u is not None)
        held = ~has & have & (np.arange(a, b) - last_step <= hold)
        if held.any():
            prev = np.zeros(u_in.shape[1]) if link._last_u is None else link._last_u
            src = np.where(pos[held] >= 0, idx[np.maximum(pos[held], 0)] + 1, 0)
            seg_u[held] = np.vstack((prev, u_in))[src]
            seg_ok[held] = 2
            link.held += int(held.sum())
    if has.any():
        last = int(np.flatnonzero(has)[-1])
        link._last_u, link._last_u_step = u_in[idx[last]].copy(), a + last

