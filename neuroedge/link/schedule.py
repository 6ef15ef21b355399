"""When the edge talks to the cloud (seed section 3.2, Fig. 2)."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from neuroedge.errors import NeuroedgeError

#: how a periodic check decides that the edge needs the teacher (``link.check``)
CHECKS = {
    "seed": "any |e_j| > e_th_j at the step checked (the seed's literal check)",
    "predictive": "any |e_j| > e_th_j at the step checked, or the error extrapolated to the "
                  "next check with u's rate of change between the last two checks, or the sum "
                  "of the signed e_j of the checks since the edge was last taught exceeds "
                  "check_sum x e_th_j",
}


KINDS = ("seed", "always", "cut", "teach", "handover", "gated")


def _check_counts(first_steps, check_every, check, check_sum) -> None:
    """A schedule's counts and check rule, or a one-line error."""
    for v in (first_steps, check_every):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 1:
            raise NeuroedgeError("link.first_steps and link.check_every must be >= 1")
    if check not in CHECKS:
        raise NeuroedgeError(f"link.check must be one of {tuple(CHECKS)}, got {check!r}")
    if isinstance(check_sum, bool) or not (isinstance(check_sum, int | float)
                                           and math.isfinite(check_sum) and check_sum > 0):
        raise NeuroedgeError(f"link.check_sum must be a number > 0, got {check_sum!r}")


@dataclass(frozen=True)
class Schedule:
    """A link schedule.

    ``seed``: taught at every step for the first ``first_steps`` steps; then every
    ``check_every`` steps the edge asks the cloud for ``u`` and compares: if any
    ``|e_j| > e_th_j`` it is taught (feedback and learning on, ``u`` received every step) until a
    later check finds the error below threshold; otherwise it runs on its own until the next
    check. ``always``: the teacher every step. ``cut:T``: the seed schedule until time ``T`` (s),
    then no link at all. ``handover:T``: taught at every step; from ``first_steps`` on, every
    ``check_every`` steps the edge asks for a readiness check and hands over (teaching off, the
    link still up) at the first check that passes; in any case the link is cut at ``T``.
    ``gated``: the cloud's ``u`` and the feedback ``k D^T e`` at every step (the link streams
    the whole run), while the seed's threshold check (first ``first_steps`` steps, then every
    ``check_every`` steps) switches only the learning of eq. (10) on and off. It saves no
    communication at all: it contradicts the seed's claim that the edge talks to the cloud only
    to check, and is kept because it is the reading under which the seed's figures reproduce.

    ``check`` is how a periodic check of the ``seed`` and ``cut:T`` schedules decides (see
    :data:`CHECKS`): ``"seed"`` compares the error of the one step checked with ``e_th`` (the
    seed's literal rule); ``"predictive"`` (the default) also asks for the teacher when the
    error extrapolated to the next check, ``e_j + (du_j/dt) * check_every * dt`` with ``du/dt``
    from the u received at the last two checks, exceeds ``e_th`` (the plant would integrate
    that drift until the next check), or when the signed ``e_j`` of the checks since the edge
    was last taught add up to more than ``check_sum * e_th_j`` (an offset below ``e_th`` that
    the plant integrates cannot accumulate unseen).

    Parameters
    ----------
    kind : {"seed", "always", "cut", "teach", "handover", "gated"}
    cut_time : float
        ``T`` of the cut schedules (s); inf otherwise.
    first_steps : int
        Steps taught at the start.
    check_every : int
        Steps between periodic checks.
    check : {"seed", "predictive"}
    check_sum : float
        Threshold multiple of the summed check errors (``predictive``).
    """

    kind: str
    cut_time: float = math.inf
    first_steps: int = 50
    check_every: int = 50
    check: str = "predictive"
    check_sum: float = 10.0

    def __post_init__(self):
        """The same checks as :meth:`parse`, for a schedule built directly (``Schedule("seed",
        first_steps=-1)`` ran a 1 s run for minutes, its memory growing)."""
        if self.kind not in KINDS:
            raise NeuroedgeError(f"link schedule kind must be one of {KINDS}, got {self.kind!r}")
        _check_counts(self.first_steps, self.check_every, self.check, self.check_sum)
        T = self.cut_time
        if self.kind in ("cut", "teach", "handover") and not (
                isinstance(T, int | float) and math.isfinite(T) and T >= 0):
            raise NeuroedgeError(f"link schedule {self.kind}: its time must be >= 0 s, got {T!r}")

    @classmethod
    def parse(cls, text: str, first_steps: int = 50, check_every: int = 50,
              check: str = "predictive", check_sum: float = 10.0) -> Schedule:
        """A schedule from its text (``seed``, ``always``, ``gated``, ``cut:T``, ``teach:T``,
        ``handover:T``), or a one-line error.

        Parameters
        ----------
        text : str
        first_steps, check_every : int
            As for :class:`Schedule` (>= 1).
        check : str
            One of :data:`CHECKS`.
        check_sum : float
            > 0.

        Returns
        -------
        Schedule
        """
        s = str(text).strip()
        _check_counts(first_steps, check_every, check, check_sum)
        if s in ("seed", "always", "gated"):
            return cls(s, math.inf, first_steps, check_every, check, float(check_sum))
        kind, _, arg = s.partition(":")
        if kind in ("cut", "teach", "handover") and arg:
            try:
                T = float(arg)
            except ValueError:
                T = math.nan
            if not (math.isfinite(T) and T >= 0):
                raise NeuroedgeError(f"link schedule {s!r}: T in '{kind}:T' must be a time >= 0")
            return cls(kind, T, first_steps, check_every, check, float(check_sum))
        raise NeuroedgeError(
            f"unknown link schedule {s!r}; expected 'seed', 'always', 'gated', 'cut:T', 'teach:T' "
            "or 'handover:T'"
        )

    @property
    def teaches_every_step(self) -> bool:
        """Whether the cloud's u reaches the edge at every step until any cut (``gated``
        streams it every step but is run by its own loop: its checks gate the learning)."""
        return self.kind in ("always", "teach", "handover")

    def __str__(self) -> str:
        return (f"{self.kind}:{self.cut_time:g}" if self.kind in ("cut", "teach", "handover")
                else self.kind)

    def cut_step(self, dt: float) -> int | None:
        """First control step with no link (cut schedules).

        Parameters
        ----------
        dt : float
            Control period (s).

        Returns
        -------
        int or None
            None for schedules without a cut.
        """
        if self.kind in ("cut", "teach", "handover"):
            return math.ceil(self.cut_time / dt - 1e-9)
        return None
