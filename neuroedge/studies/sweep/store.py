"""One run of a sweep, and the resume store: a JSON file per finished run.

Why a hand-written store and not ``joblib.Memory``: a sweep must resume from runs that an
interrupted sweep finished (Memory only caches whole calls it completed), must say which stored
runs it could not reuse and why (different scenario, overrides, unreadable), and must leave one
small, human-readable file per run (``N{N}_seed{seed}.json``) that other tools can read; Memory's
pickled, hash-named cache does none of that.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from neuroedge.config.scenario import from_dict
from neuroedge.errors import NeuroedgeError
from neuroedge.io import atomic_write
from neuroedge.sim.runner import run

RUN_FORMAT = "neuroedge-sweep-run/1"


@dataclass(frozen=True)
class _Task:
    N: int
    seed: int
    overrides: dict

    @property
    def name(self) -> str:
        return run_file_name(self.N, self.seed)


def run_file_name(N: int, seed: int) -> str:
    """File name of one stored run: ``N{N}_seed{seed}.json``.

    Parameters
    ----------
    N, seed : int

    Returns
    -------
    str
    """
    return f"N{N}_seed{seed}.json"


def _plain(v: Any) -> Any:
    """JSON-ready Python scalars (numpy scalars become Python ones)."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


def _canon(v: Any) -> str:
    return json.dumps(_plain(v), sort_keys=True, default=str)


def summary_digest(summary: dict) -> str:
    """SHA-256 of a run's summary as stored (canonical JSON): a stored run whose summary no
    longer matches it (a metric lost or edited) is run again, not put in the medians.

    Parameters
    ----------
    summary : dict

    Returns
    -------
    str
    """
    return hashlib.sha256(_canon(summary).encode()).hexdigest()


_LAST_REFERENCE: dict = {}  # this process's last cloud reference (see _run_one)
_BASE: dict = {}  # this process's last validated base scenario, by its canonical TOML


def _base_scenario(raw: dict):
    """``from_dict(raw)``, validated once per process for the runs of one sweep (each run's
    N and seed are validated again by ``with_overrides``)."""
    key = _canon(raw)
    if _BASE.get("key") != key:
        _BASE["scn"], _BASE["key"] = from_dict(raw), key
    return _BASE["scn"]


def _run_one(raw: dict, N: int, seed: int, overrides: dict, compare_free: bool) -> dict:
    """Worker: one call of :func:`neuroedge.sim.run`; the summary, not the data.

    A :class:`NeuroedgeError` (e.g. the plant diverging for one seed) is recorded as the run's
    ``error`` with an empty summary; any other exception propagates and stops the sweep.
    """
    t0 = time.perf_counter()
    try:
        # the runs of a sweep usually share their cloud (N and seed are the edge's): the
        # reference of this process's last run is reused when its digest says it is this one
        res = run(_base_scenario(raw), overrides=overrides, compare_free=compare_free,
                  cloud_reference=_LAST_REFERENCE.get("ref"))
        if res.cloud_reference is not None:
            _LAST_REFERENCE["ref"] = res.cloud_reference
        summary, error = _plain(res.summary), None
    except NeuroedgeError as exc:
        summary, error = {}, str(exc)
    return {"N": N, "seed": seed, "summary": summary, "error": error,
            "run_time_s": time.perf_counter() - t0}


def _record(raw: dict, task: _Task, compare_free: bool, result: dict) -> dict:
    return {
        "format": RUN_FORMAT,
        "N": task.N,
        "seed": task.seed,
        "scenario": _plain(raw),
        "overrides": _plain(task.overrides),
        "compare_free": bool(compare_free),
        "error": result["error"],
        "run_time_s": result["run_time_s"],
        "finished_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "summary": result["summary"],
        "summary_sha256": summary_digest(result["summary"]),
    }


def _store(runs_dir: Path, rec: dict) -> None:
    path = runs_dir / run_file_name(rec["N"], rec["seed"])
    text = json.dumps(rec, indent=1) + "\n"
    atomic_write(path, lambda p: Path(p).write_text(text))


def _load_stored(runs_dir: Path, raw: dict, tasks: list[_Task], compare_free: bool
                 ) -> tuple[dict, list[str]]:
    """Stored runs that match the sweep, and a reason for each stored run that does not."""
    found, stale = {}, []
    want_raw = _canon(raw)
    for t in tasks:
        path = runs_dir / t.name
        if not path.is_file():
            continue
        try:
            rec = json.loads(path.read_text())
            if not isinstance(rec, dict) or rec.get("format") != RUN_FORMAT:
                raise ValueError("not a neuroedge sweep run")
        except (OSError, ValueError) as exc:
            stale.append(f"{t.name}: unreadable ({exc})")
            continue
        if (rec.get("N"), rec.get("seed")) != (t.N, t.seed):
            stale.append(f"{t.name}: records N={rec.get('N')}, seed={rec.get('seed')}")
        elif _canon(rec.get("scenario")) != want_raw:
            stale.append(f"{t.name}: recorded for a different scenario")
        elif _canon(rec.get("overrides")) != _canon(t.overrides):
            stale.append(f"{t.name}: recorded with different overrides "
                         f"({_canon(rec.get('overrides'))})")
        elif bool(rec.get("compare_free")) != bool(compare_free):
            stale.append(f"{t.name}: recorded with compare_free={rec.get('compare_free')}")
        elif not isinstance(rec.get("summary"), dict):
            stale.append(f"{t.name}: has no summary")
        elif rec.get("summary_sha256") != summary_digest(rec["summary"]):
            stale.append(f"{t.name}: its summary does not match its checksum (damaged, edited "
                         f"or written by an older neuroedge)")
        elif rec.get("error"):  # a failure is run again (the code or the machine may differ)
            stale.append(f"{t.name}: failed before ({rec['error']})")
        else:
            found[(t.N, t.seed)] = rec
    return found, stale
