"""The Python API with the user's own plant and controller.

A plant without ``Ad``/``Bd`` is stepped from Python, one control step at a time; an LTI plant
inside the compiled kernel. Run on the same linear system, the two paths must agree.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

import neuroedge as ne
from neuroedge import NeuroedgeError
from neuroedge.link import InProcessLink, Kind
from neuroedge.link.messages import message_bytes

A = np.array([[0.0, 1.0], [-2.0, 0.0]])
B = np.array([[0.0], [1.0]])
K_WB = np.array([[np.sqrt(5.0) - 2.0, np.sqrt(2.0 * np.sqrt(5.0) - 3.0)]])  # closed form
DT = 0.01


class WrappedLinear:
    """The workbench as a plain Python plant: no Ad/Bd attributes, its own discretisation."""

    n_states, n_inputs, dt = 2, 1, DT

    def __init__(self, x0=(5.0, 2.0)):
        blk = np.zeros((3, 3))
        blk[:2, :2], blk[:2, 2:] = A, B
        E = expm(blk * DT)
        self._F, self._G = E[:2, :2], E[:2, 2:]
        self._x0 = np.array(x0, dtype=float)
        self.calls = 0
        self.reset()

    def reset(self, x0=None):
        self.state = self._x0.copy() if x0 is None else np.asarray(x0, dtype=float)
        return self.state

    def step(self, u):
        self.calls += 1
        self.state = self._F @ self.state + self._G @ np.asarray(u, dtype=float)
        return self.state


class Pendulum:
    """x = [theta, omega], theta'' = -g/l sin(theta) + u, integrated with RK4 over dt."""

    n_states, n_inputs, dt = 2, 1, DT

    def __init__(self):
        self.inputs = []
        self.reset()

    def reset(self, x0=None):
        self.state = np.array([0.5, 0.0]) if x0 is None else np.asarray(x0, dtype=float)
        return self.state

    @staticmethod
    def f(x, u):
        return np.array([x[1], -9.81 * np.sin(x[0]) + u])

    def step(self, u):
        u = float(np.asarray(u).reshape(-1)[0])
        self.inputs.append(u)
        x, h = self.state, self.dt
        k1 = self.f(x, u)
        k2 = self.f(x + h / 2 * k1, u)
        k3 = self.f(x + h / 2 * k2, u)
        k4 = self.f(x + h * k3, u)
        self.state = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return self.state


def test_public_api_names():
    for name in ne.__all__:
        assert hasattr(ne, name), name
    assert isinstance(ne.__version__, str)


@pytest.mark.parametrize("scenario, link", [("linear", "seed"), ("linear", "always"),
                                            ("linear-autonomy", "teach:0.6"),
                                            ("linear-autonomy", "cut:0.6")])
def test_python_plant_path_equals_the_lti_kernel_path(scenario, link):
    ov = {"simulation.duration": 1.0, "link.schedule": link}
    policy = ne.LQRController(A, B, np.eye(2), np.eye(1))
    fast = ne.run(scenario, plant=ne.LTIPlant(A, B, DT, [5.0, 2.0]), controller=policy,
                  overrides=ov)
    wrapped = WrappedLinear()
    assert not hasattr(wrapped, "Ad")
    slow = ne.run(scenario, plant=wrapped, controller=policy, overrides=ov,
                  cloud_model=ne.LTIPlant(A, B, DT, [5.0, 2.0]))  # not LTI: the cloud's model
    assert wrapped.calls == 100  # stepped from Python, once per control step
    f, s = fast.records, slow.records
    np.testing.assert_allclose(s.x, f.x, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(s.u_hat, f.u_hat, rtol=1e-9, atol=1e-11)
    # spike counts per step agree; which neuron fires may differ only among neurons whose
    # potentials tie to rounding (m = 1, fixed-norm decoders: columns D_i = +-|D_i|)
    np.testing.assert_array_equal(s.spikes.sum(axis=1), f.spikes.sum(axis=1))
    D = np.round(fast.dataset.decoder.values, 12)
    for col in np.unique(D, axis=1).T:
        same = np.all(D == col[:, None], axis=0)
        np.testing.assert_array_equal(s.spikes[:, same].sum(axis=1),
                                      f.spikes[:, same].sum(axis=1))
    if scenario == "linear":  # the rate basis never sees x: bit-identical network
        np.testing.assert_array_equal(s.spikes, f.spikes)
    np.testing.assert_array_equal(s.taught, f.taught)
    np.testing.assert_array_equal(s.received, f.received)
    # eq. (10): a row's update depends on D_i and e only, so the weights agree too
    np.testing.assert_allclose(slow.dataset.omega_s.values, fast.dataset.omega_s.values,
                               rtol=1e-8, atol=1e-10)
    for key in ("spikes", "messages_down", "messages_up", "weight_updates", "learning_windows"):
        assert slow.summary[key] == fast.summary[key], key
    assert slow.summary["normalized_control_error"] == pytest.approx(
        fast.summary["normalized_control_error"], rel=1e-8)
    assert f.spikes.sum() > 0


def test_own_nonlinear_plant_and_controller():
    calls = []

    def policy(x, t):
        calls.append(t)
        return -K_WB @ x

    plant = Pendulum()
    cloud_model = ne.LTIPlant([[0.0, 1.0], [-9.81, 0.0]], B, DT, [0.5, 0.0])
    res = ne.run("linear", plant=plant, controller=policy, cloud_model=cloud_model,
                 overrides={"simulation.duration": 1.0, "link.schedule": "always"})
    rec = res.records
    # the plant was stepped with the output read at the start of each step held over it
    # (u_applied[n] is the end-of-step output u_hat[n-1]): re-integrate it independently
    np.testing.assert_allclose(plant.inputs, rec.u_applied[:, 0], rtol=0, atol=0)
    np.testing.assert_allclose(rec.u_applied[1:, 0], rec.u_hat[:-1, 0], rtol=1e-12,
                               atol=1e-14)
    np.testing.assert_array_equal(rec.x[0], [0.5, 0.0])
    for i in range(100):
        sol = solve_ivp(lambda t, y, u=rec.u_applied[i, 0]: Pendulum.f(y, u), (0.0, DT), rec.x[i],
                        rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(rec.x[i + 1], sol.y[:, -1], rtol=0, atol=1e-9)
    # the teacher is the user's controller on the cloud's model (model mode)
    ds = res.dataset
    np.testing.assert_allclose(ds.u.values, -(ds.x_ref.values @ K_WB.T), rtol=1e-12)
    assert len(calls) >= 100
    assert rec.spikes.sum() > 0


def test_measured_mode_always_counts_an_up_message_per_taught_step():
    links = []

    def make_link(c, f, s):
        links.append(InProcessLink(c, f, seed=s))
        return links[-1]

    res = ne.run("linear", controller=lambda x, t: -K_WB @ x, link=make_link, overrides={
        "simulation.duration": 1.0, "simulation.cloud": "measured", "link.schedule": "always"})
    s, rec, n = res.summary, res.records, 100
    assert rec.taught.all()
    # up: HELLO (before t = 0), SUBSCRIBE, then the measured state at every step;
    # down: WELCOME, the SUBSCRIBE's ACK, a u for every state
    assert s["messages_up"] == 2 + n
    assert s["messages_down"] == 2 + n
    assert s["bytes_up"] == 2 * message_bytes(0) + n * message_bytes(2)
    log = links[0].log.table()
    states = log[log["kind"] == Kind.STATE]
    np.testing.assert_array_equal(states["step"], np.arange(n))
    # the teacher is the controller applied to the plant's measured state, not the model's
    np.testing.assert_allclose(rec.u_teacher, -(rec.x[:n] @ K_WB.T), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(res.dataset.u.values, rec.u_teacher, rtol=1e-12, atol=1e-15)
    assert not np.allclose(rec.x[:n], res.dataset.x_ref.values)


def test_measured_mode_seed_schedule_counts():
    # k = 0 and tiny eta: u_hat = 0, so the checks find |u| = 1 below e_th = 1e9 (never taught
    # after the first 50 steps)
    res = ne.run("linear", controller=lambda x, t: np.array([1.0]), overrides={
        "simulation.duration": 3.0, "simulation.cloud": "measured", "network.k": 0.0,
        "network.eta": 1e-6, "link.e_th": [1e9]})
    s = res.summary
    assert s["spikes"] == 0
    # up: HELLO, SUBSCRIBE, 50 states, the state at the check at 50 + UNSUBSCRIBE, requests
    # (with the state) at 100..250
    assert s["messages_up"] == 1 + 1 + 50 + 1 + 1 + 4
    # down: WELCOME, 2 ACKs, 50 u, a reply to each of the 5 checks
    assert s["messages_down"] == 1 + 2 + 50 + 5
    assert s["bytes_up"] == 3 * message_bytes(0) + 55 * message_bytes(2)
    assert s["taught_fraction"] == pytest.approx(50 / 300)
    assert s["weight_updates"] == 50 * 10


def test_write_result(tmp_path):
    res = ne.run("linear", overrides={"simulation.duration": 0.5})
    out = res.write(tmp_path / "r")
    assert json.loads((out / "summary.json").read_text())["steps"] == 50
    assert (out / "result.nc").stat().st_size > 0


class BadDt(WrappedLinear):
    dt = 0.02


class NaNState(WrappedLinear):
    def reset(self, x0=None):
        self.state = np.array([np.nan, 0.0])
        return self.state


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"plant": BadDt()}, "dt"),
        ({"plant": NaNState()}, "NaN"),
        ({"controller": lambda x, t: np.array([1.0, 2.0])}, "2 inputs at t = 0, expected 1"),
        ({"controller": lambda x, t: np.array([np.nan])}, "non-finite"),
        ({"overrides": {"link.e_th": [0.1, 0.1]}}, "link.e_th"),
        ({"overrides": {"network.bogus": 1}}, "network.bogus"),
    ],
)
def test_run_rejects_bad_inputs(kwargs, match):
    kwargs.setdefault("overrides", {})
    kwargs["overrides"] = {"simulation.duration": 0.2, **kwargs["overrides"]}
    with pytest.raises(NeuroedgeError, match=match):
        ne.run("linear", **kwargs)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_plant_that_diverges_is_reported():
    # u = 0 on a plant at +1000 /s: refused before it runs (the sampled loop's radius named)
    with pytest.raises(NeuroedgeError, match="does not stabilise its model.*spectral radius"):
        ne.run("linear", controller=lambda x, t: np.zeros(1), overrides={
            "simulation.duration": 1.0, "plant.A": [[1e3, 0.0], [0.0, 1e3]]})
