"""
Independent offline jobs (tunings, runs) in a process pool, results in the order of the jobs.

The studies of the main job are many independent offline runs; on a machine with several
cores they go side by side. The robustness study has its own executor (checkpoints, Dask).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import concurrent.futures
from typing import Any, TypeVar

J = TypeVar('J')
R = TypeVar('R')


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
    if pool is None and (workers == 1 or len(jobs) < 2):
        return [function(job) for job in jobs]
    order = sorted(range(len(jobs)), key=lambda i: -cost(jobs[i]) if cost else 0.0)
    own = pool is None
    executor: Any = (concurrent.futures.ProcessPoolExecutor(max_workers=workers) if own
                     else pool)
    try:
        futures = {index: executor.submit(function, jobs[index]) for index in order}
        return [futures[index].result() for index in range(len(jobs))]
    finally:
        if own:
            executor.shutdown(cancel_futures=True)
