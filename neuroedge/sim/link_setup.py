"""The link's part of a run: what both ends agree on, when the session opens, which link
settings are errors or warnings, and what the link says about the verdict."""

from __future__ import annotations

import math
import warnings

from neuroedge.config.scenario import Scenario
from neuroedge.errors import NeuroedgeError
from neuroedge.link import Dims, LinkSetup
from neuroedge.link.wire import load_key
from neuroedge.sim.teaching import rehearsal_start_step

__all__ = ["LinkWarning", "check_link_settings", "cloud_endpoint", "link_problems", "link_setup",
           "open_step", "zenoh_link_factory"]


class LinkWarning(UserWarning):
    """A link setting that has no effect or a doubtful one (the run goes on)."""


def link_setup(scn: Scenario, nx: int, m: int, output_scale: float, measured: bool,
               table=None) -> LinkSetup:
    """What both ends of the link agree on: settings, lengths and bounds, the edge's key.

    Parameters
    ----------
    scn : Scenario
    nx, m : int
        Plant states and inputs.
    output_scale : float
        The network's ``output_scale`` (the default bound on u is 1000 times it).
    measured : bool
        The cloud computes u from the measured state.
    table : ndarray (E, S, nx + m), optional
        The rehearsal table.

    Returns
    -------
    LinkSetup
    """
    p = scn.link
    u_max = p.u_max if p.u_max is not None else 1000.0 * output_scale
    E, S = (table.shape[0], table.shape[1]) if table is not None else (0, 0)
    dims = Dims(nx=nx, m=m, measured=measured, u_max=u_max, x_max=p.x_max,
                episodes=E, samples=S)
    return LinkSetup(p, dims, load_key(p.key_file))


def open_step(scn: Scenario, ts_rehearsal=None) -> int | None:
    """The step (<= 0) at which the edge opens its session; None if the link is never used.

    Parameters
    ----------
    scn : Scenario
    ts_rehearsal : ndarray, optional
        Sample times of a rehearsal episode (the download starts before t = 0).

    Returns
    -------
    int or None
    """
    dt = scn.dt
    if ts_rehearsal is not None:
        return rehearsal_start_step(scn.link.rehearsal_window_s,
                                    scn.teaching.episodes * len(ts_rehearsal), dt)
    if scn.schedule.cut_step(dt) == 0:
        return None
    return -max(int(math.ceil(0.5 / dt - 1e-9)), 2 * scn.faults.latency_steps + 2)


def check_link_settings(scn: Scenario, start_step: int | None) -> list[str]:
    """Bad link settings: an error for those that make the link useless, a warning (returned
    and issued as :class:`LinkWarning`) for those that do nothing.

    Parameters
    ----------
    scn : Scenario
    start_step : int or None
        The step the session opens at (the run's first link step).

    Returns
    -------
    list of str
        The warnings.
    """
    f, p, dt = scn.faults, scn.link, scn.dt
    L = f.latency_steps
    if L >= scn.n_steps:
        raise NeuroedgeError(f"link.latency_steps ({L}) is as long as the run "
                             f"({scn.n_steps} steps): no u would ever arrive")
    if L * dt >= p.max_age_s:
        raise NeuroedgeError(
            f"link.latency_steps ({L} steps = {L * dt:g} s) is not below link.max_age_s "
            f"({p.max_age_s:g} s): every message would be rejected as stale")
    t_first = (start_step if start_step is not None else 0) * dt
    out = []
    for t0, t1 in f.outages:
        if t1 <= t_first or t0 >= scn.duration:
            out.append(f"link.outages window [{t0:g}, {t1:g}] lies outside the run "
                       f"[{t_first:g}, {scn.duration:g}] s: it has no effect")
    for msg in out:
        warnings.warn(msg, LinkWarning, stacklevel=3)
    return out


def link_problems(scn: Scenario, s: dict) -> list[str]:
    """What makes a run fail its purpose on the link's side (untaught, rehearsal incomplete,
    link lost at the end, off target); each one turns an ``ok`` verdict into ``degraded``.

    Parameters
    ----------
    scn : Scenario
    s : dict
        The run's summary.

    Returns
    -------
    list of str
        The reasons (empty: none).
    """
    why = []
    if scn.schedule.cut_step(scn.dt) != 0 and s.get("taught_fraction", 0) == 0:
        why.append("untaught: the edge never received the teacher")
    if s.get("rehearsal_complete") is False:
        why.append(f"rehearsal incomplete: {s['rehearsal_samples_delivered']} of "
                   f"{s['rehearsal_samples']} samples arrived")
    if s.get("link_lost_at_end"):
        why.append("link lost at the end of the run")
    fe, fc = s.get("final_position_error_m"), s.get("final_position_error_cloud_m")
    if fe is not None and fe > max(1.0, 2.0 * fc):
        why.append(f"off target: {fe:.3g} m from the target (cloud {fc:.3g} m)")
    return why


def cloud_endpoint(scn: Scenario, key: bytes | None = None):
    """The cloud's side of ``scn``'s link as a separate process serves it: a function
    ``make(send) -> CloudEndpoint`` (the scenario's controller on the cloud's model, its
    rehearsal table).

    Parameters
    ----------
    scn : Scenario
    key : bytes, optional
        The edge's key (default: ``link.key_file`` or ``NEUROEDGE_LINK_KEY``).

    Returns
    -------
    callable
    """
    from neuroedge.link.protocol import CloudEndpoint
    from neuroedge.sim.assembly import assemble
    from neuroedge.sim.teaching import rehearsal_table

    system = assemble(scn)
    cloud = system.cloud
    table = None
    if system.teaching.design == "rehearsal":
        _, table = rehearsal_table(cloud, system.teaching, system.x0, system.network.seed)
    setup = link_setup(scn, system.plant.n_states, system.n_inputs,
                       system.network.output_scale, system.cloud_mode == "measured", table)
    key = key or setup.key
    if key is None:
        raise NeuroedgeError("the cloud needs the edge's key: --key-file FILE or the "
                             "environment variable NEUROEDGE_LINK_KEY")

    def make(send):
        return CloudEndpoint(key, setup.dims, setup.params, scn.dt, cloud, send,
                             rehearsal=table)

    return make


def zenoh_link_factory(connect: str, key: bytes | None = None, timeout_s: float = 5.0):
    """``link(cloud, faults, seed)`` for :func:`neuroedge.run`: the edge's protocol over the
    zenoh transport to a cloud at ``connect``.

    Parameters
    ----------
    connect : str
        The cloud's endpoint (``tcp/127.0.0.1:7447``).
    key : bytes, optional
        The edge's key (default: the scenario's ``link.key_file`` or the environment).
    timeout_s : float
        Wait for the cloud's answer to a clock frame before taking the step as silent.

    Returns
    -------
    callable
    """
    from neuroedge.link.protocol import EdgeEndpoint
    from neuroedge.link.session import EdgeLink
    from neuroedge.link.zenoh_transport import ZenohTransport

    def make(cloud, faults, seed):
        setup = cloud.link_setup
        k = key or setup.key
        if k is None:
            raise NeuroedgeError("the edge needs its key: --key-file FILE or the environment "
                                 "variable NEUROEDGE_LINK_KEY")
        tr = ZenohTransport(connect, faults, seed, cloud.dt, setup.params.edge_id, timeout_s)
        edge = EdgeEndpoint(k, setup.dims, setup.params, cloud.dt, tr.send_up)
        return EdgeLink(tr, edge, faults.latency_steps)

    return make
