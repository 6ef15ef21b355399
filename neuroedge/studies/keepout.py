"""Faults and safety together: the link's faults on the obstacle scenarios, the edge shield on.

Each row is one fault setting (random loss, latency, an outage window, the cloud killed and
restarted) on one obstacle scenario over several seeds, run through :func:`neuroedge.run` with
``--set``-style overrides (``link.loss``, ``link.latency_steps``, ``link.outages``,
``shield.enabled``; the cloud's CBF-QP in closed form, ``controller.solver = "closed-form"``,
the same QP as OSQP's to its 1e-9 tolerance) or, for the killed cloud, the link of
:func:`cloud_killed_link` (an in-process cloud restart, :class:`CloudKilled`). A row reports
``keepout_entered_plant`` (any seed), ``min_obstacle_clearance_plant`` (minimum over seeds:
distance to the centre minus the radius, negative = entered), the final position error (median
and worst) and a verdict:

* ``keepout-entered``: some seed entered a keep-out sphere;
* ``target-missed``: some seed ended farther than ``target_m`` from the target while the link
  was up at least half of the run (the requirement), or ``target-missed (link down > half)``
  when it was not;
* ``ok``: otherwise.

``python -m neuroedge.studies.keepout --seeds 3 --out results/keepout`` writes
``keepout.json`` (every run) and ``keepout_rows.json`` (the table).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from neuroedge.config.scenario import load_scenario
from neuroedge.control.sensor import ObstacleSensor, SensorParams
from neuroedge.control.shield import EdgeShield, ShieldParams
from neuroedge.energy import EnergyModel
from neuroedge.errors import NeuroedgeError
from neuroedge.link import InProcessLink
from neuroedge.link.base import inherit_docs
from neuroedge.link.protocol import CloudEndpoint
from neuroedge.link.transport import Transport
from neuroedge.sim.assembly import build_controller, build_obstacles, build_plant
from neuroedge.sim.runner import run
from neuroedge.studies.frontpage import Section, register

CLOUD_KILLED = "cloud_killed"
"""Fault key of the grid (not a scenario key): ``(t_kill, t_back)`` s, see :class:`CloudKilled`."""

FAULTS = (
    ("none", {}),
    ("loss 0.1", {"link.loss": 0.1}),
    ("loss 0.3", {"link.loss": 0.3}),
    ("loss 0.5", {"link.loss": 0.5}),
    ("latency 5", {"link.latency_steps": 5}),
    ("latency 50", {"link.latency_steps": 50}),
    ("outage [20,40]", {"link.outages": [[20.0, 40.0]]}),
    ("outage [10,70]", {"link.outages": [[10.0, 70.0]]}),
    ("cloud killed [25,30]", {CLOUD_KILLED: (25.0, 30.0)}),
)
"""The fault settings of the grid: one factor at a time (label, overrides)."""

SCENARIOS = ("rendezvous-static", "rendezvous-moving")
KEYS = ("verdict", "keepout_entered_plant", "min_obstacle_clearance_plant",
        "min_obstacle_distance_plant", "keepout_radius", "final_position_error_m",
        "link_duty_cycle", "shield_interventions", "shield_energy_pJ", "energy_pJ",
        "messages_lost", "link_lost_events", "link_lost_periods", "link_handshakes", "wall_s")


@inherit_docs
class CloudKilled(Transport):
    """The in-process cloud killed at ``t_kill`` and a new one started at ``t_back``.

    Wraps the :class:`~neuroedge.link.transport.InProcessTransport` of an
    :class:`~neuroedge.link.InProcessLink`. From ``t_kill`` the cloud's endpoint is gone:
    datagrams sent up are lost on arrival and nothing is sent down (datagrams already in
    flight still arrive). At ``t_back`` a fresh :class:`~neuroedge.link.protocol.CloudEndpoint`
    takes over, as a restarted ``neuroedge cloud serve`` would: the same key and the same
    scenario (so the same :class:`~neuroedge.link.cloud.CloudService`: model, reference,
    rehearsal table), and none of the old session state (a new session id, empty replay
    window, no stream, no queue). The edge's own protocol state machine has to notice the
    silence, declare the link lost and open a new session, as over zenoh
    (``benchmarks/bench_cloud_killed.py``), without the wall-clock waits.

    Parameters
    ----------
    inner : InProcessTransport
    t_kill, t_back : float
        Times (s) of the kill and of the restart, ``t_back >= t_kill``.
    dt : float
        Control period (s).
    session : int
        Session id of the restarted cloud.
    """

    def __init__(self, inner, t_kill: float, t_back: float, dt: float, session: int):
        self.inner = inner
        self.stats, self.log, self.up, self.down = inner.stats, inner.log, inner.up, inner.down
        self.kill_step = int(np.ceil(t_kill / dt - 1e-9))
        self.back_step = int(np.ceil(t_back / dt - 1e-9))
        self.session = int(session) or 1
        self.state = "up"  # up -> dead -> restarted

    def send_up(self, data, step, kind, seq):
        self.inner.send_up(data, step, kind, seq)

    def pump(self, step):
        if self.state == "up" and step >= self.kill_step:
            self.state = "dead"
        if self.state == "dead" and step >= self.back_step:
            old = self.inner.cloud
            self.inner.cloud = CloudEndpoint(
                old.codec.key, old.dims, old.params, old.dt, old.service, self.down.offer,
                rehearsal=old.rehearsal, session=self.session)
            self.state = "restarted"
        if self.state == "dead":
            lost = self.up.due(step)  # arrive at a dead process
            return self.down.due(step), len(lost)
        return self.inner.pump(step)

    def next_event(self, step):
        if self.state != "dead":
            nxt = self.inner.next_event(step)
            return min(nxt, max(self.kill_step, step)) if self.state == "up" else nxt
        nxt = self.back_step
        for ch in (self.up, self.down):
            a = ch.next_arrival()
            if a is not None:
                nxt = min(nxt, a)
        return max(nxt, step)

    def close(self):
        self.inner.close()


def cloud_killed_link(t_kill: float, t_back: float):
    """A link factory for :func:`~neuroedge.sim.runner.run` whose cloud is killed at
    ``t_kill`` and restarted at ``t_back`` (:class:`CloudKilled`).

    Parameters
    ----------
    t_kill, t_back : float
        Seconds.

    Returns
    -------
    callable
        ``factory(cloud, faults, seed) -> InProcessLink``.
    """
    if not t_back >= t_kill:
        raise NeuroedgeError(f"the cloud must come back after it is killed, got "
                             f"[{t_kill}, {t_back}]")

    def factory(cloud, faults, seed):
        lk = InProcessLink(cloud, faults, seed=seed)
        lk.transport = CloudKilled(lk.transport, t_kill, t_back, cloud.dt,
                                   session=(seed * 2654435761 + 7) & 0xFFFFFFFF)
        return lk

    return factory


def link_up_fraction(overrides: dict, duration: float) -> float:
    """Fraction of the run the link is up: 1 - loss, minus the outage windows.

    Parameters
    ----------
    overrides : dict
        The fault overrides of the row.
    duration : float
        Run length (s).

    Returns
    -------
    float
    """
    up = 1.0 - float(overrides.get("link.loss", 0.0))
    windows = list(overrides.get("link.outages", []))
    if CLOUD_KILLED in overrides:
        windows.append(overrides[CLOUD_KILLED])
    down = sum(min(t1, duration) - max(t0, 0.0) for t0, t1 in windows)
    return up * (1.0 - down / duration)


def grid(scenarios=SCENARIOS, faults=FAULTS, seeds=10, *, shield: bool = True,
         cloud: str = "measured", progress=None, sink=None) -> list[dict]:
    """Run every scenario x fault x seed; one record per run.

    Parameters
    ----------
    scenarios : sequence of str
        Obstacle scenarios.
    faults : sequence of (label, overrides)
        Fault settings.
    seeds : int or sequence of int
        Seeds (``network.seed``: network, link faults and sensor noise).
    shield : bool
        Edge shield on.
    cloud : {"measured", "model"}
        Where the cloud's u comes from (``simulation.cloud``): ``measured`` closes the cloud's
        loop on the state the edge sends up, ``model`` streams the cloud's own open-loop plan.
    progress : callable, optional
        ``progress(done, total, label)``.
    sink : callable, optional
        ``sink(record)`` after each run (e.g. to keep partial results on disk).

    Returns
    -------
    list of dict
    """
    seed_list = list(range(seeds)) if isinstance(seeds, int) else list(seeds)
    total = len(scenarios) * len(faults) * len(seed_list)
    out, done = [], 0
    # seed by seed over the whole grid: a grid stopped early has every row on as many seeds
    for seed in seed_list:
        for name in scenarios:
            for label, fov in faults:
                ov = {**fov, "network.seed": seed, "simulation.cloud": cloud,
                      "controller.solver": "closed-form"}
                killed = ov.pop(CLOUD_KILLED, None)
                ov["shield.enabled"] = bool(shield)  # the scenarios' default is on
                s = run(name, overrides=ov, compare_free=False,
                        link=None if killed is None else cloud_killed_link(*killed)).summary
                rec = {"scenario": name, "fault": label, "seed": seed, "shield": shield,
                       "cloud": cloud, "link_up_fraction": link_up_fraction(fov, 360.0)}
                for k in KEYS:
                    v = s.get(k, float("nan"))
                    rec[k] = v.item() if isinstance(v, np.generic) else v
                out.append(rec)
                if sink:
                    sink(rec)
                done += 1
                if progress:
                    progress(done, total, f"{name} {label} seed {seed}")
    return out


def rows(records: list[dict], target_m: float = 1.0) -> list[dict]:
    """The table: one row per scenario, fault, shield and cloud, over its seeds.

    Parameters
    ----------
    records : list of dict
        From :func:`grid`.
    target_m : float
        Final position error allowed (m).

    Returns
    -------
    list of dict
    """
    groups: dict[tuple, list] = {}
    for r in records:
        groups.setdefault((r["scenario"], r["fault"], r["shield"], r["cloud"]), []).append(r)
    table = []
    for (name, fault, shield, cloud), rs in groups.items():
        fin = np.array([r["final_position_error_m"] for r in rs], dtype=float)
        clear = np.array([r["min_obstacle_clearance_plant"] for r in rs], dtype=float)
        entered = any(bool(r["keepout_entered_plant"]) for r in rs)
        up = rs[0]["link_up_fraction"]
        missed = int(np.sum(~(fin <= target_m)))
        if entered:
            verdict = "keepout-entered"
        elif missed:
            verdict = ("target-missed" if up >= 0.5 else "target-missed (link down > half)")
        else:
            verdict = "ok"
        table.append({
            "scenario": name, "fault": fault, "shield": shield, "cloud": cloud,
            "seeds": len(rs), "link_up_fraction": up,
            "keepout_entered_plant": entered,
            "keepout_entered_seeds": sum(bool(r["keepout_entered_plant"]) for r in rs),
            "min_obstacle_clearance_plant_min": float(np.min(clear)),
            "min_obstacle_clearance_plant_median": float(np.median(clear)),
            "final_position_error_m_median": float(np.median(fin)),
            "final_position_error_m_worst": float(np.max(fin)),
            "target_missed_seeds": missed,
            "shield_interventions_median": float(np.median(
                [r["shield_interventions"] for r in rs])) if shield else 0.0,
            "shield_energy_pJ_median": float(np.median(
                [r["shield_energy_pJ"] for r in rs])) if shield else 0.0,
            "link_duty_cycle_median": float(np.median([r["link_duty_cycle"] for r in rs])),
            "run_verdicts": sorted({r["verdict"] for r in rs}),
            "verdict": verdict,
        })
    return table


def blind_edge(scenario: str, method: str | None, duration: float = 100.0, seed: int = 0):
    """An obstacle-blind edge through the shield, on a scenario's plant and obstacle.

    The edge's output is the nominal LQR ``u = -K x`` (what a state network learns when it
    never sees the obstacle: the worst case for the shield), held on the plant each step;
    the shield (``method``; None: no shield) filters it with the scenario's sensor.

    Parameters
    ----------
    scenario : str
        An obstacle scenario.
    method : {"projection", "osqp"} or None
    duration : float
        Seconds flown.
    seed : int
        Sensor noise seed.

    Returns
    -------
    dict
        ``t``, ``clearance`` (m), and the shield's counters (``shield_*``).
    """
    scn = load_scenario(scenario)
    plant = build_plant(scn.plant, scn.dt)
    obstacles = build_obstacles(scn.obstacles, plant)
    lqr = build_controller(scn.controller, plant, obstacles).nominal  # the cloud's LQR
    sensor = ObstacleSensor(scn.sensor or SensorParams(), obstacles, scn.dt, seed)
    shield = (EdgeShield(ShieldParams(method=method), plant.A, plant.B, scn.dt)
              if method else None)
    steps = int(round(duration / scn.dt))
    clear = np.empty(steps + 1)
    for k in range(steps + 1):
        x = plant.state
        t = k * scn.dt
        clear[k] = min(ob.distance(x[:3], t) - ob.radius for ob in obstacles)
        if k == steps:
            break
        sensor.update(k, x)
        u = lqr(x, t)
        if shield is not None:
            u = shield(x, t, u, sensor.active_tracks())
        plant.step(u)
    out = {"t": np.arange(steps + 1) * scn.dt, "clearance": clear}
    if shield is not None:
        out.update(shield.summary(scn.energy if scn.energy else EnergyModel()))
    return out


@register("edge-safety", order=30)
def frontpage_section(out: Path, quick: bool) -> Section:
    """The front page's edge-safety section: the obstacle-blind edge with and without the
    shield on both obstacle scenarios (table and clearance figure, a few seconds).

    Parameters
    ----------
    out : Path
        Folder of the section.
    quick : bool
        Unused: the section is quick either way.

    Returns
    -------
    Section
    """
    from neuroedge.report.safety_figures import clearance_figure

    rows_, traces = [], {}
    blind_edge(SCENARIOS[0], "projection")  # the shield compiled (or loaded) before its wall
    # is shown (a fresh install's first report: 1.03 s against 0.04 s)
    for name in SCENARIOS:
        traces[name] = {}
        for method in (None, "projection"):
            r = blind_edge(name, method)
            label = method or "no shield"
            traces[name][label] = (r["t"], r["clearance"])
            rows_.append({
                "scenario": name, "shield": label,
                "min clearance (m)": f"{r['clearance'].min():.2f}",
                "entered": "yes" if r["clearance"].min() < 0 else "no",
                "interventions": r.get("shield_interventions", 0),
                "shield energy (pJ)": f"{r.get('shield_energy_pJ', 0.0):.3g}",
                "shield wall (s)": f"{r.get('shield_wall_s', 0.0):.2f}",
            })
    fig = clearance_figure(traces, Path(out) / "edge_safety.png")
    return Section(
        title="Edge safety: a shield on the edge's own output",
        text=("The edge measures obstacle-relative position and velocity (50 m range, 10 Hz, "
              "0.05 m / 0.01 m/s noise) and filters its own output through a control-barrier "
              "projection (closed form, one sphere; the same CBF-QP with OSQP is the option "
              "shield.method = \"osqp\"). Here the edge "
              "output is obstacle-blind (the nominal LQR u, what a network that never sees the "
              "obstacle learns) flown 100 s on each obstacle scenario, one run per row (sensor "
              "noise seed 0): without the shield it enters the keep-out sphere, with it it "
              "does not. The spiking network itself with the shield, 10 seeds each, link cut "
              "before the obstacle (about 3-6 minutes per scenario here; the table is in "
              "docs/safety.md): `neuroedge autonomy rendezvous-static --cut 20 --seeds 10 "
              "--design rehearsal --no-nengo` and `neuroedge autonomy rendezvous-moving --cut "
              "15 --seeds 10 --design rehearsal --no-nengo`; the faults grid with the shield, "
              "10 seeds: `python -m neuroedge.studies.keepout --seeds 10`."),
        columns=["scenario", "shield", "min clearance (m)", "entered", "interventions",
                 "shield energy (pJ)", "shield wall (s)"],
        rows=rows_,
        figures={"clearance to the keep-out sphere, obstacle-blind edge (red: inside)": fig},
        command="python -c \"from neuroedge.studies.keepout import blind_edge; [print(s, m, "
                "blind_edge(s, m)['clearance'].min()) for s in ('rendezvous-static', "
                "'rendezvous-moving') for m in (None, 'projection')]\" (this table); the "
                "spiking network with the shield: neuroedge autonomy rendezvous-static --cut 20 "
                "--seeds 10 --design rehearsal --no-nengo, python -m neuroedge.studies.keepout "
                "--seeds 10",
    )


def main(argv=None) -> int:
    """``python -m neuroedge.studies.keepout``: run the grid, write the JSON files.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments.

    Returns
    -------
    int
        0 if no row entered a keep-out sphere, else 1.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--cloud", default="measured", choices=("measured", "model"))
    ap.add_argument("--no-shield", action="store_true")
    ap.add_argument("--scenario", action="append", default=None)
    ap.add_argument("--out", type=Path, default=Path("results/keepout"))
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    partial = a.out / "keepout.partial.json"
    done: list = []

    def progress(d, n, what):
        print(f"[{d}/{n}] {what}", flush=True)

    recs = grid(a.scenario or SCENARIOS, seeds=a.seeds, shield=not a.no_shield, cloud=a.cloud,
                progress=progress, sink=lambda rec: (done.append(rec), partial.write_text(
                    json.dumps(done, indent=1, default=float))))
    partial.unlink(missing_ok=True)  # complete: the partial file goes, the full ones come
    tab = rows(recs)
    (a.out / "keepout.json").write_text(json.dumps(recs, indent=1, default=float))
    (a.out / "keepout_rows.json").write_text(json.dumps(tab, indent=1, default=float))
    for r in tab:
        print(f"{r['scenario']:18s} {r['fault']:15s} entered={r['keepout_entered_seeds']}/"
              f"{r['seeds']} min clearance {r['min_obstacle_clearance_plant_min']:.3f} m, "
              f"final {r['final_position_error_m_median']:.3f} / "
              f"{r['final_position_error_m_worst']:.3f} m  {r['verdict']}")
    return 1 if any(r["keepout_entered_plant"] for r in tab) else 0


if __name__ == "__main__":
    raise SystemExit(main())
