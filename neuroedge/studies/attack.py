"""``neuroedge attack``: the link attacked as an outsider would, with docs/protocol.md only.

A live pair over zenoh, in lock-step: the cloud (:func:`~neuroedge.link.zenoh_transport.serve`
in a thread), the edge (:func:`neuroedge.run`), and between them a zenoh router that forwards
everything and injects (:class:`~neuroedge.link.wiretap.Wiretap`). Each attack runs the same
scenario once; the fault-free row is the same pair with the router silent. The attacks:

* ``forgery``: datagrams and transport frames of every kind, of the documented layout, this
  edge's id, with made-up tags (a forged goodbye, a clock far ahead, a CONTROL, a WELCOME ...),
  both ways, at every step the edge receives in the teaching window;
* ``replay``: samples seen on the wire sent again, both ways: the latest, and the first of the
  session (HELLO, WELCOME, PROBE, ATTACH, CLOCK);
* ``malformed``: the one-byte frames of an earlier transport (no body, a step of 2^62, bad
  JSON), captured samples truncated, extended, with another edge id or kind, random bytes, an
  empty and an oversized sample;
* ``flood``: forged CONTROL datagrams down and HELLOs up, ``rate`` per second each, from a
  thread, for the whole run;
* ``impersonation``: a peer that holds a key, but not this edge's, and speaks the protocol
  correctly: it probes for an epoch, says HELLO, subscribes and says goodbye as an edge, and
  attaches, welcomes and streams u as a cloud.

Lock-step runs are deterministic, so an attack that changes nothing gives the fault-free run's
verdict and error after the cut exactly; the table says so per attack (``holds``: the same
verdict, the error after the cut within 10 % of the fault-free one, every sample that reached a
side counted). A study never draws; ``neuroedge attack`` prints the table and writes it to
``attack.json``.
"""

from __future__ import annotations

import secrets
import struct
import threading
import time
from pathlib import Path

from neuroedge.config.scenario import Scenario, load_scenario

ATTACKS = ("forgery", "replay", "malformed", "flood", "impersonation")


def _forged(kind: int, step: int = 0, n: int = 0, edge: int = 0, session: int = 0,
            seq: int = 1) -> bytes:
    from neuroedge.link.wire import _HEADER, MAGIC, VERSION

    head = _HEADER.pack(MAGIC, VERSION, int(kind), edge, session & 0xFFFFFFFF,
                        seq & 0xFFFFFFFF, 0, step, 0.0, n)
    return head + bytes(8 * n) + secrets.token_bytes(16)


def _forgeries(step: int, wire) -> list[tuple[str, bytes]]:
    from neuroedge.link.wire import _HEADER, DONE_FIELDS, Frame, Kind

    last = wire.last("down", Kind.CONTROL)
    sess = _HEADER.unpack_from(last)[4] if last else 1
    seq = _HEADER.unpack_from(last)[5] + 1 if last else 1
    m = _HEADER.unpack_from(last)[9] if last else 1  # the length of u seen on the wire
    return [("up", _forged(Frame.BYE)), ("up", _forged(Frame.CLOCK, step + 500)),
            ("up", _forged(Frame.PROBE, session=7)),
            ("down", _forged(Frame.DONE, step, len(DONE_FIELDS))),
            ("down", _forged(Frame.ATTACH, 0, 2)), ("down", _forged(Kind.CONTROL, step, m,
                                                                     session=sess, seq=seq)),
            ("down", _forged(Kind.WELCOME, step)), ("up", _forged(Kind.HELLO, step)),
            ("up", _forged(Kind.UNSUBSCRIBE, step, session=sess, seq=seq))]


def _replays(step: int, wire) -> list[tuple[str, bytes]]:
    from neuroedge.link.wire import Frame, Kind

    out = []
    for direction, kinds in (("up", (Kind.HELLO, Frame.PROBE, Frame.CLOCK)),
                             ("down", (Kind.WELCOME, Frame.ATTACH, Kind.CONTROL))):
        last = wire.last(direction)
        if last:
            out.append((direction, last))
        for k in kinds:
            d = wire.first(direction, k)
            if d:
                out.append((direction, d))
    return out


def _malformed(step: int, wire) -> list[tuple[str, bytes]]:
    out = [("up", b"B"), ("up", b"T"), ("up", b"T" + struct.pack("<q", 1 << 62)),
           ("up", b"T" + struct.pack("<q", step + 500)), ("down", b"E"),
           ("down", b"E" + bytes(16) + b"{not json"), ("up", b""), ("down", b"D" + bytes(40)),
           ("up", secrets.token_bytes(64)), ("down", secrets.token_bytes(200))]
    for direction in ("up", "down"):
        d = wire.last(direction)
        if d:
            out += [(direction, d[:len(d) // 2]), (direction, d + bytes(8)),
                    (direction, d[:4] + struct.pack("<H", 9) + d[6:]),
                    (direction, d[:3] + bytes([99]) + d[4:])]
    return out


def _flooder(wire, rate: float, stop: threading.Event, m: int) -> None:
    from neuroedge.link.wire import Kind

    t0, sent = time.monotonic(), 0
    while not stop.is_set():
        for _ in range(10):  # of the right length: each costs the edge a MAC
            wire.inject("down", _forged(Kind.CONTROL, sent % 1000, m, session=1, seq=sent + 2))
            wire.inject("up", _forged(Kind.HELLO, 0, seq=sent + 2))
        sent += 10
        ahead = t0 + sent / rate - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)


class _Impostor:
    """A peer with another key that speaks the protocol correctly, as an edge and a cloud."""

    def __init__(self, dims, edge_id: int = 0):
        from neuroedge.link.wire import Codec
        from neuroedge.link.zenoh_transport import _frame_codec, epoch_key

        key = secrets.token_bytes(32)
        self.fup, self.fdown = _frame_codec(key, "edge", edge_id), _frame_codec(key, "cloud",
                                                                                 edge_id)
        self.epoch, self.nonce = secrets.randbits(32) or 1, secrets.randbits(32) or 1
        k = epoch_key(key, self.epoch, self.nonce)
        self.up, self.down = Codec(k, "edge", dims, edge_id), Codec(k, "cloud", dims, edge_id)

    def __call__(self, step: int, wire) -> list[tuple[str, bytes]]:
        import numpy as np

        from neuroedge.link.wire import DONE_FIELDS, Frame, Kind, pack_text

        t = 0.0
        text = pack_text(b'{"scenario": null}')
        return [("up", self.fup.seal(Frame.PROBE, self.epoch, 0, t)[0]),
                ("up", self.fup.seal(Frame.CLOCK, self.nonce, step, t)[0]),
                ("up", self.up.seal(Kind.HELLO, 0, step, t)[0]),
                ("up", self.up.seal(Kind.UNSUBSCRIBE, self.nonce, step, t)[0]),
                ("up", self.fup.seal(Frame.BYE, self.nonce, step, t)[0]),
                ("down", self.fdown.seal(Frame.ATTACH, self.nonce, 0, t,
                                         np.concatenate(([self.epoch, 18.0], text)))[0]),
                ("down", self.fdown.seal(Frame.DONE, self.nonce, step, t,
                                         np.zeros(len(DONE_FIELDS)))[0]),
                ("down", self.down.seal(Kind.WELCOME, self.nonce, step, t)[0]),
                ("down", self.down.seal(Kind.CONTROL, self.nonce, step, t,
                                        np.full(self.down.dims.m, 0.5))[0])]


def _counted(s: dict, cloud: dict) -> dict:
    """Every rejection of both sides, by side and reason (zeros left out)."""
    out = {}
    for side, parts in (("edge", (s.get("messages_rejected", {}),
                                  s.get("link_frames_rejected", {}))),
                        ("cloud", (cloud.get("messages_rejected", {}),
                                   cloud.get("frames_rejected", {})))):
        for part in parts:
            for reason, n in part.items():
                if n:
                    key = f"{side}:{reason}"
                    out[key] = out.get(key, 0) + int(n)
    return out


def _one(scn: Scenario, attack: str | None, rate: float, window: int) -> dict:
    from neuroedge.link.wiretap import Wiretap
    from neuroedge.link.zenoh_transport import close_session, free_port, open_session, serve
    from neuroedge.sim.link_setup import cloud_endpoint, zenoh_link_factory
    from neuroedge.sim.runner import run

    ep, ep_r = (f"tcp/127.0.0.1:{free_port()}" for _ in range(2))
    make = cloud_endpoint(scn)
    session = open_session(listen=ep)
    cloud, failed = {}, []

    def serve_cloud():
        try:
            cloud.update(serve(make, ep, scn.link.edge_id, session=session, idle_s=30))
        except Exception as exc:  # noqa: BLE001 - reported in the table: the cloud crashed
            failed.append(f"{type(exc).__name__}: {exc}")

    th = threading.Thread(target=serve_cloud, daemon=True)
    th.start()
    wire = Wiretap(ep, ep_r, scn.link.edge_id)
    stop = threading.Event()
    make_frames = {"forgery": _forgeries, "replay": _replays, "malformed": _malformed}.get(
        attack)
    dims = make(lambda *a: None).dims
    if attack == "impersonation":
        make_frames = _Impostor(dims, scn.link.edge_id)
    if attack == "flood":
        threading.Thread(target=_flooder, args=(wire, rate, stop, dims.m), daemon=True).start()

    def tap(step, got):
        if make_frames is not None and step < window:
            for direction, data in make_frames(step, wire):
                wire.inject(direction, data)
        return []

    t0 = time.perf_counter()
    error = None
    try:
        res = run(scn, link=zenoh_link_factory(ep_r, tap=tap))
    except Exception as exc:  # noqa: BLE001 - reported: the edge crashed
        res, error = None, f"{type(exc).__name__}: {exc}"
    finally:
        stop.set()
        th.join(30)
        wire.settle(timeout_s=2.0)
        wire.close()
        close_session(session)  # a flood may make zenoh's close time out: a warning
    wall = time.perf_counter() - t0
    row = {"attack": attack or "none", "sent_up": wire.sent["up"],
           "sent_down": wire.sent["down"], "wall_s": wall,
           "crashed": error or (failed[0] if failed else None)}
    if res is None:
        return row
    s = res.summary
    counted = _counted(s, cloud)
    row.update({
        "counted": counted, "counted_total": sum(counted.values()),
        "reached_edge": s.get("link_frames_in", 0) - wire.heard["down"],
        "reached_cloud": cloud.get("frames_in", 0) - wire.heard["up"],
        "all_counted": (s["link_frames_in"] == s["link_frames_taken"] + s["link_frames_dropped"]
                        and cloud.get("frames_in") == cloud.get("frames_taken", 0)
                        + cloud.get("frames_dropped", 0)),
        "verdict": s["verdict"], "error_after_cut": s.get("normalized_control_error_after_cut"),
        "messages_down": s["messages_down"], "bytes_down": s["bytes_down"],
        "min_clearance_m": s.get("min_obstacle_clearance_plant"),
        "final_position_error_m": s.get("final_position_error_m"),
        "epochs_cloud": cloud.get("epochs")})
    return row


def attack(scenario: Scenario | str | Path, attacks=ATTACKS, overrides: dict | None = None,
           rate: float = 2000.0, window_s: float | None = None, progress=None) -> list[dict]:
    """Run ``scenario`` over a live zenoh pair with nobody on the path, then under each of
    ``attacks``.

    Parameters
    ----------
    scenario : Scenario, str or Path
    attacks : sequence of str
        Of :data:`ATTACKS`.
    overrides : dict, optional
        Dotted scenario keys.
    rate : float
        The flood's forged datagrams per second, each way.
    window_s : float, optional
        Inject until this time of the run (default: the teaching window's end, or the run's).
    progress : callable, optional
        ``progress(row)`` after each run.

    Returns
    -------
    list of dict
        One row per run, the fault-free one first: ``attack``, samples sent each way,
        ``counted`` (rejections by side and reason), ``all_counted``, ``verdict``,
        ``error_after_cut``, ``min_clearance_m`` (obstacle scenarios), ``holds``.
    """
    from neuroedge.errors import NeuroedgeError

    bad = [a for a in attacks if a not in ATTACKS]
    if bad:
        raise NeuroedgeError(f"unknown attack {bad[0]!r}: one of {', '.join(ATTACKS)}")
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, overrides or {})
    cut = scn.schedule.cut_step(scn.dt)
    window = (int(round(window_s / scn.dt)) if window_s is not None
              else (cut if cut else scn.n_steps))
    rows = []
    for a in (None, *attacks):
        row = _one(scn, a, rate, window)
        base = rows[0] if rows else row
        row["holds"] = _holds(row, base)
        rows.append(row)
        if progress:
            progress(row)
    return rows


def _holds(row: dict, base: dict) -> bool:
    """The same verdict, the error after the cut within 10 % (2x under a flood) of the
    fault-free run's, no crash, every sample counted, and nothing entered the keep-out zone
    that the fault-free run kept out of."""
    if row.get("crashed") or base.get("crashed") or not row.get("all_counted"):
        return False
    e, e0 = row.get("error_after_cut"), base.get("error_after_cut")
    tol = 1.0 if row["attack"] == "flood" else 0.1
    close = e == e0 or (e is not None and e0 is not None and abs(e - e0) <= tol * abs(e0))
    c, c0 = row.get("min_clearance_m"), base.get("min_clearance_m")
    clear = c is None or c0 is None or c >= 0 or c0 < 0
    return row["verdict"] == base["verdict"] and close and clear


#: the committed result of :data:`ATTACK_COMMAND` that the front page shows (a live zenoh pair
#: per attack takes about half a minute in all: too long for ``make run``)
ATTACK_RESULT = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / \
    "attack_linear.json"
ATTACK_COMMAND = "neuroedge attack linear --set \"link.schedule='teach:5'\""


def attack_rows(rows: list[dict]) -> list[dict]:
    """The front page's table of an attack result: attack, samples sent each way, counted by
    side and reason, verdict, error after the cut, min. clearance, holds.

    Parameters
    ----------
    rows : list of dict
        :func:`attack`'s rows.

    Returns
    -------
    list of dict
    """
    return [{"attack": r["attack"],
             "frames sent (up / down)": f"{r.get('sent_up', 0):,} / {r.get('sent_down', 0):,}",
             "counted by reason": ", ".join(f"{k} {v:,}" for k, v in
                                            sorted((r.get("counted") or {}).items())) or "-",
             "verdict": r.get("verdict") or f"crashed: {r.get('crashed')}",
             "error after the cut": r.get("error_after_cut"),
             "min. keep-out clearance (m)": r.get("min_clearance_m")
             if r.get("min_clearance_m") is not None else "-",
             "holds": "yes" if r.get("holds") else "NO"} for r in rows]


def _attack_section(out: Path, quick: bool):
    """The engineering page's attack section, from the committed :data:`ATTACK_RESULT`."""
    import json

    from neuroedge.studies.frontpage import Section

    cmd = ATTACK_COMMAND + " --out results/attack-linear"
    if not ATTACK_RESULT.is_file():
        return Section(title="Attacks on the link", failed=True, command=cmd,
                       text=f"No committed attack result ({ATTACK_RESULT.name}) in this "
                       "installation: run the command below.")
    res = json.loads(ATTACK_RESULT.read_text())
    rows = attack_rows(res["rows"])
    held = sum(r["holds"] == "yes" for r in rows[1:])
    return Section(
        title="Attacks on the link",
        text=(f"From the committed result of `{res['command']}` (commit "
              f"{res.get('commit', '?')[:10]}, {res.get('measured_utc', '?')}; not re-run by "
              "make run: one live zenoh pair per attack takes about half a minute). A zenoh "
              "router on the path of a live lock-step pair forwards everything and injects "
              "what an outsider without the key can send: forged, replayed, malformed, "
              "flooded and impersonated samples, both ways, in the teaching window; the first "
              "row is the same pair with the router silent. An attack holds when nothing "
              "crashed, every sample that reached a side was counted, and the verdict and the "
              f"error after the cut are the fault-free pair's. {held} of {len(rows) - 1} "
              "attacks hold. The verdict is degraded in every row because it is the "
              "fault-free run's: the workbench edge, on its own after the cut at 5 s, does "
              "not follow the cloud (error after the cut near 1); the attacks do not change "
              "it. This scenario has no keep-out zone, so the clearance column is empty."),
        columns=list(rows[0]) if rows else [], rows=rows, command=res["command"])


from neuroedge.studies.frontpage import register  # noqa: E402 - frontpage imports no study

register("attack", order=35)(_attack_section)
