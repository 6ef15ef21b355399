"""The cloud killed (``kill -9``) mid-run and restarted: the edge finishes over zenoh.

    .venv/bin/python benchmarks/bench_cloud_killed.py [SCENARIO] [--at FRACTION] [--down S]

Starts ``neuroedge cloud serve SCENARIO`` as a child process on a free loopback port, runs the
edge in this process over zenoh (lock-step), kills the cloud with SIGKILL when the edge's clock
reaches FRACTION (default 0.3) of the teaching window (the part of the run that needs the
cloud), starts a new cloud on the same endpoint DOWN seconds (wall clock) later, and prints the
edge's summary: the link-lost periods, the re-synchronisation, the final errors. Every child is
killed at the end.
"""

from __future__ import annotations

import argparse
import os
import secrets
import subprocess
import threading
import time

import neuroedge as ne
from neuroedge.cli.link_cmd import free_port, start_cloud_process
from neuroedge.config.scenario import load_scenario
from neuroedge.sim.link_setup import zenoh_link_factory


def start_cloud(scenario: str, ep: str, env: dict) -> subprocess.Popen:
    return start_cloud_process(scenario, ep, env=env, idle=60.0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario", nargs="?", default="rendezvous-autonomy")
    ap.add_argument("--at", type=float, default=0.3)
    ap.add_argument("--down", type=float, default=2.0)
    a = ap.parse_args()
    os.environ.setdefault("NEUROEDGE_LINK_KEY", secrets.token_hex(32))
    env = dict(os.environ)
    scn = load_scenario(a.scenario)
    cut = scn.schedule.cut_step(scn.dt) or scn.n_steps
    kill_step = int(a.at * cut)
    ep = f"tcp/127.0.0.1:{free_port()}"
    clouds = [start_cloud(a.scenario, ep, env)]
    state = {"killed_at": None, "restarted_at": None}

    def restart():
        time.sleep(a.down)
        clouds.append(start_cloud(a.scenario, ep, env))
        state["restarted_at"] = time.perf_counter()

    def tap(step, got):
        if state["killed_at"] is None and step >= kill_step:
            clouds[0].kill()  # SIGKILL
            clouds[0].wait()
            state["killed_at"] = time.perf_counter()
            state["kill_step"] = step
            threading.Thread(target=restart, daemon=True).start()
        return []

    t0 = time.perf_counter()
    try:
        res = ne.run(scn, link=zenoh_link_factory(ep, tap=tap))
    finally:
        for c in clouds:
            if c.poll() is None:
                c.kill()
                c.wait()
    s = res.summary
    print(f"{a.scenario}: cloud killed at t = {state['kill_step'] * scn.dt:.2f} s "
          f"(step {state['kill_step']}, {a.at:.0%} of the {cut * scn.dt:g} s teaching window), "
          f"restarted {a.down:g} s (wall) later; edge wall time {time.perf_counter() - t0:.1f} s")
    for k in ("link_lost_events", "link_lost_periods", "link_lost_s", "link_handshakes",
              "link_retries", "cloud_silent_steps", "messages_rejected", "taught_fraction",
              "normalized_control_error_after_cut", "final_position_error_m",
              "final_position_error_cloud_m", "verdict", "verdict_reasons"):
        if k in s:
            print(f"  {k}: {s[k]}")


if __name__ == "__main__":
    main()
