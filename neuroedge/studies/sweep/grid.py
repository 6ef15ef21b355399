"""The sweep's grid: sizes N and seeds, parsed from the command line or given as lists."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from numbers import Integral

from neuroedge.errors import NeuroedgeError


def _int_token(tok: str, what: str, text: str) -> int:
    tok = tok.strip()
    if not tok:
        raise NeuroedgeError(f"{what} {text!r}: empty entry")
    try:
        return int(tok, 10)
    except ValueError:
        raise NeuroedgeError(f"{what} {text!r}: {tok!r} is not an integer") from None


def parse_grid(text: str | int | Sequence[int]) -> list[int]:
    """Parse a grid of network sizes.

    Parameters
    ----------
    text : str, int or sequence of int
        ``"5:100:5"`` (start:stop:step, the stop included when the steps reach it),
        ``"5,10,30"`` (a list) or a single integer (``"30"`` or ``30``). A sequence of
        integers is checked like a list.

    Returns
    -------
    list of int
        The sizes, ascending.

    Raises
    ------
    NeuroedgeError
        On a non-integer entry, step <= 0, start > stop, a size < 1, an empty grid or a size
        given twice; the message names the problem.
    """
    what = "N grid"
    if isinstance(text, bool):
        raise NeuroedgeError(f"{what}: expected integers, got {text!r}")
    if isinstance(text, Integral):
        values = [int(text)]
        text = str(text)
    elif isinstance(text, str):
        s = text.strip()
        if not s:
            raise NeuroedgeError(f"{what} is empty; give e.g. 5:100:5, 5,10,30 or 30")
        if ":" in s:
            parts = s.split(":")
            if len(parts) != 3:
                raise NeuroedgeError(
                    f"{what} {text!r}: a range is start:stop:step (three integers)")
            start, stop, step = (_int_token(p, what, text) for p in parts)
            if step <= 0:
                raise NeuroedgeError(f"{what} {text!r}: step must be > 0, got {step}")
            if start > stop:
                raise NeuroedgeError(f"{what} {text!r}: start {start} is above stop {stop}")
            values = list(range(start, stop + 1, step))
        else:
            values = [_int_token(p, what, text) for p in s.split(",")]
    else:
        try:
            items = list(text)
        except TypeError:
            raise NeuroedgeError(f"{what}: expected a string or integers, got {text!r}") from None
        values = []
        for v in items:
            if isinstance(v, bool) or not isinstance(v, Integral):
                raise NeuroedgeError(f"{what}: {v!r} is not an integer")
            values.append(int(v))
        text = ",".join(map(str, values))
    if not values:
        raise NeuroedgeError(f"{what} {text!r} is empty")
    bad = [v for v in values if v < 1]
    if bad:
        raise NeuroedgeError(f"{what} {text!r}: network sizes must be >= 1, got {bad[0]}")
    if len(set(values)) != len(values):
        dup = next(v for v in values if values.count(v) > 1)
        raise NeuroedgeError(f"{what} {text!r}: N = {dup} is given twice")
    return sorted(values)


def parse_seeds(seeds: int | Iterable[int]) -> list[int]:
    """The seeds of a sweep: ``range(seeds)`` for an integer, else the given distinct integers.

    Parameters
    ----------
    seeds : int or iterable of int
        A count (>= 1) or the seeds themselves (each >= 0, none twice).

    Returns
    -------
    list of int

    Raises
    ------
    NeuroedgeError
        On a count < 1, a negative or non-integer seed, a repeated seed or an empty list.
    """
    if isinstance(seeds, bool):
        raise NeuroedgeError(f"seeds must be a count or a list of integers, got {seeds!r}")
    if isinstance(seeds, Integral):
        if seeds < 1:
            raise NeuroedgeError(f"seeds: the number of seeds must be >= 1, got {seeds}")
        return list(range(int(seeds)))
    if isinstance(seeds, str):
        raise NeuroedgeError(f"seeds must be a count or a list of integers, got {seeds!r}")
    try:
        out = list(seeds)
    except TypeError:
        raise NeuroedgeError(
            f"seeds must be a count or a list of integers, got {seeds!r}") from None
    if not out:
        raise NeuroedgeError("seeds: the list of seeds is empty")
    for s in out:
        if isinstance(s, bool) or not isinstance(s, Integral) or s < 0:
            raise NeuroedgeError(f"seeds: {s!r} is not an integer >= 0")
    out = [int(s) for s in out]
    if len(set(out)) != len(out):
        raise NeuroedgeError(f"seeds: {next(s for s in out if out.count(s) > 1)} is given twice")
    return out
