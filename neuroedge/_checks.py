"""Field-naming validators used across the package: every error names the field it checks."""

from __future__ import annotations

import numpy as np

from neuroedge.errors import NeuroedgeError


def as_matrix(name: str, value, shape: tuple[int | None, int | None]) -> np.ndarray:
    """Convert ``value`` to a finite float matrix of ``shape`` (None = any) or raise."""
    try:
        arr = np.atleast_2d(np.asarray(value, dtype=float))
    except (TypeError, ValueError) as exc:
        raise NeuroedgeError(f"{name} must be a numeric matrix: {exc}") from None
    if arr.ndim != 2:
        raise NeuroedgeError(f"{name} must be 2-D, got {arr.ndim}-D")
    for axis, want in enumerate(shape):
        if want is not None and arr.shape[axis] != want:
            raise NeuroedgeError(f"{name} has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise NeuroedgeError(f"{name} contains NaN or inf")
    return arr


def as_vector(name: str, value, n: int | None = None) -> np.ndarray:
    """Convert ``value`` to a finite float vector of length ``n`` (None = any) or raise."""
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise NeuroedgeError(f"{name} must be a numeric vector: {exc}") from None
    if n is not None and arr.size != n:
        raise NeuroedgeError(f"{name} has length {arr.size}, expected {n}")
    if not np.all(np.isfinite(arr)):
        raise NeuroedgeError(f"{name} contains NaN or inf")
    return arr


def as_positive(name: str, value) -> float:
    """A positive finite number, or a one-line error naming ``name``."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise NeuroedgeError(f"{name} must be a number, got {value!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise NeuroedgeError(f"{name} must be a positive finite number, got {value}")
    return value
