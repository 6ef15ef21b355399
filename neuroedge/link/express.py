"""The in-process link's steady exchanges, computed a block at a time (the express path).

Two exchanges of an :class:`~neuroedge.link.InProcessLink` repeat the same steps for long
stretches. While the edge is taught, the cloud's tick sends the CONTROL of every step
(:func:`express_block`, for ``InProcessLink.stream``). During the rehearsal download, it sends
one REHEARSAL sample of its queue every step (:func:`express_download`, for
``InProcessLink.rehearsal``). Either way the down channel loses or delays each datagram, the
edge checks and takes it, and every ``H + 1`` steps the edge sends a HEARTBEAT_UP, which the
cloud takes. A run of such steps is computed at once, with NumPy. These come out the same as
datagram by datagram (:meth:`EdgeLink._stream_step
<neuroedge.link.session.EdgeLink._stream_step>`, ``EdgeLink._download``):

* the sequence numbers and replay windows;
* the fault draws: each channel's :class:`~neuroedge.link.faults.FaultProcess` decides the
  block's datagrams at once (:meth:`~neuroedge.link.faults.FaultProcess.block`), with the
  same numbers of its stream in the same order, and the same burst states, as one by one;
* the counters and the message log;
* the timers, the latencies, the u and the downloaded table.

``tests/test_express.py`` compares the two on every state both ends keep.

What the path skips is the bytes. A datagram sent and taken within the block is not sealed and
checked, since in one process nothing can alter it between the two ends. An attacker is a
``tap``; a tap turns the path off, and so does any method of the transport, its channels,
endpoints or codecs replaced on the instance.

The datagrams in flight when a block starts are real bytes. Each is verified
(:meth:`Codec.authentic <neuroedge.link.wire.Codec.authentic>`: format, edge id, tag) and must
be of the block's kind and session, with the next sequence numbers; otherwise the step goes
datagram by datagram. Those still in flight when a block ends are sealed then, with their own
sequence numbers and times, and the edge checks them byte by byte when they arrive.

A block ends, and the step goes datagram by datagram, before anything that is not the steady
exchange:

* a datagram the edge would reject (stale, out of bounds);
* the edge's link-lost timeout, or the cloud's silent-edge stop;
* the end of the cloud's reference, or of its queue;
* the edge's re-request after a gap in the download;
* another kind in flight.

With duplication or reordering on (``link.duplicate``, ``link.reorder``) the link goes
datagram by datagram throughout: a copy or a hold-back would end a block every few steps, and
such short blocks cost more than the datagrams they replace.

A download block also ends after the step that completes the table.
"""

from __future__ import annotations

import itertools

import numpy as np

from neuroedge.link.messages import MessageLog
from neuroedge.link.protocol import CloudEndpoint, EdgeEndpoint
from neuroedge.link.transport import FaultChannel, InProcessTransport
from neuroedge.link.wire import _HEADER, HEADER_BYTES, Codec, Kind, message_bytes

_CONTROL, _HB_UP = int(Kind.CONTROL), int(Kind.HEARTBEAT_UP)
#: shortest stream call worth a block (a threshold check streams one step)
MIN_STEPS = 4
_CHANNEL = ("offer", "put", "due", "has_due", "next_arrival")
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


def _plain(obj, cls, methods) -> bool:
    """``obj`` is a ``cls`` itself, none of whose ``methods`` is replaced on the instance (a
    test's or a user's hook that the block would not call)."""
    return type(obj) is cls and vars(obj).keys().isdisjoint(methods)


def _steady(link, s: int, flow) -> bool:
    """Whether step ``s`` (not yet pumped) starts the steady exchange of ``flow``."""
    e, tr = link.edge, link.transport
    if (link.tap is not None or not _plain(tr, InProcessTransport, ("send_up", "pump"))
            or link._pumped == s or tr.up.q or not (tr.up.process.in_order
                                                     and tr.down.process.in_order)):
        return False
    c = tr.cloud
    if not (_plain(tr.up, FaultChannel, _CHANNEL) and _plain(tr.down, FaultChannel, _CHANNEL)
            and _plain(e, EdgeEndpoint, _ENDPOINT) and _plain(c, CloudEndpoint, _ENDPOINT)
            and _plain(e.codec, Codec, _CODEC) and _plain(c.codec, Codec, _CODEC)
            and e._send_cb == tr.send_up and c._send_cb == tr.down.offer):
        return False
    return (e.opened and e.linked and e.hello is None and e.stream_slot is None
            and not e.outstanding and e.wall_latency is None and e.last_rx is not None
            and e.last_tx is not None and e.clock == e._step_time
            and c.peer and c.config_slot is None and c.last_rx is not None
            and c.session == e.session and c.clock == c._step_time and flow.steady(e, c, s))


class _Stream:
    """The taught edge's stream: the cloud's CONTROL of every step (``InProcessLink.stream``),
    written into the stream call's ``u`` and ``ok`` from index ``i0``."""

    kind = _CONTROL

    def __init__(self, link, u: np.ndarray, ok: np.ndarray, i0: int):
        self.link, self.u, self.ok, self.i0 = link, u, ok, i0

    @staticmethod
    def width(dims) -> int:
        return dims.m

    @staticmethod
    def steady(e, c, s: int) -> bool:
        svc = c.service
        return (e.want_stream and not e.rh_active and c.streaming and svc.mode == "model"
                and not c.queue and c.last_control_step < s and 0 <= s < svc.n_steps)

    @staticmethod
    def end(c, a: int, b: int) -> int:
        return min(b, c.service.n_steps)

    @staticmethod
    def payloads(c, a: int, b: int) -> np.ndarray:
        return np.asarray(c.service.u_ref[a:b], dtype=float)

    @staticmethod
    def in_bounds(dims, p: np.ndarray) -> np.ndarray:
        return np.all(np.isfinite(p) & (np.abs(p) <= dims.u_max), axis=1)

    @staticmethod
    def ack(c) -> int:
        return c.ack

    @staticmethod
    def stop(e, S, arr, p, b: int) -> int:
        return b

    @staticmethod
    def sent(c, a: int, b: int) -> None:
        c.last_control_step = b - 1
        c.served += b - a

    def taken(self, e, a: int, b: int, arr, now, t, p) -> None:
        if arr.size:
            e.latencies.extend((now - t).tolist())
        _fill(self.link, a, b, arr, p, self.u, self.ok, self.i0)


class _Download:
    """The rehearsal download: one sample of the cloud's queue every step
    (``InProcessLink.rehearsal``), until the queue is sent or the table complete."""

    kind = int(Kind.REHEARSAL)

    @staticmethod
    def width(dims) -> int:
        return 2 + dims.nx + dims.m  # episode, index, state, u

    @staticmethod
    def steady(e, c, s: int) -> bool:
        return (not e.want_stream and e.rh_active and not e.rehearsal_complete
                and e.rehearsal_slot is None and not c.streaming and bool(c.queue)
                and c._rh_step != s and c.rehearsal is not None)

    @staticmethod
    def end(c, a: int, b: int) -> int:
        return min(b, a + len(c.queue))

    @staticmethod
    def payloads(c, a: int, b: int) -> np.ndarray:
        idx = np.fromiter(itertools.islice(c.queue, b - a), dtype=np.int64, count=b - a)
        ep, i = np.divmod(idx, c.rehearsal.shape[1])
        return np.column_stack((ep, i, c.rehearsal[ep, i])).astype(float)

    @staticmethod
    def in_bounds(dims, p: np.ndarray) -> np.ndarray:
        ep, i, nx = p[:, 0], p[:, 1], dims.nx
        return ((ep == np.floor(ep)) & (ep >= 0) & (ep < dims.episodes)
                & (i == np.floor(i)) & (i >= 0) & (i < dims.samples)
                & np.all(np.isfinite(p[:, 2:]), axis=1)
                & np.all(np.abs(p[:, 2:2 + nx]) <= dims.x_max, axis=1)
                & np.all(np.abs(p[:, 2 + nx:]) <= dims.u_max, axis=1))

    @staticmethod
    def ack(c) -> int:
        return c.rehearsal_ack

    @staticmethod
    def stop(e, S, arr, p, b: int) -> int:
        """The edge's re-request after a gap of ``2 rto`` (at its tick of step s), and the
        step whose sample completes the table (the download loop stops after it)."""
        last = _latest(arr, S, "left", e.rh_last_rx)
        b = min(b, _first(S - last > 2 * e.rto, S, b))
        flat = (p[:, 0] * e.rh_got.shape[1] + p[:, 1]).astype(np.int64)
        new = np.zeros(flat.size, dtype=bool)
        _, first = np.unique(flat, return_index=True)  # a duplicate counts once
        new[first] = ~e.rh_got.reshape(-1)[flat[first]]
        done = np.flatnonzero(np.cumsum(new) >= e.rh_missing)
        return min(b, int(arr[done[0]]) + 1) if done.size else b

    @staticmethod
    def sent(c, a: int, b: int) -> None:
        for _ in range(b - a):
            c.queue.popleft()
        c._rh_step = b - 1

    @staticmethod
    def taken(e, a: int, b: int, arr, now, t, p) -> None:
        if not arr.size:
            return
        flat = (p[:, 0] * e.rh_got.shape[1] + p[:, 1]).astype(np.int64)
        got = e.rh_got.reshape(-1)
        e.rh_missing -= int(np.unique(flat[~got[flat]]).size)
        got[flat] = True
        e.rh_data.reshape(-1, e.rh_data.shape[2])[flat] = p[:, 2:]
        e.rh_last_rx = int(arr[-1])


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
    return _block(link, a, n1, _Stream(link, u, ok, i0))


def express_download(link, a: int, end: int) -> int:
    """Steps ``[a, b)`` of ``link.rehearsal``'s download in one pass; returns ``b`` (``a``:
    step ``a`` is not the steady download).

    Parameters
    ----------
    link : InProcessLink
        Its clock already at ``a``, step ``a`` not yet pumped.
    a, end : int
        The first step, and the end of the download window.

    Returns
    -------
    int
    """
    return _block(link, a, end, _Download)


def _block(link, a: int, n1: int, flow) -> int:
    """The steady exchange of ``flow`` from step ``a`` to at most ``n1``: see the module
    docstring. Returns the end of the block (``a``: none)."""
    if not _steady(link, a, flow):
        return a
    e, tr = link.edge, link.transport
    c, up, down = tr.cloud, tr.up, tr.down
    d = down.delay
    b = flow.end(c, a, n1)

    # what is in flight to the edge: datagrams of this flow and session only (real bytes)
    q = list(down.q)
    k0 = len(q)
    width = flow.width(e.dims)
    arr0 = np.empty(k0, dtype=np.int64)
    seq0 = np.empty(k0, dtype=np.int64)
    t0 = np.empty(k0)
    p0 = np.empty((k0, width))
    for j, (s_arr, data) in enumerate(q):
        if not e.codec.authentic(data):
            return a
        _, _, kind, _, sess, seq, _, _, t, n = _HEADER.unpack_from(data)
        if kind != flow.kind or sess != e.session or n != width:
            return a
        arr0[j], seq0[j], t0[j] = s_arr, seq, t
        p0[j] = np.frombuffer(data, dtype="<f8", count=n, offset=HEADER_BYTES)
    if k0 and (seq0[0] <= e.codec.window.highest or np.any(np.diff(seq0) <= 0)):
        return a

    # the block as if nothing ended it, then cut at the first step that is not steady
    pd, pu = down.process, up.process
    mark_down, mark_up = pd.mark(), pu.mark()
    S = np.arange(a, b)
    lost_c = pd.block(S)[0]
    Hs = np.arange(max(a, e.last_tx + e.H + 1), b, e.H + 1)
    lost_h = pu.block(Hs)[0]

    # the edge's view: every datagram that reaches it (in flight first, then the block's)
    keep = ~lost_c
    p_all = flow.payloads(c, a, b)  # the cloud's payload of every step of the block
    if not lost_c.any():
        arr, t_msg, p_new = S + d, S * c.dt, p_all
    else:
        arr, t_msg, p_new = S[keep] + d, S[keep] * c.dt, p_all[keep]
    if k0:
        arr, t_msg = np.concatenate((arr0, arr)), np.concatenate((t0, t_msg))
        p_msg = np.concatenate((p0, p_new))
    else:
        p_msg = p_new
    now = arr * e.dt
    cod = e.codec
    good = (np.isfinite(t_msg) & (now - t_msg <= cod.max_age) & (t_msg - now <= cod.skew)
            & flow.in_bounds(cod.dims, p_msg))
    b = min(b, _first(~good, arr, b))  # a datagram it would reject: datagram by datagram
    # the edge's link-lost timeout at its tick of step s (before what arrives at s)
    last_rx_e = _latest(arr[good], S, "left", e.last_rx)
    b = min(b, _first(S - last_rx_e > e.T_out, S, b))
    b = flow.stop(e, S, arr[good], p_msg[good], b)  # what else ends this flow's block
    # the cloud's silent-edge stop at its tick of step s (after the heartbeats of s)
    last_rx_c = _latest(Hs[~lost_h], S, "right", c.last_rx)
    b = min(b, _first(S - last_rx_c > 10 * c.T_out, S, b))
    if b <= a:
        pu.reset(mark_up)
        pd.reset(mark_down)
        return a

    # the block [a, b): the random streams advanced by exactly its draws
    nc, nh = b - a, int(np.searchsorted(Hs, b))
    if nc < S.size:
        pd.reset(mark_down)
        lost_c = pd.block(S[:nc])[0]
    if nh < Hs.size:
        pu.reset(mark_up)
        lost_h = pu.block(Hs[:nh])[0]
    S, Hs = S[:nc], Hs[:nh]
    seq_c = c.codec.seq + 1 + np.arange(nc)
    seq_h = e.codec.seq + 1 + np.arange(nh)

    # the log (an edge's heartbeat is sent before the cloud's datagram of the same step)
    rows = np.empty(nc + nh, dtype=MessageLog.DTYPE)
    pos_h = Hs - a + np.arange(nh)  # the cloud's datagrams of earlier steps, heartbeats before
    pos_c = S - a + np.searchsorted(Hs, S, side="right")
    for pos, kind, seq, steps, t, nbytes, lost in (
            (pos_c, flow.kind, seq_c, S, S * down.dt, message_bytes(width), lost_c),
            (pos_h, _HB_UP, seq_h, Hs, Hs * up.dt, message_bytes(0), lost_h)):
        block = rows[pos] if nh else rows  # no heartbeat: the cloud's are the rows in order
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
    st.bytes_down += nc * message_bytes(width)
    st.lost_down += int(lost_c.sum())

    # the cloud: its datagrams sent, the heartbeats that reached it taken
    got_h = Hs[~lost_h]
    c.codec.seq += nc
    c.codec.window.accept_ascending(seq_h[~lost_h])
    if got_h.size:
        c.last_rx = int(got_h[-1])
    c.last_tx = b - 1
    flow.sent(c, a, b)

    # the edge: its heartbeats sent, what arrived before b taken, the rest left in flight
    e.codec.seq += nh
    if nh:
        e.last_tx = int(Hs[-1])
    keep = ~lost_c
    n_in = k0 + int(keep.sum())
    arr, t_msg, p_msg = arr[:n_in], t_msg[:n_in], p_msg[:n_in]
    seq_msg = np.concatenate((seq0, seq_c[keep]))
    now = now[:n_in]
    inb = arr < b
    cod.window.accept_ascending(seq_msg[inb])
    if inb.any():
        e.last_rx = int(arr[inb][-1])
    flow.taken(e, a, b, arr[inb], now[inb], t_msg[inb], p_msg[inb])
    late = np.flatnonzero(~inb)
    if late.size or k0:
        left = [q[j] for j in late[late < k0]]
        ack, sent, cod_c, top = flow.ack(c), S[keep], c.codec, c.codec.seq
        for j in late[late >= k0]:
            s = int(sent[j - k0])
            cod_c.seq = int(seq_msg[j]) - 1  # seal with the seq it was given above
            data, _ = cod_c.seal(flow.kind, c.session, s, c.clock(s), p_all[s - a], ack)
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

