"""
``bringup``'s real-time scheduling options: the ``-p`` assignments of the loop's nodes, a guard.

``--realtime-priority``, ``--lock-memory`` and ``--gc-freeze`` become the parameters
``realtime_priority``, ``lock_memory`` and ``gc_freeze`` of the loop's nodes
(:func:`realtime_overrides`, the emulator's arguments on ``--stage emulator``:
:func:`emulator_args_for`); :class:`realtime_guard` watches the run's processes for one that
holds a core.
"""

from __future__ import annotations

from collections.abc import Sequence
import os
from pathlib import Path
import subprocess
import sys

from piezo_force_control import params
from piezo_sim.bringup.processes import die_with_parent

REALTIME_NODES = (params.NODE_PLANT, params.NODE_OBSERVER, params.NODE_CONTROLLER,
                  params.NODE_BRIDGE)
"""The loop's nodes, which take ``realtime_priority``, ``lock_memory`` and ``gc_freeze``."""

RANK = {params.NODE_PLANT: 0, params.NODE_BRIDGE: 0, params.NODE_CONTROLLER: 1,
        params.NODE_OBSERVER: 2}
"""``--realtime-priority P``: node n runs at ``P - RANK[n]`` (at least 1), the critical path first.

The stage (its clock) above the controller (the answer) above the observer (off the critical
path): at one priority for all, ``SCHED_FIFO`` threads of equal priority do not preempt one
another, and the observer and the controller ended up holding a core each (demoted by the
guard in every run of ``benchmarks/bench_latency.py``, configuration ``fifo``).
"""


def realtime_overrides(priority: int = 0, lock_memory: bool = False,
                       gc_freeze: bool = False) -> dict[str, list[str]]:
    """Return the ``-p`` assignments of the loop's nodes for the real-time scheduling options."""
    extra = (['lock_memory:=true'] if lock_memory else []) + (
        ['gc_freeze:=true'] if gc_freeze else [])
    if not (priority or extra):
        return {}
    return {node: ([f'realtime_priority:={max(1, int(priority) - RANK[node])}'] if priority
                   else []) + extra for node in REALTIME_NODES}


def emulator_args_for(plant_assignments: Sequence[str]) -> list[str]:
    """Return the ``stage_emulator`` arguments of the plant's real-time ``-p`` assignments."""
    found = dict(a.split(':=', 1) for a in plant_assignments if ':=' in a)
    return ([f'--realtime-priority={found["realtime_priority"]}']
            if 'realtime_priority' in found else []) + (
        ['--gc-freeze'] if found.get('gc_freeze') == 'true' else [])


class realtime_guard:
    """
    While a run with ``SCHED_FIFO`` nodes goes on: a guard process over this process's children.

    ``python -m piezo_force_control.scheduling``
    (:class:`piezo_force_control.scheduling.Guard`) at a priority one above the loop's puts a
    child that holds a core back under ``SCHED_OTHER``; its lines go to
    ``<log_dir>/realtime_guard.log`` (or stderr). Nothing is started for priority 0.
    """

    def __init__(self, priority: int, log_dir: str | None = None) -> None:
        self.priority = int(priority)
        self.log_dir = log_dir
        self._proc: subprocess.Popen | None = None
        self._out = None

    def __enter__(self) -> 'realtime_guard':
        if self.priority:
            if self.log_dir is not None:
                Path(self.log_dir).mkdir(parents=True, exist_ok=True)
                self._out = open(Path(self.log_dir) / 'realtime_guard.log', 'w',
                                 encoding='utf-8')
            self._proc = subprocess.Popen(
                [sys.executable, '-m', 'piezo_force_control.scheduling',
                 str(min(99, self.priority + 1)), str(os.getpid())],
                stdout=self._out, stderr=subprocess.STDOUT if self._out else None,
                preexec_fn=die_with_parent)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._proc is not None:
            self._proc.terminate()
            self._proc.wait()
        if self._out is not None:
            self._out.close()
