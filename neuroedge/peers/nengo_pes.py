"""Nengo's PES-learned controller on a neuroedge scenario (a peer baseline).

The network, built the way a Nengo user would build it with Nengo's own objects and defaults::

    plant Node --x/x_s--> Ensemble(N LIF) --decoders (PES)--> u Node --u_hat*u_s--> plant Node
         \\                                                     |
          `--- error = (u_hat - u_teacher)/u_s, 0 after cut ---> conn.learning_rule

* **Ensemble**: ``n_neurons`` ``nengo.LIF()`` neurons with Nengo's defaults (tau_rc = 20 ms,
  tau_ref = 2 ms, intercepts Uniform(-1, 1), random unit encoders, radius 1, max rates
  Uniform(200, 400) Hz) representing the scaled plant state ``x / x_s``.
* **Decoded connection** ensemble -> output node, started at zero (``function`` = 0) and
  learned online by ``nengo.PES(learning_rate)`` (Nengo's default ``pre_synapse``, a 5 ms
  lowpass on the activities). Its ``synapse`` (a lowpass) smooths ``u_hat``.
* **Error**: Nengo's sign convention, ``error = actual - target = (u_hat - u_teacher) / u_s``,
  so PES moves the decoders by ``-learning_rate * dt / N * error * activities``. After
  ``cut_time`` the error input is zero: no teacher and no learning.
* **Teacher**: the cloud's policy (the scenario's controller from
  :func:`~neuroedge.sim.assembly.build_controller`; ``u = -K x`` for LQR) evaluated on the
  **plant's measured state** at every control step. Feeding it needs the state to go up the link
  and ``u`` to come down: one message each way per taught control step.
* **Plant**: the scenario's plant (:func:`~neuroedge.sim.assembly.build_plant`), stepped by
  its exact zero-order-hold ``step(u)`` inside the plant ``nengo.Node``, driven by the ensemble's
  ``u_hat`` from t = 0. With a Nengo ``dt`` finer than the scenario's control step the plant is
  sampled and held: at the first Nengo step of each control step ``k`` the node advances the
  plant with the previous control step's ``u``, samples the current ``u_hat`` as ``u_k`` (held
  over the control step, the plant's ZOH) and evaluates the teacher on ``x_k``; during the
  control step it outputs the measured ``x_k`` and the error ``u_hat(t) - u_teacher_k``.
  ``u_hat`` reaches the plant one Nengo step after the spikes that made it (the synapse is
  Nengo's only way to close the loop).

Choices, measured on the rendezvous (N = 100, teacher on for the whole run, 10 ms steps unless
said; seed 0 for the sweeps, seeds 0-4 for the values picked):

* **Max rates.** Nengo's LIF emits at most one spike per step (its output is ``1/dt`` for a
  spike), so at ``dt`` = 10 ms no neuron fires above 100 Hz and Nengo's default 200-400 Hz
  neurons saturate where their current is high: about 40-50 % of the N x steps slots carry a
  spike. Saturated neurons are a constant, noise-free output, and the default rates were the
  most accurate of those tried: Uniform(20, 40) Hz, i.e. at most 0.4 spikes per step, gave 5x
  fewer spikes but >= 10 % error at every learning rate and synapse tried; (50, 100) and
  (100, 200) were worse than (200, 400) and less stable. The default is therefore Nengo's.
* **Synapse.** Nengo's 5 ms default is shorter than a 10 ms step and leaves the spike noise in
  ``u_hat``: 14 % error at learning rate 1e-4, no tracking at all (error >= 100 %) from 3e-4.
  150 ms (``synapse``) is the default: 2.6-2.7 % at 10 ms steps with learning rate 3e-3
  (100 ms: 3.0-3.2 % at 1e-3; 200 ms: 2.9 % at 3e-3). At 1 ms steps the same settings give
  2.3 % (seed 0), Nengo's 5 ms synapse 6 % at 3e-4.
* **Learning rate** 3e-3. Nengo's default 1e-4 learns too slowly (10-11 %); from 5e-3 some
  seeds oscillate once ``u`` is near zero (5e-3: 2.6-3.5 %; 1e-2: 3.5 % to 1,400 %).
* **Scales.** ``x_s`` (``state_scale``) defaults to ``sqrt(nx) * max_t |x_ref,i(t)|`` per
  component, so that ``|x / x_s| <= 1`` on the cloud's reference path (inside the ensemble's
  radius); 1x or 4x ``max_t |x_ref,i|`` changed the error by < 0.1 percentage point.
  ``u_s`` (``u_scale``) defaults to ``max_t |u_ref,i(t)|`` per component, so that the decoded
  quantity is of order 1 (the learning rate is then in those units).

The reference backend runs every step through Python (``nengo.Simulator``,
``progress_bar=False``); ``wall_s`` is the simulator's build plus run.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from neuroedge.config.scenario import Scenario, load_scenario
from neuroedge.errors import NeuroedgeError
from neuroedge.sim.assembly import assemble
from neuroedge.sim.metrics import cut_metrics, normalized_error, obstacle_metrics

INSTALL_HINT = "nengo is not installed: pip install 'neuroedge[peers]'"
DEFAULT_LEARNING_RATE = 3e-3
"""PES learning rate chosen on the rendezvous (module docstring)."""
DEFAULT_SYNAPSE = 0.15
"""Lowpass time constant (s) of the learned connection (module docstring)."""
DEFAULT_MAX_RATES = (200.0, 400.0)
"""Nengo's default ``max_rates`` distribution, Uniform(200, 400) Hz."""


def available() -> bool:
    """Whether ``nengo`` can be imported.

    Returns
    -------
    bool
    """
    try:
        import nengo  # noqa: F401
    except ImportError:
        return False
    return True


def _nengo():
    try:
        import nengo
    except ImportError:
        raise NeuroedgeError(INSTALL_HINT) from None
    return nengo


def _scale(name: str, value, default: np.ndarray) -> np.ndarray:
    if value is None:
        s = np.asarray(default, dtype=float).copy()
        s[~(s > 0)] = 1.0
        return s
    s = np.broadcast_to(np.asarray(value, dtype=float), default.shape).copy()
    if not np.all(np.isfinite(s) & (s > 0)):
        raise NeuroedgeError(f"{name} must be positive and finite, got {value!r}")
    return s


def run_pes(
    scenario: Scenario | str | Path,
    *,
    seed: int = 0,
    n_neurons: int = 100,
    dt: float | None = None,
    cut_time: float | None = None,
    learning_rate: float = DEFAULT_LEARNING_RATE,
    state_scale=None,
    u_scale=None,
    progress=None,
    max_rates: tuple[float, float] = DEFAULT_MAX_RATES,
    synapse: float | None = DEFAULT_SYNAPSE,
    weights_every: float | None = None,
) -> dict:
    """Run Nengo's PES-learned controller on ``scenario`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario, str or Path
        A scenario or a built-in name (``"rendezvous"``). Its plant, controller, ``dt`` and
        duration are used; its ``[network]`` and ``[link]`` tables are not.
    seed : int
        Seed of the Nengo network (encoders, intercepts, max rates, initial voltages).
    n_neurons : int
        Neurons in the ensemble.
    dt : float, optional
        Nengo's time step (default: the scenario's control step). Must divide the control step;
        the plant is held over its own control step.
    cut_time : float, optional
        Time (s) after which the error input is zero (no teacher, no learning). Default: the
        teacher is on for the whole run.
    learning_rate : float
        PES learning rate (Nengo's default is 1e-4; see the module docstring).
    state_scale : float or array_like, optional
        ``x_s``: the ensemble represents ``x / x_s``. Default ``sqrt(nx) max_t |x_ref,i|``.
    u_scale : float or array_like, optional
        ``u_s``: the decoders produce ``u / u_s``. Default ``max_t |u_ref,i|``.
    progress : callable, optional
        ``progress(n_done, n_total)`` in control steps.
    max_rates : (low, high)
        Uniform max-rate distribution (Hz); default Nengo's (200, 400).
    synapse : float or None
        Lowpass time constant (s) of the learned connection (default 0.15; Nengo's is 0.005).
    weights_every : float, optional
        Also probe the learned connection's decoders every ``weights_every`` seconds
        (``result["weights"]``, shape (samples, m, N), at ``result["weights_t"]``).

    Returns
    -------
    dict
        ``t`` (n,) control-step times; ``x``, ``x_ref`` (n, nx) plant and cloud reference at
        those times, ``x_final``, ``x_ref_final`` (nx,) after the last step (as in neuroedge's
        dataset); ``u_teacher`` (n, m) the cloud's u for the plant's state at every
        step (fed to PES only before ``cut_time``); ``u_hat`` (n, m) the decoded u sampled at
        the first Nengo step of each control step; ``u_applied`` (n, m) the u the plant's
        ``step`` received for each control step (held over it: ``u_hat`` of the same step);
        ``spikes`` (int), ``spikes_per_neuron`` (N,); ``metrics`` (neuroedge summary keys);
        ``params`` (every choice made).

    Raises
    ------
    NeuroedgeError
        If nengo is not installed, or a parameter is invalid.
    """
    nengo = _nengo()
    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    ctrl_dt, n = scn.dt, scn.n_steps
    sim_dt = ctrl_dt if dt is None else float(dt)
    if not (np.isfinite(sim_dt) and sim_dt > 0):
        raise NeuroedgeError(f"dt must be a positive number, got {dt!r}")
    hold = int(round(ctrl_dt / sim_dt))
    if hold < 1 or abs(hold * sim_dt - ctrl_dt) > 1e-9 * ctrl_dt:
        raise NeuroedgeError(f"dt ({sim_dt}) must divide the scenario's control step ({ctrl_dt})")
    if int(n_neurons) < 1:
        raise NeuroedgeError(f"n_neurons must be >= 1, got {n_neurons}")
    if not (np.isfinite(learning_rate) and learning_rate >= 0):
        raise NeuroedgeError(f"learning_rate must be >= 0, got {learning_rate!r}")
    cut = n if cut_time is None else int(np.clip(round(float(cut_time) / ctrl_dt), 0, n))
    rates = tuple(float(r) for r in max_rates)
    if not (len(rates) == 2 and 0 < rates[0] <= rates[1]):
        raise NeuroedgeError(f"max_rates must be (low, high) with 0 < low <= high, got {rates}")

    sysm = assemble(scn.with_overrides({"simulation.cloud": "model"}))
    plant, obstacles, policy, cloud, x0 = (sysm.plant, sysm.obstacles, sysm.policy, sysm.cloud,
                                           sysm.x0)
    nx, m = plant.n_states, plant.n_inputs
    xs = _scale("state_scale", state_scale, np.sqrt(nx) * np.abs(cloud.x_ref).max(axis=0))
    us = _scale("u_scale", u_scale, np.abs(cloud.u_ref).max(axis=0))

    x_rec = np.empty((n + 1, nx))
    u_hat = np.empty((n, m))
    u_applied = np.empty((n, m))  # what plant.step received for each control step
    u_teacher = np.empty((n, m))
    out = np.zeros(nx + m)
    every = max(1, n // 100)
    state = {"k": -1, "teach": np.zeros(m)}

    def plant_fn(t, u_in):
        """One Nengo step: input u_hat / u_s; output [x_k / x_s, error]."""
        j = int(round(t / sim_dt)) - 1  # Nengo's first step is at t = dt
        k = j // hold
        if k >= n:  # past the run (not reached with run_steps)
            return out
        if k != state["k"]:  # first Nengo step of control step k
            if k > 0:
                u_applied[k - 1] = u_hat[k - 1]
                plant.step(u_applied[k - 1])
            xk = np.asarray(plant.state, dtype=float)
            x_rec[k] = xk
            u_hat[k] = u_in * us
            u_teacher[k] = np.asarray(policy(xk, k * ctrl_dt), dtype=float).reshape(m)
            state["k"], state["teach"] = k, u_teacher[k] / us
            out[:nx] = xk / xs
            if progress is not None and (k + 1) % every == 0:
                progress(k + 1, n)
        out[nx:] = (u_in - state["teach"]) if k < cut else 0.0
        return out

    with nengo.Network(seed=seed) as model:
        plant_node = nengo.Node(plant_fn, size_in=m, size_out=nx + m, label="plant")
        ens = nengo.Ensemble(int(n_neurons), nx, neuron_type=nengo.LIF(),
                             max_rates=nengo.dists.Uniform(*rates), label="state")
        u_node = nengo.Node(size_in=m, label="u_hat")
        nengo.Connection(plant_node[:nx], ens, synapse=None)
        conn = nengo.Connection(ens, u_node, function=lambda x: np.zeros(m), synapse=synapse,
                                learning_rule_type=nengo.PES(learning_rate=learning_rate))
        nengo.Connection(u_node, plant_node, synapse=None)
        nengo.Connection(plant_node[nx:], conn.learning_rule, synapse=None)
        p_spikes = nengo.Probe(ens.neurons, synapse=None)
        p_w = (nengo.Probe(conn, "weights", sample_every=weights_every)
               if weights_every else None)

    t0 = time.perf_counter()
    with nengo.Simulator(model, dt=sim_dt, progress_bar=False, seed=seed) as sim:
        t_build = time.perf_counter() - t0
        try:
            sim.run_steps(n * hold)
        except nengo.exceptions.SimulationError as exc:
            raise NeuroedgeError(f"the Nengo run diverged (learning_rate={learning_rate}): "
                                 f"{exc}") from None
        wall = time.perf_counter() - t0
        spk = np.asarray(sim.data[p_spikes])
        weights = np.asarray(sim.data[p_w]) if p_w is not None else None
        weights_t = sim.trange(sample_every=weights_every) if p_w is not None else None
    if n > 0:
        u_applied[n - 1] = u_hat[n - 1]
        x_rec[n] = plant.step(u_applied[n - 1])
    else:
        x_rec[n] = x0
    counts = spk.sum(axis=0) * sim_dt  # Nengo's spike output is amplitude / dt for one step
    per_neuron = np.rint(counts).astype(np.int64)
    if np.any(np.abs(counts - per_neuron) > 1e-6):
        raise NeuroedgeError("Nengo's spike output did not convert to whole counts")
    spikes = int(per_neuron.sum())

    if not np.all(np.isfinite(x_rec)):
        raise NeuroedgeError("the plant state became NaN or inf during the run")
    metrics = _metrics(scn, x_rec, cloud.x_ref, u_teacher, u_hat, cut, spikes, wall)
    if obstacles:
        metrics.update(obstacle_metrics(obstacles, ctrl_dt, x_rec, cloud.x_ref)[0])
    metrics.update({"build_s": t_build, "nengo_steps": n * hold,
                    "nengo_steps_per_s": n * hold / (wall - t_build) if wall > t_build else 0.0,
                    "spike_fraction": spikes / (int(n_neurons) * n * hold)})
    res = {
        "t": np.arange(n) * ctrl_dt, "x": x_rec[:-1], "x_ref": cloud.x_ref[:-1],
        "x_final": x_rec[-1], "x_ref_final": cloud.x_ref[-1], "u_teacher": u_teacher,
        "u_hat": u_hat, "u_applied": u_applied, "u_ref": cloud.u_ref, "spikes": spikes,
        "spikes_per_neuron": per_neuron,
        "metrics": metrics,
        "params": {"scenario": scn.name, "seed": seed, "n_neurons": int(n_neurons),
                   "dt": sim_dt, "control_dt": ctrl_dt, "hold": hold,
                   "cut_time": None if cut_time is None else float(cut_time),
                   "learning_rate": float(learning_rate), "max_rates": list(rates),
                   "synapse": synapse, "pre_synapse": 0.005, "neuron": "LIF(tau_rc=0.02, "
                   "tau_ref=0.002)", "intercepts": "Uniform(-1, 1)",
                   "state_scale": xs.tolist(), "u_scale": us.tolist(),
                   "backend": f"nengo {nengo.__version__} reference"},
    }
    if weights is not None:
        res["weights"], res["weights_t"] = weights, weights_t
    return res


def _metrics(scn, x, x_ref, u, u_hat, cut, spikes, wall) -> dict:
    """neuroedge's summary keys, same definitions (``u`` = the teacher's u)."""
    n = u.shape[0]
    dev = np.linalg.norm(x - x_ref, axis=1)
    x0n = float(np.linalg.norm(x_ref[0]))
    err = u - u_hat
    s = {
        "normalized_control_error": normalized_error(u, u_hat),
        "control_mse": float(np.mean(err**2)),
        "control_rmse": float(np.sqrt(np.mean(err**2))),
        "state_deviation_max": float(dev.max()),
        "state_deviation_max_rel_x0": float(dev.max() / x0n) if x0n > 0 else float("nan"),
        "spikes": spikes,
        "energy_pJ": spikes * scn.energy.pJ_per_spike,
        "wall_s": wall,
        "messages_down": int(cut),
        "messages_up": int(cut),
        "link_duty_cycle": cut / n if n else float("nan"),
        "steps": n,
    }
    if cut < n:
        s["cut_time"] = cut * scn.dt
    s.update(cut_metrics(x, x_ref, u, u_hat, cut))
    return s
