"""
Several ``bringup`` runs at a time, each in its own ROS domain (``demo``, the excitations).

A lockstep run gives the same bag whatever else runs beside it, so independent runs can
share a machine's cores; what they must not share is a ROS domain (the nodes of one run would
take the other's messages). Lane 0 keeps the environment's ``ROS_DOMAIN_ID``; lane i takes
the i-th next one in ``scripts/env.sh``'s range 1..101.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import concurrent.futures
import os
import queue
from typing import TypeVar

T = TypeVar('T')

DOMAINS = 101
"""``scripts/env.sh`` picks ``ROS_DOMAIN_ID`` in 1..DOMAINS."""


def lane_domains(lanes: int, base: int | None = None) -> list[int]:
    """Return the ROS domain of each lane: ``base`` (default ``ROS_DOMAIN_ID``, else 0), next."""
    if base is None:
        base = int(os.environ.get('ROS_DOMAIN_ID') or 0)
    return [base] + [1 + (base - 1 + lane) % DOMAINS for lane in range(1, lanes)]


def run_in_lanes(jobs: Sequence[Callable[[int | None], T]], lanes: int) -> list[T]:
    """
    Run ``jobs`` ``lanes`` at a time; return their results in the order of ``jobs``.

    Each job is called with the domain id of the lane it runs in (None with one lane: the
    environment's). Runs start from worker threads: ``bringup.run`` leaves the signal
    handlers to the main thread there.
    """
    lanes = max(1, min(int(lanes), len(jobs)))
    if lanes == 1:
        return [job(None) for job in jobs]
    free: queue.Queue[int] = queue.Queue()
    for domain in lane_domains(lanes):
        free.put(domain)

    def in_a_lane(job: Callable[[int | None], T]) -> T:
        domain = free.get()
        try:
            return job(domain)
        finally:
            free.put(domain)

    with concurrent.futures.ThreadPoolExecutor(max_workers=lanes) as pool:
        return list(pool.map(in_a_lane, jobs))
