"""Files on disk: every result is written to a temporary file and renamed into place, so a
crash never leaves a half-written file that looks complete."""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np


def atomic_write(path: str | Path, write: Callable[[str], None]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary's name is drawn before the file is created (``O_CREAT | O_EXCL``, retried
    on a clash), so an interruption (Ctrl-C) at any moment leaves no file whose name is
    unknown: the temporary is removed on the way out. (Holding SIGINT back around
    :func:`tempfile.mkstemp` did not do that in a process with other threads, such as
    OpenBLAS's: the kernel hands the signal to a thread that does not block it.)

    Parameters
    ----------
    path : str or Path
        The file to write (its folder is created).
    write : callable
        ``write(tmp_path)`` writes the content.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = None
    try:  # from here on the temporary, once it exists, has a name this frame holds
        for _ in range(100):
            tmp = str(path.parent / f".{path.stem}.{secrets.token_hex(6)}{path.suffix}")
            try:
                os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
                break
            except FileExistsError:
                tmp = None
        else:
            raise FileExistsError(f"no free temporary name beside {path}")
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically.

    Parameters
    ----------
    path : str or Path
    text : str

    Returns
    -------
    Path
    """
    return atomic_write(path, lambda p: Path(p).write_text(text))


def write_json(path: str | Path, obj) -> Path:
    """Write ``obj`` as indented JSON to ``path`` atomically (NumPy scalars as numbers; a NaN
    or an infinity as ``null``: JSON has neither, and ``NaN`` tokens make the file unreadable
    to strict parsers).

    Parameters
    ----------
    path : str or Path
    obj : object
        Anything :func:`json.dumps` takes.

    Returns
    -------
    Path
    """
    text = json.dumps(_finite_or_null(obj), indent=2, default=float, allow_nan=False)
    return write_text(path, text + "\n")


def _finite_or_null(v):
    """``v`` with every non-finite float (NumPy's too) replaced by None, containers copied."""
    if isinstance(v, dict):
        return {k: _finite_or_null(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_finite_or_null(x) for x in v]
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.ndarray):
        return _finite_or_null(v.tolist())
    return v


#: an axes drawing more points than this has its lines and collections embedded in an SVG as
#: an image (its axes, ticks and text stay vector): a 20,000-step run's weights would be MBs
SVG_MAX_POINTS = 10_000
#: whether :func:`save_figure` writes the SVG beside a PNG when its caller does not say
#: (:func:`vector_figures` switches it for a block)
VECTOR_FIGURES = True


@contextlib.contextmanager
def vector_figures(enabled: bool):
    """Within the block, :func:`save_figure` writes the SVG beside a PNG only if ``enabled``
    (for figures that no page shows: they cost as much again as the PNG).

    Parameters
    ----------
    enabled : bool

    Returns
    -------
    contextlib.AbstractContextManager
        The block's context (it yields nothing).
    """
    global VECTOR_FIGURES
    before, VECTOR_FIGURES = VECTOR_FIGURES, bool(enabled)
    try:
        yield
    finally:
        VECTOR_FIGURES = before


def _rasterize_dense(fig) -> None:
    """Mark the data of every axes of ``fig`` with more than :data:`SVG_MAX_POINTS` points
    for rasterizing in a vector format."""
    for ax in fig.axes:
        if ax.name == "3d":  # matplotlib cannot rasterize 3-D artists
            continue
        n = sum(len(ln.get_xydata()) for ln in ax.lines)
        n += sum(len(c.get_offsets()) for c in ax.collections)
        if n > SVG_MAX_POINTS:
            for a in (*ax.lines, *ax.collections):
                a.set_rasterized(True)


def save_figure(fig, path: str | Path, dpi: int = 120, vector: bool | None = None,
                tight: bool = True) -> Path:
    """Save a matplotlib figure atomically and close it; a PNG gets an SVG beside it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
    dpi : int
        Of a raster format.
    vector : bool, optional
        Also write ``path`` with the suffix ``.svg`` when ``path`` is a PNG (the vector
        figure a page links beside the raster one); None: :data:`VECTOR_FIGURES`.
    tight : bool
        Crop to the drawn area (``bbox_inches="tight"``); off for a figure laid out by
        matplotlib's constrained layout, which fits itself.

    Returns
    -------
    Path
        ``path``.
    """
    import matplotlib.pyplot as plt

    kw = {"bbox_inches": "tight"} if tight else {}
    path = Path(path)
    try:
        atomic_write(path, lambda p: fig.savefig(p, dpi=dpi, **kw))
        if (VECTOR_FIGURES if vector is None else vector) and path.suffix.lower() == ".png":
            _rasterize_dense(fig)
            atomic_write(path.with_suffix(".svg"),
                         lambda p: fig.savefig(p, format="svg", dpi=dpi, **kw))
        return path
    finally:
        plt.close(fig)


def check_output_dir(path: str | Path, what: str = "--out") -> Path:
    """Check, before anything runs, that ``path`` is (or can become) a writable folder.

    Nothing is created: the nearest existing folder on the way is probed with a temporary file
    that is removed at once.

    Parameters
    ----------
    path : str or Path
        The output folder.
    what : str
        How the error names it (the option).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    NeuroedgeError
        ``path`` or one of its parents is a file, or the folder cannot be written.
    """
    from neuroedge.errors import NeuroedgeError

    path = Path(path)
    existing = path
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        where = "is a file" if existing == path else f"lies under a file ({existing})"
        raise NeuroedgeError(f"{what} {path} {where}, not a folder")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        raise NeuroedgeError(f"{what} {path}: cannot write in {existing} ({exc.strerror})") \
            from None
    return path
