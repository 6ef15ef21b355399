"""Any Gymnasium environment with a ``Box`` action space as a plant (extra ``gym``).

The environment's own ``step`` is the plant; its observation is the state the edge measures.
Gymnasium is imported only when a :class:`GymPlant` is built, so the rest of neuroedge does not
need it (``pip install neuroedge[gym]``).
"""

from __future__ import annotations

import numpy as np

from neuroedge.errors import NeuroedgeError

ON_TERMINATED = ("hold", "nan")


class GymPlant:
    """A Gymnasium environment driven by the edge (plant protocol).

    Parameters
    ----------
    env : gymnasium.Env or str
        An environment, or an id for ``gymnasium.make``. Its action space must be a
        ``Box``; its observation (flattened, as float) is the state.
    dt : float, optional
        Control period (s); default the environment's own ``dt`` (``env.unwrapped.dt``).
    seed : int, optional
        Seed of the first ``reset``.
    on_terminated : {"hold", "nan"}
        After the environment reports ``terminated``: ``hold`` keeps the last observation
        (the plant stops moving), ``nan`` returns NaN, which ends a run with the verdict
        ``diverged`` (for environments whose termination means failure).
    **make_kwargs
        Passed to ``gymnasium.make`` when ``env`` is an id.

    Attributes
    ----------
    state : ndarray
        The current observation.
    n_states, n_inputs : int
    dt : float
    terminated, truncated : bool
        What the environment reported at the last step.
    """

    def __init__(self, env, dt: float | None = None, seed: int | None = 0,
                 on_terminated: str = "hold", **make_kwargs):
        try:
            import gymnasium
            from gymnasium.spaces import Box
        except ImportError:
            raise NeuroedgeError("GymPlant needs gymnasium: pip install 'neuroedge[gym]'") \
                from None
        if isinstance(env, str):
            try:
                env = gymnasium.make(env, **make_kwargs)
            except Exception as exc:  # gymnasium raises several types for unknown ids
                raise NeuroedgeError(f"gymnasium could not make {env!r}: {exc}") from None
        if not isinstance(env.action_space, Box):
            raise NeuroedgeError(
                f"GymPlant needs a Box action space, got {type(env.action_space).__name__}")
        if on_terminated not in ON_TERMINATED:
            raise NeuroedgeError(
                f"on_terminated must be one of {ON_TERMINATED}, got {on_terminated!r}")
        self.env = env
        self.on_terminated = on_terminated
        own = getattr(env.unwrapped, "dt", None)
        if dt is None:
            if own is None:
                raise NeuroedgeError("the environment has no dt: pass GymPlant(env, dt=...)")
            dt = own
        elif own is not None and abs(float(dt) - float(own)) > 1e-12 * max(1.0, float(own)):
            # every step is the environment's own: another dt mislabels the run's time axis
            raise NeuroedgeError(f"GymPlant(dt={float(dt):g}): the environment steps "
                                 f"{float(own):g} s at a time (leave dt out to use it)")
        self.dt = float(dt)
        self._shape = env.action_space.shape
        self.n_inputs = int(np.prod(self._shape))
        self._seed = seed
        self.reset()
        self.n_states = int(self.state.size)

    def reset(self, x0=None) -> np.ndarray:
        """Reset the environment (with the seed given at construction); ``x0`` is not
        supported by Gymnasium's API and must be None.

        Parameters
        ----------
        x0 : array_like, optional
            Not supported by every environment (see above).

        Returns
        -------
        ndarray
            The first observation.
        """
        if x0 is not None:
            raise NeuroedgeError("a Gymnasium environment cannot be reset to a given state")
        obs, _ = self.env.reset(seed=self._seed)
        self.terminated = self.truncated = False
        self.state = np.asarray(obs, dtype=float).reshape(-1).copy()
        return self.state

    def step(self, u) -> np.ndarray:
        """One environment step with action ``u`` (cast to the action space's shape and
        dtype; the environment applies its own bounds).

        Parameters
        ----------
        u : array_like
            The action.

        Returns
        -------
        ndarray
            The new observation.
        """
        if self.terminated:
            if self.on_terminated == "nan":
                self.state = np.full(self.n_states, np.nan)
            return self.state
        a = np.asarray(u, dtype=self.env.action_space.dtype).reshape(self._shape)
        obs, _, terminated, truncated, _ = self.env.step(a)
        self.terminated, self.truncated = bool(terminated), bool(truncated)
        self.state = np.asarray(obs, dtype=float).reshape(-1).copy()
        if self.terminated and self.on_terminated == "nan":
            self.state = np.full(self.n_states, np.nan)
        return self.state

    def close(self) -> None:
        """Close the environment."""
        self.env.close()
