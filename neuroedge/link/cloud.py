"""The cloud side: a controller and the cloud's own model of the plant."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from neuroedge.errors import NeuroedgeError

CLOUD_MODES = ("model", "measured")


def own_loop(policy, name: str):
    """``policy``'s method ``name`` (a closed loop it runs itself, e.g. ``rollout_many``) if it
    is the loop of the policy's own ``__call__``, else None: a subclass that changes
    ``__call__`` without redefining ``name`` would run its base class's loop.

    Parameters
    ----------
    policy : callable
    name : str

    Returns
    -------
    callable or None
    """
    def owner(attr):
        return next((c for c in type(policy).__mro__ if attr in vars(c)), None)

    loop, call = owner(name), owner("__call__")
    if loop is None or (call is not None and not issubclass(loop, call)):
        return None
    return getattr(policy, name)


def controller_u(policy, x: np.ndarray, t: float, m: int) -> np.ndarray:
    """``policy(x, t)`` as ``m`` floats, or a one-line error naming what the controller did
    (called as ``policy(x, t)``? returned None, too many or too few inputs, not numbers?).

    Parameters
    ----------
    policy : callable
    x : ndarray (nx,)
    t : float
        (s)
    m : int
        The plant's inputs.

    Returns
    -------
    ndarray (m,)
        Not checked for finiteness (a loop checks once, after it: NaN propagates).
    """
    try:
        value = policy(x, t)
    except TypeError as exc:  # a signature that takes no (x, t), or a TypeError inside it
        raise NeuroedgeError(f"controller(x, t) failed at t = {t:g}: {exc} (a controller is "
                             "called as policy(x, t))") from exc
    if value is None:
        raise NeuroedgeError(f"the controller returned None at t = {t:g}, expected {m} "
                             "input(s)")
    u = as_input(value, t)
    if u.size != m:
        raise NeuroedgeError(f"the controller returned {u.size} inputs at t = {t:g}, "
                             f"expected {m}")
    return u


def policy_loop(policy, Ad: np.ndarray, Bd: np.ndarray, x0: np.ndarray, dt: float,
                n: int) -> tuple[np.ndarray, np.ndarray]:
    """The closed loop ``u = policy(x, t)``, ``x+ = Ad x + Bd u`` from ``x0``, one checked call
    (:func:`controller_u`) per step; a non-finite ``u`` is an error naming its time.

    Parameters
    ----------
    policy : callable
    Ad, Bd : ndarray
    x0 : ndarray (nx,)
    dt : float
    n : int
        Steps.

    Returns
    -------
    x : ndarray (n + 1, nx)
    u : ndarray (n, m)
    """
    m = Bd.shape[1]
    x = np.empty((n + 1, x0.size))
    u = np.empty((n, m))
    x[0] = x0
    for i in range(n):
        u[i] = controller_u(policy, x[i], i * dt, m)
        x[i + 1] = Ad @ x[i] + Bd @ u[i]
    check_finite_u(u, dt)
    return x, u


def check_finite_u(u: np.ndarray, dt: float) -> None:
    """A loop's inputs must be finite: else a one-line error at the first non-finite step.

    Parameters
    ----------
    u : ndarray (n, m)
        The inputs, a row per step.
    dt : float
        The step (s), for the error's time.
    """
    bad = ~np.isfinite(u).all(axis=1)  # checked once, after the loop (NaN propagates)
    if bad.any():
        raise NeuroedgeError(
            f"the controller returned a non-finite u at t = {np.argmax(bad) * dt:g}")


def as_input(value, t: float) -> np.ndarray:
    """A controller's output as a float vector, or a one-line error.

    Parameters
    ----------
    value : array_like
        What ``policy(x, t)`` returned.
    t : float
        When (s), for the error.

    Returns
    -------
    ndarray (m,)
    """
    try:
        return np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise NeuroedgeError(
            f"the controller returned {value!r} at t={t:g}, not a vector of numbers") from None


def reference_digest(policy, Ad, Bd, x0, dt: float, n_steps: int) -> str | None:
    """A digest of everything the cloud's closed loop on its model depends on, or None when
    the policy cannot name it (no ``reference_key()``, or it returns None).

    Parameters
    ----------
    policy : callable
        The cloud's policy; its ``reference_key()`` names its parameters.
    Ad, Bd : ndarray
        The cloud's model.
    x0 : ndarray
        Initial state.
    dt : float
    n_steps : int

    Returns
    -------
    str or None
        SHA-256 (hex) of the policy's key and the loop's arguments, every array by dtype,
        shape and bytes: equal digests mean the same loop, bit for bit.
    """
    key = policy.reference_key() if hasattr(policy, "reference_key") else None
    if key is None:
        return None
    h = hashlib.sha256()

    def feed(v):
        if isinstance(v, tuple | list):
            h.update(f"({len(v)}".encode())
            for e in v:
                feed(e)
        elif isinstance(v, np.ndarray):
            h.update(f"a{v.dtype.str}{v.shape}".encode())
            h.update(np.ascontiguousarray(v).tobytes())
        else:
            h.update(f"{type(v).__name__}:{v!r};".encode())

    feed((key, np.asarray(Ad, dtype=float), np.asarray(Bd, dtype=float),
          np.asarray(x0, dtype=float), float(dt), int(n_steps)))
    return h.hexdigest()


@dataclass(frozen=True)
class CloudReference:
    """The cloud's closed loop on its model as one run computed it, for another run whose
    cloud is the same (its digest is checked there: :class:`CloudService` ``shared=``).

    Attributes
    ----------
    digest : str
        :func:`reference_digest` of the cloud that computed it.
    x : ndarray (n_steps + 1, nx)
        ``x_ref``.
    u : ndarray (n_steps, m)
        ``u_ref``.
    policy_logs : dict
        The policy's ``log_state()`` right after the loop (its counters and logs, which the
        run's summary reports); empty for a policy that keeps none (no ``log_state``).
    """

    digest: str
    x: np.ndarray
    u: np.ndarray
    policy_logs: dict


class CloudService:
    """What the cloud computes: the teacher ``u``.

    Parameters
    ----------
    policy : callable
        ``u = policy(x, t)``.
    Ad, Bd : ndarray
        The cloud's model of the plant (exact ZOH matrices at ``dt``).
    x0 : ndarray
        Initial state of the cloud's model.
    dt : float
    n_steps : int
    mode : {"model", "measured"}
        ``model``: the teacher is the cloud's own closed loop on its model (the seed's "cloud"
        states), open loop as far as the plant is concerned. ``measured``: the cloud computes
        ``u = policy(x, t)`` from the plant's measured state sent up the link.
    shared : CloudReference, optional
        The reference another run computed. Used (not computed again) when its digest is
        this cloud's (:func:`reference_digest`: the same policy, model, ``x0``, ``dt`` and
        ``n_steps``, bit for bit); a policy with logs then takes them over (``adopt_rollout``).
        Any other is refused: the reference is computed here.

    Attributes
    ----------
    x_ref, u_ref : ndarray
        The reference (:meth:`reference`).
    reused : bool
        Whether ``x_ref`` and ``u_ref`` came from ``shared``.
    shared : CloudReference or None
        This cloud's reference for another run (None when the policy cannot name what its
        loop depends on).
    """

    def __init__(self, policy, Ad, Bd, x0, dt, n_steps, mode="model",
                 shared: CloudReference | None = None):
        if mode not in CLOUD_MODES:
            raise NeuroedgeError(f"cloud mode must be one of {CLOUD_MODES}, got {mode!r}")
        self.policy, self.Ad, self.Bd = policy, Ad, Bd
        self.dt, self.n_steps, self.mode = float(dt), int(n_steps), mode
        x0 = np.asarray(x0, dtype=float)
        digest = reference_digest(policy, Ad, Bd, x0, self.dt, self.n_steps)
        self.reused = shared is not None and digest is not None and shared.digest == digest
        if self.reused:
            self.x_ref, self.u_ref = shared.x.copy(), shared.u.copy()
            adopt = getattr(policy, "adopt_rollout", None)  # a policy with logs takes them
            if adopt is not None:
                adopt(shared.policy_logs, x0, Ad, Bd, self.n_steps)
        else:
            self.x_ref, self.u_ref = self.reference(x0)
        self.shared = None if digest is None else CloudReference(
            digest, self.x_ref.copy(), self.u_ref.copy(),
            policy.log_state() if hasattr(policy, "log_state") else {})

    def reference(self, x0):
        """The cloud's closed loop on its own model from ``x0``.

        Parameters
        ----------
        x0 : ndarray (nx,)

        Returns
        -------
        x_ref : ndarray (n_steps + 1, nx)
        u_ref : ndarray (n_steps, m)
        """
        rollout = own_loop(self.policy, "rollout")
        if rollout is None:  # a call per step, each checked
            return policy_loop(self.policy, self.Ad, self.Bd, x0, self.dt, self.n_steps)
        x, u = rollout(x0, self.Ad, self.Bd, self.n_steps)  # its own closed loop (compiled)
        check_finite_u(u, self.dt)
        return x, u

    def episodes(self, x0s: np.ndarray, duration: float, sample_dt: float):
        """Rehearsal episodes of the cloud's closed loop on its own model, sampled every
        ``sample_dt`` from 0 to ``duration`` inclusive.

        Parameters
        ----------
        x0s : ndarray (E, nx)
            Initial states, one per episode.
        duration : float
            Episode length (s).
        sample_dt : float
            Sample period (s; rounded to whole control steps).

        Returns
        -------
        ts : ndarray (S,)
            Sample times within an episode (s).
        xs : ndarray (E, S, nx)
        us : ndarray (E, S, m)
        """
        n = int(round(duration / self.dt))
        every = max(int(round(sample_dt / self.dt)), 1)
        idx = np.arange(0, n + 1, every)
        rollout_many = own_loop(self.policy, "rollout_many")
        if rollout_many is not None:  # every episode at once (the same numbers)
            x, u = rollout_many(x0s, self.Ad, self.Bd, n + 1)
            bad = ~np.isfinite(u).all(axis=(0, 2))
            if bad.any():
                raise NeuroedgeError(f"the controller returned a non-finite u at "
                                     f"t={np.argmax(bad) * self.dt:g} in a rehearsal episode")
            return idx * self.dt, x[:, idx], u[:, idx]
        xs, us = [], []
        saved = self.n_steps
        try:
            self.n_steps = n + 1
            for x0 in np.atleast_2d(x0s):
                x, u = self.reference(np.asarray(x0, dtype=float))
                xs.append(x[idx])
                us.append(u[idx])
        finally:
            self.n_steps = saved
        return idx * self.dt, np.array(xs), np.array(us)

    def control(self, step: int, state=None) -> np.ndarray:
        """The teacher ``u`` at ``step`` (from the plant's ``state`` in measured mode).

        Parameters
        ----------
        step : int
        state : ndarray, optional
            The measured state (measured mode; ignored in model mode).

        Returns
        -------
        ndarray (m,)
        """
        if self.mode == "model" or state is None:
            return self.u_ref[step]
        return as_input(self.policy(np.asarray(state), step * self.dt), step * self.dt)
