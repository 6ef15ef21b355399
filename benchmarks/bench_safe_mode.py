"""The safe modes against recoverable and unrecoverable upsets, 10 seeds each.

    .venv/bin/python benchmarks/bench_safe_mode.py [--seeds 10]

* the kicked inverted pendulum of ``tests/kicked_pendulum.py`` (|u| <= 4.2 saturated, kicked
  by 0.25 rad at 5 s of a 15 s run, ``network.config = "auto"``, ``handover:3``), the default
  monitor, under each safe mode (``linear``, ``zero``, ``hold``) and with the monitor off:
  how many seeds recover (run to the end, every state within the verdict's band of the origin
  over the last second), diverge, and what the fallback did;
* the zoo's cart-pole with ``handover:8`` of a 20 s run under ``linear`` and ``zero``: the
  verdicts, and how many seeds diverge.

Writes benchmarks/results/bench_safe_mode.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))  # the kicked pendulum


def pendulum(seeds: int) -> dict:
    from kicked_pendulum import recovered, run_kicked

    out = {}
    for label, ov in (("linear", {}), ("zero", {"safety__safe_mode": "zero"}),
                      ("hold", {"safety__safe_mode": "hold"}),
                      ("monitor off", {"safety__monitor": False})):
        rows = []
        for seed in range(seeds):
            res = run_kicked(seed, **ov)
            s = res.summary
            rows.append({"seed": seed, "verdict": s["verdict"], "recovered": recovered(res),
                         "ended_at_s": s["ended_at_s"],
                         "fallback_entries": s.get("fallback_entries"),
                         "fallback_steps": s.get("fallback_steps"),
                         "fallback_returns": s.get("fallback_returns"),
                         "fallback_energy_pJ": s.get("fallback_energy_pJ"),
                         "energy_pJ": s["energy_pJ"]})
        out[label] = {"recovered": sum(r["recovered"] for r in rows),
                      "verdicts": dict(Counter(r["verdict"] for r in rows)), "runs": rows}
        print("pendulum", label, out[label]["recovered"], "/", seeds, out[label]["verdicts"],
              flush=True)
    return out


def cartpole(seeds: int) -> dict:
    from neuroedge.studies.zoo import run_plant

    out = {}
    for mode in ("linear", "zero"):
        rows = [run_plant("cartpole", seed, {"simulation.duration": 20.0,
                                             "link.schedule": "handover:8",
                                             "safety.safe_mode": mode})
                for seed in range(seeds)]
        out[mode] = {"verdicts": dict(Counter(r["verdict"] for r in rows)),
                     "runs": [{k: r[k] for k in ("seed", "verdict", "verdict_reasons")}
                              for r in rows]}
        print("cartpole", mode, out[mode]["verdicts"], flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    a = ap.parse_args()
    warnings.simplefilter("ignore")
    res = {"seeds": a.seeds, "kicked_pendulum": pendulum(a.seeds),
           "cartpole_handover8_20s": cartpole(a.seeds)}
    path = HERE / "results" / "bench_safe_mode.json"
    path.write_text(json.dumps(res, indent=1) + "\n")
    print(path)


if __name__ == "__main__":
    main()
