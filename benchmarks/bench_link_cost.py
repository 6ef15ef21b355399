"""The protocol's cost per message: the codec alone, and the link's share of a run.

    .venv/bin/python benchmarks/bench_link_cost.py [--scenario rendezvous] [--runs 3]

Prints the process time of one seal + open of a 3-float CONTROL (the codec: header, HMAC-SHA256
tag, every check) and, over a whole run of SCENARIO, the process time spent inside the link's
calls (protocol state machines, codec, fault channels), per message sent. Process time, not
wall time: on a shared machine wall time measures the neighbours.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import neuroedge as ne
from neuroedge.link import InProcessLink
from neuroedge.link.wire import Codec, Dims, Kind

CALLS = ("stream", "request", "subscribe", "unsubscribe", "exchange", "rehearsal", "open",
         "close", "discard", "configuration", "readiness_check")


def codec_us(n: int = 20_000) -> float:
    key = bytes(range(32))
    dims = Dims(nx=6, m=3, u_max=100.0)
    tx, rx = Codec(key, "cloud", dims), Codec(key, "edge", dims)
    u = np.array([0.1, -0.2, 0.3])
    t0 = time.process_time()
    for i in range(n):
        d, _ = tx.seal(Kind.CONTROL, 7, i, i * 0.01, u, ack=3)
        if rx.open(d, i * 0.01, 7) is None:
            raise SystemExit("the codec rejected a valid message")
    return (time.process_time() - t0) / n * 1e6


def link_share(scenario: str) -> tuple[float, float, int]:
    spent = {"t": 0.0}

    def make_link(cloud, faults, seed):
        lk = InProcessLink(cloud, faults, seed=seed)
        for name in CALLS:
            f = getattr(lk, name)

            def timed(*a, _f=f, **k):
                t = time.process_time()
                try:
                    return _f(*a, **k)
                finally:
                    spent["t"] += time.process_time() - t
            setattr(lk, name, timed)
        return lk

    t0 = time.process_time()
    s = ne.run(scenario, link=make_link).summary
    return time.process_time() - t0, spent["t"], s["messages_up"] + s["messages_down"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="rendezvous")
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    ne.run(a.scenario)  # compile and warm up
    c = min(codec_us() for _ in range(3))
    print(f"codec: seal + open of a 3-float CONTROL: {c:.1f} us (min of 3)")
    runs = [link_share(a.scenario) for _ in range(a.runs)]
    tot = statistics.median(r[0] for r in runs)
    lk = statistics.median(r[1] for r in runs)
    n = runs[0][2]
    print(f"{a.scenario}: run {tot:.3f} s of process time, {lk:.3f} s of it in the link: "
          f"{lk / n * 1e6:.1f} us per message ({n} messages; median of {a.runs} runs)")


if __name__ == "__main__":
    main()
