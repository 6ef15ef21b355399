"""The edge's divergence monitor and its safe mode (beyond the seed).

The monitor runs on the edge and sees only what the edge sees: its measured state ``x`` in
the network's units ``z = x / x_s``. While the edge is taught it records the envelope of the
states it was taught in (per component, ``env_i = max |z_i|``; the rehearsal box counts too).
While it drives the plant on its own it reviews its state every ``monitor_every`` control
steps and raises an event when

* ``left-envelope``: some ``|z_i| > envelope_factor * env_i`` (the network is extrapolating
  outside what it was taught), or
* ``growing``: ``|z|`` has grown by more than ``growth_factor`` above the smallest ``|z|``
  seen since the edge went autonomous, and is above ``growth_floor * |env|`` (under the
  cloud's stabilising policy the state decays; a growing state is the error proxy that needs
  no teacher).

On an event the edge asks the cloud back if the link is up (teaching resumes), else it enters
the scenario's safe mode: ``linear`` (the default: the linear state feedback ``u = -K x`` whose
gain the cloud sent at set-up; the network runs on beside it, and gets control back at the
first review of the monitor that passes again, :meth:`Monitor.passes`), ``zero`` (u = 0 to the
run's end; passively safe for the CW plant and any open-loop stable plant) or ``hold`` (the
last u the edge applied, held to the run's end).

The run's verdict is :mod:`neuroedge.sim.verdict`'s (its rules: ``docs/verdicts.md``).
"""

from __future__ import annotations

import math

import numpy as np

from neuroedge.config.specs import SafetyParams


class Monitor:
    """The edge's divergence monitor (see the module docstring).

    Parameters
    ----------
    params : SafetyParams
    x_scale : ndarray (nx,)
        The network's state scale ``x_s``: the monitor works in ``z = x / x_s``.
    """

    def __init__(self, params: SafetyParams, x_scale):
        self.params = params
        self.x_scale = np.asarray(x_scale, dtype=float)
        self.env = np.zeros(self.x_scale.size)
        self.events: list[dict] = []
        self._zmin = math.inf

    def taught(self, x: np.ndarray) -> None:
        """Widen the envelope by the states ``x`` (k, nx) the edge was taught at.

        Parameters
        ----------
        x : ndarray, shape (k, nx)
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.size:
            z = np.abs(x / self.x_scale)
            z = z[np.all(np.isfinite(z), axis=1)]
            if z.size:
                self.env = np.maximum(self.env, z.max(axis=0))
        self._zmin = math.inf  # a new autonomous period starts after teaching

    def widen(self, box) -> None:
        """Widen the envelope by a box ``|x_i| <= box_i`` (the rehearsal box).

        Parameters
        ----------
        box : array_like, shape (nx,)
        """
        self.env = np.maximum(self.env, np.abs(np.asarray(box, dtype=float)) / self.x_scale)

    def envelope(self) -> np.ndarray:
        """The envelope in ``z`` units, each component floored at 10 % of the largest.

        Returns
        -------
        ndarray
        """
        top = float(self.env.max()) if self.env.size else 0.0
        if top <= 0:
            return np.ones_like(self.env)
        return np.maximum(self.env, 0.1 * top)

    def review(self, x: np.ndarray, n0: int, dt: float) -> tuple[int, str] | None:
        """Review the autonomous states ``x`` (k, nx) of steps ``n0 .. n0 + k - 1``; the
        first event ``(step, reason)`` or None. Only the last state of the block is judged
        (the monitor looks every ``monitor_every`` steps), the running minimum uses all.

        Parameters
        ----------
        x : ndarray, shape (k, nx)
            The states.
        n0 : int
            Step of the first.
        dt : float
            Control period (s).

        Returns
        -------
        tuple (int, str) or None
            The step and the reason of the first event, or None.
        """
        return self.review_chunks(x, n0, max(len(x), 1), dt)

    def review_chunks(self, x: np.ndarray, n0: int, every: int, dt: float
                      ) -> tuple[int, str] | None:
        """:meth:`review` of the consecutive chunks of ``every`` rows of ``x`` (the last one may
        be shorter), one after the other, in one vectorized pass: the first event, and the
        monitor's state as after the reviews up to that chunk (none after it).

        Parameters
        ----------
        x : ndarray, shape (k, nx)
            The states of steps ``n0 .. n0 + k - 1``.
        n0 : int
        every : int
            Rows per review.
        dt : float

        Returns
        -------
        tuple (int, str) or None
        """
        p = self.params
        if not p.monitor or len(x) == 0:
            return None
        env = self.envelope()
        z = np.asarray(x, dtype=float) / self.x_scale
        with np.errstate(invalid="ignore", over="ignore"):
            zn = np.linalg.norm(z, axis=1)
        k = len(z)
        starts = np.arange(0, k, every)  # each chunk's first row
        ends = np.minimum(starts + every, k) - 1  # ... and its last
        last = z[ends]
        finite = np.all(np.isfinite(last), axis=1)
        with np.errstate(invalid="ignore"):
            ratio = np.max(np.abs(last) / env, axis=1)
        # the running minimum of |z| after each chunk (non-finite norms left out)
        zf = np.where(np.isfinite(zn), zn, math.inf)
        zmin = np.minimum.accumulate(np.minimum(np.minimum.reduceat(zf, starts), self._zmin))
        zlast = zn[ends]
        floor = p.growth_floor * float(np.linalg.norm(env))
        with np.errstate(invalid="ignore"):
            growing = (zlast > floor) & (zlast > p.growth_factor * zmin)
        left = finite & (ratio > p.envelope_factor)
        event = ~finite | left | growing
        if not event.any():
            self._zmin = float(zmin[-1])
            return None
        c = int(np.argmax(event))
        n = n0 + int(ends[c])
        if c > 0:
            self._zmin = float(zmin[c - 1])
        if not finite[c]:
            return self._event(n, dt, "non-finite", math.inf)
        if left[c]:
            return self._event(n, dt, "left-envelope", float(ratio[c]))
        self._zmin = float(zmin[c])
        return self._event(n, dt, "growing", float(zlast[c] / max(float(zmin[c]), 1e-300)))

    def passes(self, x: np.ndarray, n0: int, dt: float) -> bool:
        """Whether :meth:`review` of the states ``x`` (k, nx) raises no event, without
        recording one: the linear fallback's test for handing control back to the network
        (the same rules and the same running minimum of ``|z|`` as the autonomous reviews).

        Parameters
        ----------
        x : ndarray, shape (k, nx)
        n0 : int
        dt : float

        Returns
        -------
        bool
        """
        seen = len(self.events)
        passed = self.review(x, n0, dt) is None
        del self.events[seen:]
        return passed

    def _event(self, n: int, dt: float, reason: str, value: float):
        self.events.append({"step": int(n), "t": n * dt, "reason": reason,
                            "value": value if math.isfinite(value) else None})
        return n, reason

    def acted(self, action: str) -> None:
        """Record what the edge did on its last event (``cloud`` or ``safe-mode:<mode>``).

        Parameters
        ----------
        action : str
        """
        if self.events:
            self.events[-1]["action"] = action


def first_nonfinite(x: np.ndarray) -> int | None:
    """Index of the first row of ``x`` with a NaN or inf, or None.

    Parameters
    ----------
    x : ndarray

    Returns
    -------
    int or None
    """
    bad = ~np.all(np.isfinite(x), axis=1)
    return int(np.argmax(bad)) if bad.any() else None
