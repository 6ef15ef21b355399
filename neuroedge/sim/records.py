"""Per-step records of a run, shared by the closed loop and the rehearsal."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from neuroedge.errors import SimulationError


@dataclass
class Records:
    """Per-step records of one run (index n: control step n, at t = n dt).

    Attributes
    ----------
    t : ndarray
        (n,).
    x : ndarray
        (n+1, nx) plant state.
    u_hat : ndarray
        (n, m) the network's output at the end of step n: its reproduction of u.
    u_applied : ndarray
        (n, m) its output at the start of step n, held on the plant.
    u_teacher : ndarray
        (n, m) the u the edge received (0 where none).
    taught : ndarray
        (n,) uint8: feedback and learning on.
    received : ndarray
        (n,) uint8: a u from the cloud arrived at this step.
    checks : ndarray
        (n,) uint8: a threshold check was made at this step.
    k : ndarray
        (n,) feedback gain in force.
    spikes : ndarray
        (n, N) int64 spikes per neuron and step (cannot overflow).
    omega_row : ndarray
        (n, Nb) first row of Omega_s at the end of each step.
    u_plant : ndarray
        (n, m) what the plant received (u_applied after the edge shield).
    obs : ndarray or None
        (n+1, nx + nf) the basis' observation (learned avoidance).
    n_end : int
        Steps actually run (< n when the run ended early: diverged).
    safe_from : int or None
        First step in the edge's safe mode.
    fallback : list of (int, int)
        The blocks of steps ``[start, end)`` the linear fallback drove the plant.
    ready_at : int or None
        Step of the first readiness check that passed.
    handover_at : int or None
        Step at which the edge went on its own (handover or cut).
    ready_checks : list of (int, bool or None)
        The readiness checks as the edge saw them: the step and whether the cloud's answer
        said ready (None: no answer arrived).
    """

    t: np.ndarray  # (n,)
    x: np.ndarray  # (n+1, nx) plant state
    u_hat: np.ndarray  # (n, m) the network's output at the end of step n: its reproduction of u
    u_applied: np.ndarray  # (n, m) its output at the start of step n, held on the plant
    u_teacher: np.ndarray  # (n, m) the u the edge received (0 where none)
    taught: np.ndarray  # (n,) uint8: feedback and learning on
    received: np.ndarray  # (n,) uint8: a u from the cloud arrived at this step
    checks: np.ndarray  # (n,) uint8: a threshold check was made at this step
    k: np.ndarray  # (n,) feedback gain in force
    spikes: np.ndarray  # (n, N) int64 spikes per neuron and step (cannot overflow)
    omega_row: np.ndarray  # (n, Nb) first row of Omega_s at the end of each step
    u_plant: np.ndarray  # (n, m) what the plant received (u_applied after the edge shield)
    obs: np.ndarray | None = None  # (n+1, nx + nf) the basis' observation (learned avoidance)
    n_end: int = -1  # steps actually run (< n when the run ended early: diverged)
    safe_from: int | None = None  # first step in the edge's safe mode
    # the linear fallback's blocks of steps [start, end) (safety.safe_mode = "linear")
    fallback: list = field(default_factory=list)
    handover_at: int | None = None  # step at which the edge went on its own (handover or cut)
    # the readiness checks as the edge saw them: (step, passed), passed None if no answer came
    ready_checks: list = field(default_factory=list)

    @property
    def ready_at(self) -> int | None:
        """Step of the first readiness check that passed (None: none did)."""
        return next((n for n, ok in self.ready_checks if ok), None)

    @property
    def n_run(self) -> int:
        """Steps actually run."""
        return self.t.size if self.n_end < 0 else self.n_end

    def truncated(self) -> Records:
        """The records of the steps actually run (all of them unless the run ended early).

        Returns
        -------
        Records
        """
        n = self.n_run
        if n == self.t.size:
            return self
        return Records(
            t=self.t[:n], x=self.x[:n + 1], u_hat=self.u_hat[:n], u_applied=self.u_applied[:n],
            u_teacher=self.u_teacher[:n], taught=self.taught[:n], received=self.received[:n],
            checks=self.checks[:n], k=self.k[:n], spikes=self.spikes[:n],
            omega_row=self.omega_row[:n], u_plant=self.u_plant[:n],
            obs=None if self.obs is None else self.obs[:n + 1], n_end=n,
            safe_from=self.safe_from, handover_at=self.handover_at,
            fallback=[(a, min(b, n)) for a, b in self.fallback if a < n],
            ready_checks=[c for c in self.ready_checks if c[0] <= n])

    def kernel_view(self) -> dict:
        """The arrays the kernel writes in place (``x`` is the observation when learned
        avoidance adds features).

        Returns
        -------
        dict
        """
        return {"x": self.x if self.obs is None else self.obs, "u_hat": self.u_hat,
                "u_applied": self.u_applied, "spikes": self.spikes,
                "omega_row": self.omega_row}


#: dtype of the per-step spike counts: a greedy neuron may fire up to
#: ``MAX_GREEDY_SPIKES`` x ``substeps`` times in a step, more than an int16 (or int32) holds.
SPIKE_DTYPE = np.int64


def allocate(n: int, nx: int, m: int, N: int, Nb: int, dt: float, x0) -> Records:
    """Zeroed records of a run of ``n`` steps.

    Parameters
    ----------
    n : int
        Control steps.
    nx, m : int
        State and input dimensions.
    N, Nb : int
        Neurons and basis functions.
    dt : float
        Control period (s).
    x0 : array_like
        Initial state.

    Returns
    -------
    Records
    """
    x = np.zeros((n + 1, nx))
    x[0] = x0
    return Records(
        t=np.arange(n) * dt, x=x, u_hat=np.zeros((n, m)), u_applied=np.zeros((n, m)),
        u_teacher=np.zeros((n, m)),
        taught=np.zeros(n, np.uint8), received=np.zeros(n, np.uint8),
        checks=np.zeros(n, np.uint8), k=np.zeros(n), spikes=np.zeros((n, N), SPIKE_DTYPE),
        omega_row=np.zeros((n, Nb)), u_plant=np.zeros((n, m)),
    )


def estimate_bytes(n: int, nx: int, m: int, N: int, Nb: int) -> int:
    """Memory a run of ``n`` steps needs, roughly: its records and its network's matrices.

    Parameters
    ----------
    n : int
        Control steps.
    nx, m : int
        State and input dimensions.
    N, Nb : int
        Neurons and basis functions.

    Returns
    -------
    int
        Bytes (float64 everywhere; the spike counts are int64).
    """
    per_step = (nx + 1) + 5 * m + 6 + N + Nb  # x, u_*, flags and k, spikes, omega_row
    network = 2 * N * N + 2 * N * Nb + max(N, nx) * Nb + m * N + 16 * (N + Nb)
    return 8 * (n * per_step + 2 * network)  # x2: the kernel's working copies


def available_bytes() -> int | None:
    """Memory available to this process now (``MemAvailable`` of /proc/meminfo, else the
    physical memory), or None when unknown.

    Returns
    -------
    int or None
    """
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


#: a run whose records need less than this is not checked (any machine that runs it has it)
SMALL_RUN_BYTES = 64 << 20


def check_memory(n: int, nx: int, m: int, N: int, Nb: int) -> None:
    """Refuse a run that cannot fit in memory, before anything is allocated.

    Parameters
    ----------
    n : int
        Control steps.
    nx, m : int
        State and input dimensions.
    N, Nb : int
        Neurons and basis functions.

    Raises
    ------
    NeuroedgeError
        The estimate (:func:`estimate_bytes`) exceeds the memory available.
    """
    need = estimate_bytes(n, nx, m, N, Nb)
    if need < SMALL_RUN_BYTES:
        return  # not worth reading /proc/meminfo for (twice a run)
    have = available_bytes()
    if have is not None and need > have:
        raise SimulationError(
            f"the run needs about {_size(need)} of memory (network.N = {N}, Nb = {Nb}, "
            f"{n} steps), more than the {_size(have)} available: lower network.N or the "
            "duration")


def _size(b: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if b < 1024 or unit == "TiB":
            return f"{b:.3g} {unit}"
        b /= 1024
    return f"{b:.3g} TiB"
