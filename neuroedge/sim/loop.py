"""The closed loop: cloud, link schedule, edge network, plant.

The loop talks to the cloud only through a :class:`~neuroedge.link.Link`. It walks the run in
blocks between link events (a threshold check, the cut); inside a block the compiled kernel
steps network and plant together when the plant is LTI and the teacher comes from the cloud's
model, and step by step (plant and link in Python) otherwise.
"""

from __future__ import annotations

import numpy as np

from neuroedge.energy.models import lqr_ops
from neuroedge.errors import SimulationError
from neuroedge.link.base import Link
from neuroedge.link.schedule import Schedule
from neuroedge.sim.monitor import Monitor, first_nonfinite
from neuroedge.sim.records import Records, allocate
from neuroedge.snn.network import EdgeNetwork

__all__ = ["Records", "allocate", "closed_loop", "fallback_summary"]

SPECULATE_STEPS = 4096
"""Longest autonomous span the compiled kernel runs ahead of the monitor's reviews (it
doubles from one review's worth while no event comes)."""
SPECULATE_BYTES = 1 << 22
"""...and at most this many bytes of records per span (they are copied before it, to be put
back if the monitor acts inside it)."""


def closed_loop(
    net: EdgeNetwork, plant, link: Link, schedule: Schedule, *, n_steps: int, dt: float,
    e_th: np.ndarray, cloud_mode: str, k_anneal=None, progress=None, u_probe=None,
    monitor: Monitor | None = None, safe_mode: str = "zero", stop=None,
    sensing=None, readiness=None, fallback_gain=None,
) -> Records:
    """Run the edge network on ``plant`` for ``n_steps`` control steps.

    Parameters
    ----------
    net : EdgeNetwork
    plant : Plant
        LTI plants (with ``Ad``, ``Bd``) are stepped inside the kernel.
    link : Link
        The only way to the cloud.
    schedule : Schedule
    n_steps : int
        Control steps to run.
    dt : float
        Control period (s).
    e_th : ndarray (m,)
        Per-input error thresholds of the periodic check.
    cloud_mode : {"model", "measured"}
        Where the cloud's teacher comes from (see :class:`~neuroedge.link.CloudService`).
    k_anneal : tuple (t0, t1), optional
        Ramp of the feedback gain to 0 (see :class:`~neuroedge.snn.NetworkParams`).
    progress : callable, optional
        ``progress(n_done, n_total)``.
    u_probe : ndarray (n_steps, m), optional
        Probing input added to the plant's input at taught steps (the ``probe`` teaching
        design); the plant is then stepped from Python.
    monitor : Monitor, optional
        The edge's divergence monitor: it learns the envelope at taught steps and reviews
        the state whenever the edge drives the plant with no check scheduled (after the cut);
        on an event the edge asks the cloud back while the link is up, else it enters
        ``safe_mode``. Under the seed's schedule its periodic checks are the monitor.
    safe_mode : {"zero", "hold", "linear"}
        ``zero`` and ``hold`` last to the run's end; ``linear`` is the fallback ``u = -K x``
        (``fallback_gain``), which hands control back to the network at the first review of
        the monitor that passes (:meth:`~neuroedge.sim.monitor.Monitor.passes`).
    stop : callable, optional
        ``stop(x_block, n0) -> index or None``: the simulator's end of a failed run (the
        first state, counted from ``n0``, that is non-finite or too far from the cloud's
        path). The run ends before it: ``rec.n_end`` is the number of steps run.
    sensing : EdgeSensing, optional
        The edge's own obstacle sensing (:class:`~neuroedge.control.shield.EdgeSensing`): a
        per-step hook that filters the u held on the plant (the edge shield, also in the safe
        mode) and may add sensed obstacle features to the network's basis input; the plant is
        then stepped from Python.
    readiness : ReadinessCheck, optional
        Schedule ``handover:T``: the edge uploads ``readiness.upload(net, x)`` (READOUT); the
        cloud answers whether its readiness check on that upload passed (READY).
    fallback_gain : ndarray (m, nx), optional
        The linear fallback's gain K (``safe_mode = "linear"``), sent by the cloud at set-up.

    Returns
    -------
    Records
        Full-length arrays; ``rec.truncated()`` keeps the steps actually run.
    """
    n_feat = 0 if sensing is None else sensing.n_features
    m, nx = net.m, net.n_states - n_feat  # the network's basis input: x, then the features
    rec = allocate(n_steps, nx, m, net.params.N, net.params.nb, dt, plant.state)
    rec.k[:] = net.k_schedule(rec.t, k_anneal)
    if n_feat:
        rec.obs = np.zeros((n_steps + 1, nx + n_feat))
    lti = hasattr(plant, "Ad") and hasattr(plant, "Bd")
    Ad = plant.Ad if lti else np.zeros((nx, nx))
    Bd = plant.Bd if lti else np.zeros((nx, m))
    fast = lti and cloud_mode == "model" and u_probe is None and sensing is None
    kv = rec.kernel_view()
    cut = schedule.cut_step(dt)
    L = link.latency_steps

    def run_block(n0: int, n1: int, teach: bool, link_on: bool = True,
                  eta: float | None = None) -> None:
        """Step [n0, n1) with the teacher on or off. ``link_on=False``: the u of these steps
        has already been received (or nothing is to be sent), so the link is not asked.
        ``eta``: the learning rate of these steps (None: the network's; 0 under a ``gated``
        schedule's closed gate)."""
        if link_on:
            ask_link(n0, n1, teach)
        if fast:
            run_compiled(n0, n1, eta)
            after_compiled(n0, n1, teach)
            return
        for n in range(n0, n1):
            rec.x[n] = plant.state
            if link_on and teach and cloud_mode == "measured":
                u = link.exchange(n, n * dt, rec.x[n])
                if u is not None:
                    rec.u_teacher[n] = u
                    rec.taught[n] = rec.received[n] = 1
            network_step(n, eta)
            u_in = rec.u_applied[n] if (u_probe is None or not rec.taught[n]) else (
                rec.u_applied[n] + u_probe[n])
            if sensing is not None:
                u_in = sensing.filter(n * dt, rec.x[n], u_in)
            rec.u_plant[n] = u_in
            rec.x[n + 1] = stepped(plant, u_in, nx)
        after_block(n0, n1, teach)

    def network_step(n: int, eta: float | None = None) -> None:
        """The edge's sensing and one step of its network on the state ``rec.x[n]``."""
        if sensing is not None:
            sensing.sense(n, rec.x[n])
            if n_feat:
                rec.obs[n, :nx] = rec.x[n]
                sensing.features(n * dt, rec.x[n], rec.obs[n, nx:])
        net.run(n, n + 1, lti=False, Ad=Ad, Bd=Bd, u_teacher=rec.u_teacher,
                taught=rec.taught, k_step=rec.k, rec=kv, eta=eta)

    def ask_link(n0: int, n1: int, teach: bool) -> None:
        """The link's part of a block (model mode): the streamed u of a taught block, else the
        steps the cloud's stream is not used (counted as the clock runs through them)."""
        if cloud_mode != "model":
            return
        if teach:
            u, ok = link.stream(n0, n1, n0 * dt, dt)
            rec.u_teacher[n0:n1] = u
            rec.taught[n0:n1] = ok > 0
            rec.received[n0:n1] |= ok == 1  # 2: the last u held over a gap
        elif cut is None or n0 < cut:
            link.discard(n0, min(n1, cut if cut is not None else n1), dt)

    def run_compiled(n0: int, n1: int, eta: float | None = None) -> None:
        """Network and plant over [n0, n1) in the kernel (``fast``)."""
        net.run(n0, n1, lti=True, Ad=Ad, Bd=Bd, u_teacher=rec.u_teacher, taught=rec.taught,
                k_step=rec.k, rec=kv, eta=eta)

    def after_compiled(n0: int, n1: int, teach: bool) -> None:
        rec.u_plant[n0:n1] = rec.u_applied[n0:n1]
        plant.state = rec.x[n1].copy()
        after_block(n0, n1, teach)

    def after_block(n0: int, n1: int, teach: bool) -> None:
        check_stop(n0, n1)
        if monitor is not None and teach:
            seen = rec.taught[n0:n1] > 0
            monitor.taught(rec.x[n0:n1][seen])

    def check_stop(n0: int, n1: int) -> None:
        """The states x[n0+1 .. n1] just computed: end the run before the first bad one."""
        xb = rec.x[n0 + 1:n1 + 1]
        j = stop(xb, n0 + 1) if stop is not None else first_nonfinite(xb)
        if j is not None:
            rec.n_end = n0 + j  # steps [0, n0 + j) ran; x[n0 + j + 1] is the first bad state
            raise _RunEnded

    def run_auto(n0: int, n1: int) -> int:
        """Autonomous steps [n0, n1) under the monitor. Returns the step reached: < n1 when
        the monitor asked the cloud back (link up); on an event with the link down the edge
        enters its safe mode: ``zero`` and ``hold`` for the rest of the run, the ``linear``
        fallback until a review of the monitor passes again (the network then drives on)."""
        if monitor is None or not monitor.params.monitor:
            run_block(n0, n1, False)
            return n1
        every = monitor.params.monitor_every
        row_bytes = sum(v[0].nbytes for v in kv.values() if len(v))
        longest = max(every, min(SPECULATE_STEPS, SPECULATE_BYTES // max(row_bytes, 1)))
        c0, span = n0, every
        while c0 < n1:
            c1, event = run_reviewed(c0, min(c0 + span, n1), every)
            if event:
                if cut is None or c1 < cut:
                    monitor.acted("cloud")
                    return c1
                monitor.acted(f"safe-mode:{safe_mode}")
                if fallback_gain is not None:
                    c0, span = run_fallback(c1), every
                    continue
                run_safe(c1)
                return n_steps
            c0 = c1
            span = min(2 * span, longest)
        return n1

    def run_reviewed(c0: int, b1: int, every: int) -> tuple[int, bool]:
        """Autonomous steps from c0 with the monitor's review every ``every`` steps, at most
        to b1: (the step reached, whether the monitor raised an event there). Identical to one
        block and one review per ``every`` steps; with the compiled plant the kernel runs the
        whole span ahead in one call and the reviews are done in one pass, and on an event
        (or a failed state) the network is put back and re-run to the review that saw it."""
        sil = net.silence_step
        if not fast or b1 - c0 <= every or (sil is not None and c0 < sil < b1):
            c1 = min(c0 + every, b1)
            run_block(c0, c1, False)
            return c1, monitor.review(rec.x[c0 + 1:c1 + 1], c0 + 1, dt) is not None
        snap = net.snapshot()
        ahead = {k: kv[k][c0 + 1:b1 + 1].copy() if k == "x" else kv[k][c0:b1].copy()
                 for k in kv}  # what the records held before the run ahead
        run_compiled(c0, b1)
        xb = rec.x[c0 + 1:b1 + 1]
        j = stop(xb, c0 + 1) if stop is not None else first_nonfinite(xb)
        # the reviews of the chunks before the one with the failed state (check_stop comes
        # first in each chunk)
        seen = len(xb) if j is None else (j // every) * every
        event = monitor.review_chunks(xb[:seen], c0 + 1, every, dt)
        if event is None and j is None:
            end = b1
        else:
            end = event[0] if event is not None else min(c0 + seen + every, b1)
            net.restore(snap)  # back to c0, and run to the chunk that decided
            for k, v in ahead.items():
                (kv[k][c0 + 1:b1 + 1] if k == "x" else kv[k][c0:b1])[...] = v
            run_compiled(c0, end)
        ask_link(c0, end, False)  # only counts: the order against the kernel does not matter
        after_compiled(c0, end, False)
        return end, event is not None

    def run_safe(n0: int) -> None:
        """The edge's safe mode from step n0 to the end: u = 0 or the last u held."""
        rec.safe_from = n0
        u = (rec.u_applied[n0 - 1].copy() if safe_mode == "hold" and n0 > 0
             else np.zeros(m))
        if lti:
            plant.state = rec.x[n0].copy()
        every = monitor.params.monitor_every if monitor is not None else 10
        for c0 in range(n0, n_steps, every):
            c1 = min(c0 + every, n_steps)
            for n in range(c0, c1):
                rec.u_applied[n] = rec.u_hat[n] = u
                u_in = u
                if sensing is not None:  # the shield guards the safe mode too
                    rec.x[n] = plant.state
                    sensing.sense(n, rec.x[n])
                    u_in = sensing.filter(n * dt, rec.x[n], u)
                rec.u_plant[n] = u_in
                rec.x[n + 1] = stepped(plant, u_in, nx)
            check_stop(c0, c1)

    def run_fallback(n0: int) -> int:
        """The linear fallback ``u = -K x`` from step n0, the network running on beside it
        (its output not applied), with the monitor's review every ``monitor_every`` steps:
        the step at which a review passed (the network drives from there), or the run's end."""
        if rec.safe_from is None:
            rec.safe_from = n0
        if lti:
            plant.state = rec.x[n0].copy()
        every = monitor.params.monitor_every
        c0 = n0
        while c0 < n_steps:
            c1 = min(c0 + every, n_steps)
            for n in range(c0, c1):
                rec.x[n] = plant.state
                network_step(n)
                u = -(fallback_gain @ rec.x[n])
                rec.u_applied[n] = u
                u_in = u if sensing is None else sensing.filter(n * dt, rec.x[n], u)
                rec.u_plant[n] = u_in
                rec.x[n + 1] = stepped(plant, u_in, nx)
            rec.fallback.append((c0, c1))
            check_stop(c0, c1)
            passed = monitor.passes(rec.x[c0 + 1:c1 + 1], c0 + 1, dt)
            c0 = c1
            if passed:
                break
        if monitor.events:
            monitor.events[-1]["fallback_until_s"] = c0 * dt if c0 < n_steps else None
        return c0

    # the periodic check (link.check, see neuroedge.link.schedule.CHECKS)
    predictive = schedule.check == "predictive"
    e_sum = np.zeros(m)  # signed errors of the checks since the edge was last taught
    last = {"n": None, "u": None}  # the u received at the previous check

    def above_threshold(u, sent: int, n: int, taught: bool = False) -> bool:
        uh = net.readout() if sent == n else rec.u_applied[sent]
        u = np.asarray(u, dtype=float)
        e = u - uh
        above = bool(np.any(np.abs(e) > e_th))
        if not predictive:
            return above
        if last["n"] is not None and n > last["n"]:
            # the drift the plant would integrate until the next check
            rate = (u - last["u"]) / ((n - last["n"]) * dt)
            ahead = e + rate * schedule.check_every * dt
            above = above or bool(np.any(np.abs(ahead) > e_th))
        last["n"], last["u"] = n, u.copy()
        if taught or above:
            e_sum[:] = 0.0  # taught now, or about to be: the sum starts again
            return above
        e_sum[:] += e
        if np.any(np.abs(e_sum) > schedule.check_sum * e_th):
            e_sum[:] = 0.0
            return True
        return False

    def check(n: int):
        """The periodic threshold check decided at step n: (above, u) or (None, None) if no
        reply arrived. With latency the request left at step n - L."""
        sent = max(n - L, 0)
        if cloud_mode == "model":
            state = None
        else:
            state = plant.state.copy() if sent == n else rec.x[sent]
        u = link.request(sent, sent * dt, state, arrival_t=n * dt)
        rec.checks[n] = 1
        if u is None:
            return None, None
        rec.received[n] = 1
        return above_threshold(u, sent, n), u

    def check_while_taught(n: int):
        """While taught the edge already receives u: compare the one of step n."""
        rec.checks[n] = 1
        if cloud_mode == "model":
            u, ok = link.stream(n, n + 1, n * dt, dt)
            if ok[0] != 1:  # none arrived (a held u is no measurement to compare)
                return None, None
            rec.received[n] = 1
            return above_threshold(u[0], max(n - L, 0), n, taught=True), u[0]
        u = link.exchange(n, n * dt, plant.state.copy())
        if u is None:
            return None, None
        rec.received[n] = 1
        return above_threshold(u, max(n - L, 0), n, taught=True), u

    def run_handover() -> None:
        """``handover:T``: taught every step, readiness checks every ``check_every`` steps
        from ``first_steps`` on (the last one at the cut), handover at the first that passes;
        the link is cut at T whatever happens."""
        end = min(cut, n_steps)
        link.subscribe(0, 0.0)
        n = 0
        next_check = schedule.first_steps
        while n < end:
            n1 = min(next_check, end)
            run_block(n, n1, True)
            n = n1
            if n < next_check:
                break
            next_check += schedule.check_every
            if readiness is None or n >= n_steps:
                continue  # (at the run's end nothing is left to hand over)
            sent = n - 1 if n == cut else n  # at the cut: the last messages before the link drops
            # READOUT up, the cloud's check on it, READY down (None: a message was lost)
            ok = link.readiness_check(sent, sent * dt, readiness.upload(net, rec.x[n]), n)
            rec.ready_checks.append((n, ok))
            if not ok:
                continue
            rec.handover_at = n
            if n >= end:
                break
            link.unsubscribe(n, n * dt)
            r = run_auto(n, end)  # on its own, the link still up
            if r >= end:
                n = end
                break
            link.subscribe(r, r * dt)  # the monitor asked the cloud back: taught again
            rec.handover_at = None
            n = r
            next_check = r + schedule.check_every
        if rec.handover_at is None and end < n_steps:
            rec.handover_at = end  # the cut: on its own, ready or not
        if end < n_steps:
            run_auto(end, n_steps)

    def run_gated() -> None:
        """``gated``: the teacher and the feedback at every step; the seed's checks (the first
        ``first_steps`` steps, then every ``check_every`` steps) gate the learning only."""
        link.subscribe(0, 0.0)
        n1 = min(schedule.first_steps, n_steps)
        run_block(0, n1, True)
        n, learning = n1, True
        while n < n_steps:
            n1 = min(n + schedule.check_every, n_steps)
            above, u = check_while_taught(n)
            if above is None:  # no u arrived: the gate stays as it was; step n untaught
                run_block(n, n + 1, False, link_on=False)
            else:
                learning = above
                rec.u_teacher[n] = u
                rec.taught[n] = 1
                run_block(n, n + 1, True, link_on=False, eta=None if learning else 0.0)
            n += 1
            if n < n1:
                run_block(n, n1, True, eta=None if learning else 0.0)
            n = n1
            if progress is not None:
                progress(n, n_steps)

    def run_schedule() -> None:
        if schedule.kind == "handover":
            run_handover()
            return
        if schedule.kind == "gated":
            run_gated()
            return
        n = 0
        teaching = False
        while n < n_steps:
            if cut is not None and n >= cut:
                run_auto(n, n_steps)  # the link is gone: nothing is sent any more
                break
            stop_at = min(cut, n_steps) if (cut is not None and cut > n) else n_steps
            if schedule.teaches_every_step:
                if not teaching:
                    link.subscribe(n, n * dt)
                    teaching = True
                n1 = stop_at
            elif n == 0:
                link.subscribe(0, 0.0)
                teaching = True
                n1 = min(schedule.first_steps, stop_at)
            else:
                n1 = min(n + schedule.check_every, stop_at, n_steps)
                above, u = check_while_taught(n) if teaching else check(n)
                if above is None:
                    # no u arrived: the edge cannot compare and keeps its mode; step n untaught
                    run_block(n, n + 1, False, link_on=False)
                    n += 1
                elif above:
                    if not teaching:
                        link.subscribe(n, n * dt)
                        teaching = True
                    # step n is taught with the u just received; the stream goes on from n + 1
                    rec.u_teacher[n] = u
                    rec.taught[n] = 1
                    run_block(n, n + 1, True, link_on=False)
                    n += 1
                else:
                    if teaching:
                        link.unsubscribe(n, n * dt)
                        teaching = False
                    run_block(n, n + 1, False, link_on=False)
                    n += 1
            if n < n1:
                # between the seed's periodic checks the checks are the monitor
                run_block(n, n1, teaching)
            n = max(n, n1)
            if progress is not None:
                progress(n, n_steps)

    try:
        run_schedule()
    except _RunEnded:
        pass
    if progress is not None:
        progress(n_steps, n_steps)
    return rec


def fallback_summary(rec: Records, gain: np.ndarray, energy_model) -> dict:
    """What the linear fallback did in a run: its gain, its interventions and its compute,
    counted as a conventional edge's (fp32, :func:`neuroedge.energy.models.lqr_ops`: one
    ``u = -K x``, ``m nx`` MACs, per step it drove the plant).

    Parameters
    ----------
    rec : Records
        The records of the steps run.
    gain : ndarray (m, nx)
    energy_model : EnergyModel

    Returns
    -------
    dict
        ``fallback_gain``, ``fallback_entries`` (times the monitor handed the plant to it),
        ``fallback_steps``, ``fallback_returns`` (times it handed control back to the
        network), ``fallback_macs``, ``fallback_energy_pJ``.
    """
    m, nx = gain.shape
    spans: list[list[int]] = []  # contiguous blocks make one intervention
    for a, b in rec.fallback:
        if spans and spans[-1][1] == a:
            spans[-1][1] = b
        else:
            spans.append([a, b])
    steps = sum(b - a for a, b in spans)
    ops = lqr_ops(m, nx)
    return {"fallback_gain": gain.tolist(), "fallback_entries": len(spans),
            "fallback_steps": int(steps),
            "fallback_returns": sum(b < rec.n_run for _, b in spans),
            "fallback_macs": int(steps * ops.mac),
            "fallback_energy_pJ": float(steps * ops.energy_pJ(energy_model))}


class _RunEnded(Exception):
    """Raised inside the loop when the run has failed and ends early (see ``stop``)."""


def stepped(plant, u: np.ndarray, nx: int) -> np.ndarray:
    """``plant.step(u)``: the plant's next state, checked to be ``nx`` numbers (a plant of the
    Python protocol whose ``step`` returns nothing, or too few states, is a named error: it
    read as NaN, or was broadcast into the records, and gave a wrong verdict).

    Parameters
    ----------
    plant : Plant
    u : ndarray (m,)
    nx : int

    Returns
    -------
    ndarray (nx,)
    """
    x = plant.step(u)
    if x is None:
        raise SimulationError(f"{type(plant).__name__}.step(u) returned None: it must return "
                             f"the plant's next state ({nx} values)")
    x = np.asarray(x, dtype=float)
    if x.shape != (nx,):
        raise SimulationError(f"{type(plant).__name__}.step(u) returned shape {x.shape}, "
                             f"expected ({nx},): the plant's next state")
    return x
