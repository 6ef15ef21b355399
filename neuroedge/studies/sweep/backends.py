"""Where a sweep's runs execute: local worker processes (forked from this one where it can
fork, else joblib's loky), a dask cluster, or ray."""

from __future__ import annotations

import contextlib
import signal
import warnings
from collections.abc import Callable

from neuroedge.errors import NeuroedgeError
from neuroedge.studies.sweep.store import _run_one, _Task

BACKENDS = ("loky", "dask", "ray")
#: the thread-count variables loky sets for its workers
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


def check_backend(backend: str) -> str:
    """``backend`` if it is one of :data:`BACKENDS`, else a one-line error (checked here only).

    Parameters
    ----------
    backend : str

    Returns
    -------
    str
    """
    if backend not in BACKENDS:
        raise NeuroedgeError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    return backend


def _worker_ignores_sigint() -> None:
    """Initializer of each loky worker: a Ctrl-C in a terminal reaches the whole process group,
    and the parent alone acts on it (it cancels the sweep, kills the workers and says what was
    kept), so a worker must not print a KeyboardInterrupt traceback of its own. SIGTERM ends a
    worker at once (a forked one inherits the CLI's Ctrl-C handling of it)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextlib.contextmanager
def _backend(backend: str, jobs: int):
    """Enter joblib's configuration for ``backend``; yield ``(n_jobs, streams)``.

    ``streams`` says whether the backend can hand back results as they complete
    (``return_as="generator_unordered"``); ray's joblib backend cannot.
    """
    from joblib import parallel_config

    if backend == "loky":
        with parallel_config(backend="loky", n_jobs=jobs, initializer=_worker_ignores_sigint):
            yield jobs, True
    elif backend == "dask":
        try:
            import distributed
        except ImportError:
            raise NeuroedgeError(
                "backend 'dask' needs dask.distributed: pip install 'neuroedge[dask]'") from None
        try:
            client, own = distributed.default_client(), None
        except ValueError:  # no client yet: a local cluster with `jobs` single-threaded workers
            import logging

            cluster = distributed.LocalCluster(
                n_workers=jobs, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR)
            client = distributed.Client(cluster, set_as_default=False)
            own = cluster
        try:
            with parallel_config(backend="dask", client=client):
                yield -1, True
        finally:
            if own is not None:
                client.close()
                own.close()
    elif backend == "ray":
        try:
            import ray
            from ray.util.joblib import register_ray
        except ImportError:
            raise NeuroedgeError(
                "backend 'ray' needs ray, which is not installed: "
                "pip install 'neuroedge[ray]'") from None
        register_ray()
        started = not ray.is_initialized()
        if started:
            ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False)
        try:
            with parallel_config(backend="ray", n_jobs=jobs):
                yield jobs, False
        finally:
            if started:
                ray.shutdown()
    else:
        check_backend(backend)


def can_fork() -> bool:
    """Whether worker processes can be forked from this one: the platform forks and this
    process runs no other thread (forking a threaded process can deadlock).

    Returns
    -------
    bool
    """
    import multiprocessing
    import threading

    return "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1


def _worker_init(blas_threads: int) -> None:
    """Initializer of a worker of :func:`process_pool`: ignore Ctrl-C
    (:func:`_worker_ignores_sigint`) and use at most ``blas_threads`` BLAS threads, as loky's
    workers do. A fork keeps the parent's BLAS thread count, and ``jobs`` workers each with one
    thread per core oversubscribe the cores (the workbench sweep's runs on 2 cores took
    6.6-7.7 s so, against 3.9 s)."""
    import os

    from threadpoolctl import threadpool_limits

    _worker_ignores_sigint()
    for var in _THREAD_VARS:  # what loads later (scipy's own OpenBLAS, OpenMP) starts limited
        os.environ[var] = str(blas_threads)
    threadpool_limits(blas_threads)  # what is loaded already


def process_pool(jobs: int):
    """``jobs`` worker processes (a ``ProcessPoolExecutor``), forked from this one where it can
    fork (:func:`can_fork`: they start with what this process has imported and loaded), else
    fresh interpreters (``spawn``); each with ``cores // jobs`` BLAS threads and Ctrl-C left
    to this process. A worker that dies is an error (``BrokenProcessPool``), not a hang.

    Parameters
    ----------
    jobs : int
        ``-1``: one per CPU (joblib's convention).

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
    """
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    from joblib import effective_n_jobs

    n = effective_n_jobs(jobs)
    ctx = multiprocessing.get_context("fork" if can_fork() else "spawn")
    return ProcessPoolExecutor(n, mp_context=ctx, initializer=_worker_init,
                               initargs=(max(1, (os.cpu_count() or 1) // n),))


def _execute_forked(raw: dict, order: list[_Task], compare_free: bool, jobs: int,
                    on_result: Callable[[dict], None]) -> None:
    """``order``'s runs in the forked workers of :func:`process_pool`, results handed back as
    they finish; on an exception or Ctrl-C the workers are terminated (the finished runs are
    stored already)."""
    from concurrent.futures import as_completed

    pool = process_pool(jobs)
    futures, done = [], False
    try:
        futures = [pool.submit(_run_one, raw, t.N, t.seed, t.overrides, compare_free)
                   for t in order]
        # while the workers run: the libraries the gathering needs (xarray, pandas, dask
        # when installed, SciPy's netCDF writer: 0.5-1 s that came after the last run)
        import scipy.io  # noqa: F401
        import xarray  # noqa: F401

        for fut in as_completed(futures):
            on_result(fut.result())
        done = True
    finally:
        if not done:
            for fut in futures:
                fut.cancel()
            # the running ones too (no public way before Python 3.14's terminate_workers)
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.terminate()
        pool.shutdown(wait=True, cancel_futures=True)


def _execute(raw: dict, tasks: list[_Task], compare_free: bool, jobs: int, backend: str,
             on_result: Callable[[_Task, dict], None]) -> None:
    """Run ``tasks``; call ``on_result`` in this process as each one finishes."""
    check_backend(backend)
    if not tasks:
        return
    by_key = {(t.N, t.seed): t for t in tasks}
    if backend == "loky" and jobs == 1:  # in this process, in order
        for t in tasks:
            on_result(t, _run_one(raw, t.N, t.seed, t.overrides, compare_free))
        return
    # the largest networks first: the long runs start early and the short ones fill the tail
    order = sorted(tasks, key=lambda t: -t.N)
    if backend == "loky" and can_fork():
        _execute_forked(raw, order, compare_free, jobs,
                        lambda res: on_result(by_key[(res["N"], res["seed"])], res))
        return
    from joblib import Parallel, delayed

    calls = [delayed(_run_one)(raw, t.N, t.seed, t.overrides, compare_free) for t in order]
    with _backend(backend, jobs) as (n_jobs, streams):
        if streams:
            gen = Parallel(n_jobs=n_jobs, return_as="generator_unordered")(calls)
            try:
                for res in gen:
                    on_result(by_key[(res["N"], res["seed"])], res)
            finally:
                with warnings.catch_warnings():  # cancelling is the point: the sweep says
                    warnings.filterwarnings(      # what was kept, joblib need not warn
                        "ignore", message=r".*tasks which were still being processed",
                        category=UserWarning)
                    gen.close()  # on an exception: cancel what has not started
        else:  # store after every chunk of a few runs per worker
            chunk = max(1, n_jobs) * 4
            with Parallel(n_jobs=n_jobs) as par:
                for i in range(0, len(calls), chunk):
                    for res in par(calls[i:i + chunk]):
                        on_result(by_key[(res["N"], res["seed"])], res)
