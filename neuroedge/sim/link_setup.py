"""The link's part of a run: what both ends agree on, when the session opens, which link
settings are errors or warnings, and what the link says about the verdict."""

from __future__ import annotations

import math
import warnings

import numpy as np

from neuroedge.config.scenario import Scenario
from neuroedge.config.specs import DESIGNS
from neuroedge.errors import NeuroedgeError
from neuroedge.link import Dims, LinkSetup
from neuroedge.link.wire import load_key
from neuroedge.sim.teaching import rehearsal_start_step
from neuroedge.sim.verdict import scale_for
from neuroedge.snn.network import BASIS_INPUTS, DECODERS, SPIKE_RULES

__all__ = ["LinkWarning", "check_link_settings", "cloud_endpoint", "cloud_side", "decode_config",
           "encode_config", "fallback_gain", "link_problems", "link_setup", "open_step",
           "zenoh_link_factory"]

# The CONFIG payload (docs/protocol.md, "CONFIG"): every number the cloud chose, one float each
# (integers exactly, a choice by its index in the list given), in this order. ``"nx"``: one
# float per plant state. The teaching table's rehearsal keys follow only when its design is
# "rehearsal". Under ``safety.safe_mode = "linear"`` the fallback's gain K (m x nx, row by
# row) follows the teaching table (:func:`fallback_gain`).
#: how long before t = 0 the session opens without a rehearsal download (``link.open_s``
#: unset): a hand-configured edge needs only the handshake there; a configured one also its
#: CONFIG, and at loss 0.3 each way a HELLO -> WELCOME -> CONFIG exchange gets through about
#: one time in three, while the retries' backoff caps at ``link.retry_max_s`` (0.25 s)
OPEN_S, OPEN_S_CONFIGURED = 0.5, 3.0

_NETWORK_LAYOUT = (
    ("N", int), ("n_basis", int), ("lam", float), ("mu", float), ("nu", float), ("k", float),
    ("k_anneal", 2), ("eta", float), ("decoder", DECODERS), ("decoder_norm", float),
    ("spike_increment", float), ("substeps", int), ("spike_rule", tuple(SPIKE_RULES)),
    ("basis_input", tuple(BASIS_INPUTS)), ("basis_gain_var", float),
    ("basis_bias_var", float), ("state_scale", "nx"), ("output_scale", float), ("seed", int))
_TEACHING_LAYOUT = (("design", DESIGNS),)
_REHEARSAL_LAYOUT = (
    ("episodes", int), ("episode_duration", float), ("sample_hz", float),
    ("state_range", "nx"), ("pause_after_jump", float), ("rehearsal_k", float),
    ("rehearsal_eta", float))


def _layout(teaching_design: str):
    extra = _REHEARSAL_LAYOUT if teaching_design == "rehearsal" else ()
    return ([("network", k, t) for k, t in _NETWORK_LAYOUT]
            + [("teaching", k, t) for k, t in _TEACHING_LAYOUT + extra])


def encode_config(cfg: dict, nx: int, gain=None) -> np.ndarray:
    """The CONFIG payload of the cloud's chosen configuration (``network`` and ``teaching``
    tables of :func:`neuroedge.control.autoconfig.autoconfigure`), and the linear
    fallback's gain when there is one.

    Parameters
    ----------
    cfg : dict
    nx : int
        Plant states.
    gain : array_like (m, nx), optional
        The fallback's gain (:func:`fallback_gain`), appended row by row.

    Returns
    -------
    ndarray
        One float per number (``config_floats(cfg)`` of them).
    """
    out = []
    layout = _layout(cfg["teaching"].get("design"))
    want = {t: [k for tt, k, _ in layout if tt == t] for t in ("network", "teaching")}
    for t, keys in want.items():
        if list(cfg[t]) != keys:
            raise NeuroedgeError(f"CONFIG: the {t} keys {list(cfg[t])} are not the declared "
                                 f"layout {keys}")
    for table, key, kind in layout:
        v = cfg[table][key]
        if isinstance(kind, tuple):
            out.append(float(kind.index(v)))
        elif kind == "nx" or isinstance(kind, int) and not isinstance(kind, bool):
            n = nx if kind == "nx" else kind
            if len(v) != n:
                raise NeuroedgeError(f"CONFIG: {table}.{key} has {len(v)} entries, not {n}")
            out.extend(float(x) for x in v)
        elif kind is int:
            if abs(int(v)) >= 2 ** 53:
                raise NeuroedgeError(f"CONFIG: {table}.{key} = {v} is not exact as a float")
            out.append(float(int(v)))
        else:
            out.append(float(v))
    if gain is not None:
        g = np.asarray(gain, dtype=float)
        if g.ndim != 2 or g.shape[1] != nx or not np.all(np.isfinite(g)):
            raise NeuroedgeError(f"CONFIG: the fallback gain must be finite, of shape (m, {nx}), "
                                 f"got shape {g.shape}")
        out.extend(float(v) for v in g.reshape(-1))
    return np.asarray(out, dtype=float)


def decode_config(p, nx: int, m: int | None = None) -> dict:
    """The configuration carried by a CONFIG payload (the inverse of :func:`encode_config`),
    or a one-line error if the payload does not fit the layout.

    Parameters
    ----------
    p : array_like
        The payload.
    nx : int
        Plant states.
    m : int, optional
        Plant inputs: the payload then ends with the linear fallback's gain (m x nx floats).

    Returns
    -------
    dict
        ``{"network": {...}, "teaching": {...}}``, and ``"fallback": {"gain": K}`` (K an
        (m, nx) array) when ``m`` is given.
    """
    p = [float(v) for v in np.asarray(p, dtype=float).reshape(-1)]
    out: dict = {"network": {}, "teaching": {}}
    i = 0
    n_net = sum(nx if k == "nx" else (k if isinstance(k, int) else 1)
                for _, k in _NETWORK_LAYOUT)
    design_at = n_net
    if len(p) <= design_at or not (0 <= p[design_at] < len(DESIGNS)) or (
            p[design_at] != int(p[design_at])):
        raise NeuroedgeError(f"CONFIG payload of {len(p)} floats does not fit the layout")
    for table, key, kind in _layout(DESIGNS[int(p[design_at])]):
        n = nx if kind == "nx" else (kind if isinstance(kind, int) else 1)
        if i + n > len(p):
            raise NeuroedgeError(f"CONFIG payload of {len(p)} floats is too short")
        vals = p[i:i + n]
        i += n
        if isinstance(kind, tuple):
            if not (vals[0] == int(vals[0]) and 0 <= vals[0] < len(kind)):
                raise NeuroedgeError(f"CONFIG: {table}.{key} index {vals[0]:g} is no choice")
            v = kind[int(vals[0])]
        elif kind == "nx" or isinstance(kind, int):
            v = list(vals)
        elif kind is int:
            if vals[0] != int(vals[0]):
                raise NeuroedgeError(f"CONFIG: {table}.{key} = {vals[0]:g} is no integer")
            v = int(vals[0])
        else:
            v = vals[0]
        out[table][key] = v
    if m is not None:
        if len(p) - i != m * nx:
            raise NeuroedgeError(f"CONFIG payload has {len(p) - i} floats after the layout, "
                                 f"not the fallback gain's {m * nx}")
        out["fallback"] = {"gain": np.asarray(p[i:], dtype=float).reshape(m, nx)}
        i = len(p)
    if i != len(p):
        raise NeuroedgeError(f"CONFIG payload has {len(p) - i} floats beyond the layout")
    return out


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
    open_s = scn.link.open_s
    if open_s is None:  # a configured edge needs the handshake and the CONFIG before t = 0
        open_s = OPEN_S_CONFIGURED if scn.network_config == "auto" else OPEN_S
    return -max(int(math.ceil(open_s / dt - 1e-9)), 2 * scn.faults.latency_steps + 2)


def check_link_errors(scn: Scenario) -> None:
    """The link settings that make the link useless, whatever else the run does: a one-line
    error (a study checks each of its settings with it before anything runs).

    Parameters
    ----------
    scn : Scenario

    Raises
    ------
    NeuroedgeError
    """
    L, dt = scn.faults.latency_steps, scn.dt
    if L >= scn.n_steps:
        raise NeuroedgeError(f"link.latency_steps ({L}) is as long as the run "
                             f"({scn.n_steps} steps): no u would ever arrive")
    if L * dt >= scn.link.max_age_s:
        raise NeuroedgeError(
            f"link.latency_steps ({L} steps = {L * dt:g} s) is not below link.max_age_s "
            f"({scn.link.max_age_s:g} s): every message would be rejected as stale")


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
    check_link_errors(scn)
    f, dt = scn.faults, scn.dt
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
    messages refused as out of bounds, link lost at the end, off target); each one turns an
    ``ok`` verdict into ``degraded``.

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
    for side, key in (("the edge", "messages_rejected"), ("the cloud", "messages_rejected_cloud")):
        n_mac = (s.get(key) or {}).get("bad_mac", 0)
        if n_mac and why and why[0].startswith("untaught"):  # what a wrong key looks like
            why[0] += (f" ({n_mac} datagram(s) rejected by {side} as not authentic, bad_mac: "
                       "do the two sides hold the same key?)")
        n_oob = (s.get(key) or {}).get("out_of_bounds", 0)
        if n_oob:  # a bound, not a fault: the teacher's own values were refused
            why.append(f"{n_oob} message(s) rejected by {side} as out of bounds: their values "
                       "exceed the link's bounds (link.u_max, by default 1000 x "
                       "network.output_scale; link.x_max); raise the bound if they are real")
    fe, fc = s.get("final_position_error_m"), s.get("final_position_error_cloud_m")
    if fe is not None and fe > max(1.0, 2.0 * fc):
        why.append(f"off target: {fe:.3g} m from the target (cloud {fc:.3g} m)")
    return why


def cloud_side(scn: Scenario, system):
    """What the cloud sends and checks beyond u: the CONFIG payload of the configuration it
    chose (``network.config = "auto"``) and, under a ``handover:T`` schedule, its readiness
    check on the edge's READOUT (on its own copy of the edge's network, built from that
    configuration: the same fixed matrices, the uploaded learned state).

    Parameters
    ----------
    scn : Scenario
    system : System
        From :func:`neuroedge.sim.assembly.assemble`.

    Returns
    -------
    config : ndarray or None
    readiness : callable or None
        ``readiness(upload, step) -> bool`` for :class:`~neuroedge.link.CloudEndpoint`.
    check : ReadinessCheck or None
    """
    from neuroedge.sim.readiness import ReadinessCheck
    from neuroedge.snn import EdgeNetwork

    cfg = system.network_config
    config = encode_config(cfg, system.plant.n_states, fallback_gain(scn, system)) if (
        cfg is not None) else None
    if scn.schedule.kind != "handover":
        return config, None, None
    cloud = system.cloud
    x0n = float(np.linalg.norm(system.x0))
    check = ReadinessCheck(cloud.Ad, cloud.Bd, system.policy, scn.dt, scn.n_steps,
                           scn.safety.max_deviation_rel, x0n, seed=system.network.seed,
                           scale=scale_for(scn, system))
    n_feat = 0 if system.sensing is None else system.sensing.n_features
    template = EdgeNetwork(system.network, system.n_inputs, system.plant.n_states + n_feat,
                           scn.dt)

    def readiness(upload, step):
        return check.from_upload(template, upload, int(step))

    return config, readiness, check


def fallback_gain(scn: Scenario, system) -> np.ndarray | None:
    """The linear fallback's gain the cloud sends at set-up (``safety.safe_mode = "linear"``;
    else None): ``K = -du/dx`` of the cloud's policy at the origin
    (:func:`neuroedge.control.autoconfig.policy_gain`, steps of 1e-4 of the verdict's scale of
    each state); for the cloud's LQR it is the LQR gain. The edge's fallback is ``u = -K x``.

    Parameters
    ----------
    scn : Scenario
    system : System

    Returns
    -------
    ndarray (m, nx) or None
    """
    if scn.safety.safe_mode != "linear":
        return None
    from neuroedge.control.autoconfig import policy_gain

    nx, m = system.plant.n_states, system.n_inputs
    with np.errstate(all="ignore"):
        K = policy_gain(system.policy, nx, m, scale_for(scn, system))
    if not np.all(np.isfinite(K)):
        raise NeuroedgeError("safety.safe_mode = 'linear': the cloud's policy has no finite "
                             "gain at the origin (its derivative there is not finite)")
    return K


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

    config, readiness, _ = cloud_side(scn, system)

    def make(send):
        return CloudEndpoint(key, setup.dims, setup.params, scn.dt, cloud, send,
                             rehearsal=table, config=config, readiness=readiness)

    return make


#: the tables of a scenario that the cloud and the edge must share: the plant (and its
#: initial state), the cloud's controller, the simulation's clock and the obstacles; the
#: network's and the link's keys may differ (each side's own, or applied on the edge's side)
SHARED_TABLES = ("plant", "controller", "simulation", "obstacles")


def scenario_fingerprint(scn: Scenario) -> dict:
    """The tables of ``scn`` a cloud and an edge must share (:data:`SHARED_TABLES`), as plain
    JSON: the cloud says them to an edge that connects (``cloud serve``), and the edge refuses
    a cloud that serves another scenario (:func:`fingerprint_mismatch`).

    Parameters
    ----------
    scn : Scenario

    Returns
    -------
    dict
    """
    import json

    return json.loads(json.dumps({k: scn.raw.get(k) for k in SHARED_TABLES}, default=float))


def fingerprint_mismatch(cloud: dict, edge: dict) -> str | None:
    """The first shared table (and key) in which the cloud's scenario differs from the edge's,
    as a sentence; None if they agree.

    Parameters
    ----------
    cloud, edge : dict
        :func:`scenario_fingerprint` of each side.

    Returns
    -------
    str or None
    """
    for table in SHARED_TABLES:
        a, b = cloud.get(table), edge.get(table)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            key = next(k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k))
            return (f"its [{table}] differs: {table}.{key} is {a.get(key)!r} on the cloud, "
                    f"{b.get(key)!r} here")
        return f"its [{table}] differs ({a!r} on the cloud, {b!r} here)"
    return None


def zenoh_link_factory(connect: str, key: bytes | None = None, timeout_s: float = 5.0,
                       realtime: bool = False, tap=None, scenario: Scenario | None = None,
                       find_s: float | None = None, session=None):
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
    realtime : bool
        Real-time pacing (one step per ``dt`` of wall clock) instead of lock-step; the edge
        then records the wall-clock delivery latency of u and its overruns.
    tap : callable, optional
        ``tap(step, datagrams) -> extra datagrams``, called on what the edge receives
        (tests and benchmarks: an attacker, or a hook that kills the cloud).
    scenario : Scenario, optional
        The edge's scenario: a cloud that says it serves another one (``cloud serve``) is
        refused, a one-line error before the run.
    find_s : float, optional
        How long the edge looks for its cloud at the start (default ``max(2 timeout_s, 1)``).
    session : zenoh.Session, optional
        An open zenoh session, the caller's to close (after the results are written).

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
        tr = ZenohTransport(connect, faults, seed, cloud.dt, setup.params.edge_id, timeout_s,
                            realtime=realtime, key=k, find_s=find_s, session=session)
        said = tr.cloud_scenario
        why = (None if scenario is None or said is None
               else fingerprint_mismatch(said, scenario_fingerprint(scenario)))
        if why:
            tr.close()
            raise NeuroedgeError(f"the cloud on {connect} serves another scenario: {why}; "
                                 "start both with the same scenario and --set")
        edge = EdgeEndpoint(k, setup.dims, setup.params, cloud.dt, tr.send_up)
        if realtime:
            edge.wall_latency = tr.wall_latency
        lk = EdgeLink(tr, edge, faults.latency_steps)
        lk.tap = tap
        return lk

    make.transport = f"zenoh {connect}" + (" (real time)" if realtime else "")
    return make
