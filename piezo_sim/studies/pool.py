"""
Independent offline jobs (tunings, runs) in a process pool, results in the order of the jobs.

The studies of the main job are many independent offline runs; on a machine with several
cores they go side by side. The robustness study has its own executor (checkpoints, Dask).

The workers come from a ``forkserver`` (:func:`context`) whose BLAS runs one thread: a pool
already fills the cores, and workers that each run the BLAS's own threads beside it took
twice as long for the same search. Forked from that server, not from the caller, a worker
also never inherits the caller's threads (rclpy's, a node's executor).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
import concurrent.futures
import contextlib
import multiprocessing
from multiprocessing import forkserver
import os
from typing import Any, TypeVar

J = TypeVar('J')
R = TypeVar('R')

ONE_THREAD = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')
"""The BLAS thread counts set to 1 in the pool's workers."""
PRELOAD = ['numpy', 'scipy.signal', 'piezo_sim.offline.runner']
"""Modules the forkserver imports once, so that each worker starts with them."""


def context() -> Any:
    """
    Return the ``forkserver`` context of the pools, its server started with one BLAS thread.

    The server is started once per process; it takes the environment of that moment, so the
    thread counts are set around its start and restored after.
    """
    ctx = multiprocessing.get_context('forkserver')
    saved = {name: os.environ.get(name) for name in ONE_THREAD}
    os.environ.update({name: '1' for name in ONE_THREAD})
    try:
        ctx.set_forkserver_preload(PRELOAD)
        forkserver.ensure_running()
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
    return ctx


def map_jobs(function: Callable[[J], R], jobs: Sequence[J], workers: int | None = None,
             cost: Callable[[J], float] | None = None,
             pool: concurrent.futures.Executor | None = None) -> list[R]:
    """
    Return ``[function(job) for job in jobs]``, computed in a process pool.

    ``workers``: processes of the pool (None: one per CPU; 1: no pool, in this process).
    ``cost``: a job's expected cost; the costliest are submitted first, so that a long job
    does not start last. ``pool``: an executor to use instead of a new one. ``function``
    and the jobs must be picklable (a module-level function, plain data).
    """
    if pool is None:
        if workers == 1 or len(jobs) < 2:
            return [function(job) for job in jobs]
        with executor(workers) as own:
            return map_jobs(function, jobs, workers, cost, own)
    order = sorted(range(len(jobs)), key=lambda i: -cost(jobs[i]) if cost else 0.0)
    futures = {index: pool.submit(function, jobs[index]) for index in order}
    return [futures[index].result() for index in range(len(jobs))]


@contextlib.contextmanager
def executor(workers: int | None) -> Iterator[concurrent.futures.Executor | None]:
    """
    Yield one process pool for several :func:`map_jobs` calls (a search's levels), then stop it.

    ``workers``: processes (None: one per CPU); 1 yields None, and :func:`map_jobs` with
    ``workers=1`` then computes in this process.
    """
    if workers == 1:
        yield None
        return
    processes = concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context())
    try:
        yield processes
    finally:
        processes.shutdown(cancel_futures=True)
