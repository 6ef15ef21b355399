"""One cloud process serving 16 edge processes at once over zenoh on loopback.

    .venv/bin/python benchmarks/bench_16_edges.py [--edges 16] [--scenario linear]

Every edge has its own key (a file), its own plant instance and seed (``network.seed = i``,
``link.edge_id = i``) and streams the teacher at every step (``link.schedule = always``). The
cloud (``neuroedge cloud serve --edges N``) reports the datagrams it handled and its CPU time;
from those: messages per second, cloud CPU time per edge and step, and how many edges one
cloud core could serve at 100 Hz. Every child process is killed at the end.
"""

from __future__ import annotations

import argparse
import json
import secrets
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from neuroedge.cli.link_cmd import free_port

ENTRY = "from neuroedge.cli.main import entry; entry()"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--edges", type=int, default=16)
    ap.add_argument("--scenario", default="linear")
    a = ap.parse_args()
    sets = ["--set", "link.schedule=always"]
    procs = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for i in range(a.edges):
            (tmp / f"edge-{i}.key").write_text(secrets.token_hex(32))
            (tmp / f"edge-{i}.key").chmod(0o600)  # a key file readable by others is refused
        ep = f"tcp/127.0.0.1:{free_port()}"
        report = tmp / "cloud.json"
        try:
            cloud = subprocess.Popen(
                [sys.executable, "-c", ENTRY, "cloud", "serve", a.scenario, "--listen", ep,
                 "--edges", str(a.edges), "--key-dir", str(tmp), "--report", str(report),
                 "--idle", "120", *sets], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                text=True)
            procs.append(cloud)
            line = cloud.stdout.readline()
            assert "serving" in line, line
            t0 = time.perf_counter()
            for i in range(a.edges):
                procs.append(subprocess.Popen(
                    [sys.executable, "-c", ENTRY, "edge", "run", a.scenario, "--connect", ep,
                     "--key-file", str(tmp / f"edge-{i}.key"), "--set", f"network.seed={i}",
                     "--set", f"link.edge_id={i}", *sets, "--out", str(tmp / f"e{i}")],
                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
            rcs = [p.wait(timeout=900) for p in procs[1:]]
            wall = time.perf_counter() - t0
            cloud.wait(timeout=60)
        finally:
            for p in procs:
                if p.poll() is None:
                    p.kill()
                    p.wait()
        sums = [json.loads((tmp / f"e{i}" / "summary.json").read_text())
                for i in range(a.edges) if (tmp / f"e{i}" / "summary.json").exists()]
        rep = json.loads(report.read_text())
    done = sum(rc == 0 for rc in rcs)
    msgs = sum(s["messages_up"] + s["messages_down"] for s in sums)
    steps = sum(rep["steps"].values())
    run_steps = sum(s["steps"] for s in sums)
    cpu_frame = rep["cpu_s"] / max(steps, 1)
    cpu_step = rep["cpu_s"] / max(run_steps, 1)
    print(f"{a.edges} edges of {a.scenario} (link.schedule = always), one cloud process")
    print(f"  completed: {done} / {a.edges} (exit 0), summaries: {len(sums)}, verdicts: "
          f"{sorted({s['verdict'] for s in sums})}")
    print(f"  wall time {wall:.1f} s; messages (both ways, all edges) {msgs:,}: "
          f"{msgs / wall:,.0f} per second")
    print(f"  cloud CPU {rep['cpu_s']:.2f} s over {rep['wall_s']:.1f} s; {steps:,} clock frames "
          f"answered: {cpu_frame * 1e6:.0f} us per edge and step (clock frame)")
    print(f"  per manoeuvre step: {cpu_step * 1e6:.0f} us per edge and step -> one cloud core "
          f"at 100 Hz: about {1 / (cpu_step * 100):.0f} edges (lock-step clock frames "
          f"included; paper estimate)")
    print(f"  median normalized control error: "
          f"{sorted(s['normalized_control_error'] for s in sums)[len(sums) // 2]:.4f}")


if __name__ == "__main__":
    main()
