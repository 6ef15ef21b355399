"""The edge's timing under a flood of forged datagrams, against the same run without it.

    .venv/bin/python benchmarks/bench_link_flood.py [SCENARIO] [--rate N] [--seconds S]
        [--repeat K] [--json FILE]

Starts ``neuroedge cloud serve SCENARIO`` as a child process, a zenoh router on the path
between the edge and the cloud (:class:`~neuroedge.link.wiretap.Wiretap`, in a child process
of its own so that its sending does not compete with the edge for this interpreter), and runs
the edge in this process in real time (``--realtime``: one control step per dt of wall
clock). With ``--rate N`` the router publishes N forged datagrams per second on the edge's
down key: CONTROL datagrams of the documented layout, this edge's id, the right length and
plausible sequence numbers, with a made-up tag, so that each one costs the edge the whole
check up to the MAC. The same run without the flood (the router on the path, silent) is run
side by side, alternately, ``--repeat`` times each; the table gives the wall-clock latency of u
(p50, p99), overruns, the datagrams counted as traffic and rejected, and the error after the
cut. Measure on an otherwise idle machine for absolute numbers; the ratio is what this reports.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import subprocess
import sys
import time

import neuroedge as ne
from neuroedge.cli.link_cmd import free_port, start_cloud_process
from neuroedge.config.scenario import load_scenario
from neuroedge.sim.link_setup import zenoh_link_factory


def flood(cloud_ep: str, router_ep: str, rate: float) -> None:
    """The router's child process: forward, and publish ``rate`` forged datagrams/s down."""
    from neuroedge.link.wire import _HEADER, MAGIC, VERSION, Kind
    from neuroedge.link.wiretap import Wiretap

    tap = Wiretap(cloud_ep, router_ep)
    print("ready", flush=True)
    pub = tap.pubs["down"]
    seq, batch, t0, sent = 1, 20, time.monotonic(), 0
    while True:
        if rate <= 0:
            time.sleep(0.1)
            continue
        for _ in range(batch):
            seq += 1
            head = _HEADER.pack(MAGIC, VERSION, Kind.CONTROL, 0, 1, seq, 0, seq % 1000,
                                0.0, 1)
            pub.put(head + bytes(8) + secrets.token_bytes(16))
        sent += batch
        ahead = t0 + sent / rate - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)


def one_run(scenario: str, overrides: dict, rate: float) -> dict:
    ep, ep_r = (f"tcp/127.0.0.1:{free_port()}" for _ in range(2))
    cloud = start_cloud_process(scenario, ep, overrides, idle=30.0, extra=["--realtime"])
    router = subprocess.Popen([sys.executable, __file__, "--flooder", ep, ep_r, str(rate)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert "ready" in router.stdout.readline()
        time.sleep(0.5)  # the flood is on before the edge starts
        res = ne.run(load_scenario(scenario, overrides),
                     link=zenoh_link_factory(ep_r, realtime=True))
    finally:
        for p in (router, cloud):
            p.kill()
            p.wait(timeout=10)
    s = res.summary
    return {"rate": rate, "p50_ms": 1e3 * s["u_wall_latency_p50_s"],
            "p99_ms": 1e3 * s["u_wall_latency_p99_s"], "overruns": s["realtime_overruns"],
            "steps": s["realtime_steps"], "messages_down": s["messages_down"],
            "rejected": sum(s["messages_rejected"].values()),
            "frames_in": s["link_frames_in"],
            "error_after_cut": s["normalized_control_error_after_cut"],
            "verdict": s["verdict"]}


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--flooder":
        flood(sys.argv[2], sys.argv[3], float(sys.argv[4]))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario", nargs="?", default="linear-autonomy")
    ap.add_argument("--rate", type=float, default=10_000.0)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    os.environ.setdefault("NEUROEDGE_LINK_KEY", secrets.token_hex(32))
    ov = {"simulation.duration": a.seconds, "link.schedule": f"teach:{a.seconds / 2:g}",
          "network.k_anneal": [a.seconds / 4, a.seconds / 2]}
    rows = []
    for _ in range(a.repeat):
        for rate in (0.0, a.rate):
            rows.append(one_run(a.scenario, ov, rate))
            r = rows[-1]
            print(f"rate {r['rate']:>7.0f}/s  u latency p50 {r['p50_ms']:6.2f} ms  p99 "
                  f"{r['p99_ms']:6.2f} ms  overruns {r['overruns']:3d}/{r['steps']}  "
                  f"messages_down {r['messages_down']}  rejected {r['rejected']}  "
                  f"frames in {r['frames_in']}  error after cut {r['error_after_cut']:.3f}  "
                  f"{r['verdict']}", flush=True)
    base = [r["p99_ms"] for r in rows if r["rate"] == 0]
    hit = [r["p99_ms"] for r in rows if r["rate"] > 0]
    ratio = (sum(hit) / len(hit)) / (sum(base) / len(base))
    print(f"p99 under the flood / fault-free: {ratio:.2f} (mean of {a.repeat} each)")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "p99_ratio": ratio}, f, indent=1)


if __name__ == "__main__":
    main()
