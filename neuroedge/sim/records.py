"""Per-step records of a run, shared by the closed loop and the rehearsal."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Records:
    """Per-step records of one run (index n: control step n, at t = n dt)."""

    t: np.ndarray  # (n,)
    x: np.ndarray  # (n+1, nx) plant state
    u_hat: np.ndarray  # (n, m) the network's output at the end of step n: its reproduction of u
    u_applied: np.ndarray  # (n, m) its output at the start of step n, held on the plant
    u_teacher: np.ndarray  # (n, m) the u the edge received (0 where none)
    taught: np.ndarray  # (n,) uint8: feedback and learning on
    received: np.ndarray  # (n,) uint8: a u from the cloud arrived at this step
    checks: np.ndarray  # (n,) uint8: a threshold check was made at this step
    k: np.ndarray  # (n,) feedback gain in force
    spikes: np.ndarray  # (n, N) spikes per neuron and step
    omega_row: np.ndarray  # (n, Nb) first row of Omega_s at the end of each step
    u_plant: np.ndarray  # (n, m) what the plant received (u_applied after the edge shield)
    obs: np.ndarray | None = None  # (n+1, nx + nf) the basis' observation (learned avoidance)
    n_end: int = -1  # steps actually run (< n when the run ended early: diverged)
    safe_from: int | None = None  # first step in the edge's safe mode
    ready_at: int | None = None  # step of the first readiness check that passed
    handover_at: int | None = None  # step at which the edge went on its own (handover or cut)

    @property
    def n_run(self) -> int:
        return self.t.size if self.n_end < 0 else self.n_end

    def truncated(self) -> Records:
        """The records of the steps actually run (all of them unless the run ended early)."""
        n = self.n_run
        if n == self.t.size:
            return self
        return Records(
            t=self.t[:n], x=self.x[:n + 1], u_hat=self.u_hat[:n], u_applied=self.u_applied[:n],
            u_teacher=self.u_teacher[:n], taught=self.taught[:n], received=self.received[:n],
            checks=self.checks[:n], k=self.k[:n], spikes=self.spikes[:n],
            omega_row=self.omega_row[:n], u_plant=self.u_plant[:n],
            obs=None if self.obs is None else self.obs[:n + 1], n_end=n,
            safe_from=self.safe_from, ready_at=self.ready_at, handover_at=self.handover_at)

    def kernel_view(self) -> dict:
        return {"x": self.x if self.obs is None else self.obs, "u_hat": self.u_hat,
                "u_applied": self.u_applied, "spikes": self.spikes,
                "omega_row": self.omega_row}


def allocate(n: int, nx: int, m: int, N: int, Nb: int, dt: float, x0) -> Records:
    x = np.zeros((n + 1, nx))
    x[0] = x0
    return Records(
        t=np.arange(n) * dt, x=x, u_hat=np.zeros((n, m)), u_applied=np.zeros((n, m)),
        u_teacher=np.zeros((n, m)),
        taught=np.zeros(n, np.uint8), received=np.zeros(n, np.uint8),
        checks=np.zeros(n, np.uint8), k=np.zeros(n), spikes=np.zeros((n, N), np.int16),
        omega_row=np.zeros((n, Nb)), u_plant=np.zeros((n, m)),
    )
