"""
Real-time scheduling of a loop process: SCHED_FIFO, locked memory, a frozen garbage collector.

ROS-free; the nodes call :func:`apply` once after start-up with their ``realtime_priority``,
``lock_memory`` and ``gc_freeze`` parameters (:func:`options_from_params`), as ros2_control's
controller manager puts its update thread under ``SCHED_FIFO`` where the OS allows it.

- ``priority`` p in 1..99: every thread the process has at the call (the executor's, the
  middleware's, a node's own loop thread; listed in ``/proc/self/task``) is put under
  ``SCHED_FIFO`` with priority p, and threads created later inherit it from their creator.
  Where the OS refuses (``EPERM``: neither root nor ``CAP_SYS_NICE`` nor an
  ``RLIMIT_RTPRIO`` >= p) nothing changes and the report carries a warning naming the reason:
  the process goes on under the default policy. The kernel's RT throttling
  (``/proc/sys/kernel/sched_rt_runtime_us``, 95 % of each second by default) leaves the rest
  of each second to the other processes even if a FIFO thread never blocks.
- ``lock_memory``: ``mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)`` through libc: the
  pages the process touches stay in RAM (no major page fault in the loop); ``MCL_ONFAULT``
  locks pages as they are touched, so reserved but unused address space (thread stacks, BLAS
  buffers) costs no RAM. Refused (``EPERM``, ``ENOMEM`` above ``RLIMIT_MEMLOCK``): a warning.
- ``freeze_gc``: :func:`gc.freeze` moves every object alive at the call (modules, the node,
  its tables) to the collector's permanent generation, so a full collection during the loop
  scans only what was created since.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import ctypes
from dataclasses import dataclass, field
import errno
import gc
import math
import os
from typing import Any

MCL_CURRENT = 1
MCL_FUTURE = 2
MCL_ONFAULT = 4
"""``mlockall`` flags of Linux (``<sys/mman.h>``)."""

PRIORITY_MAX = 99
"""Highest ``SCHED_FIFO`` priority on Linux."""


@dataclass(frozen=True)
class Options:
    """What :func:`apply` does: FIFO priority (0: default policy), memory lock, gc freeze."""

    priority: int = 0
    lock_memory: bool = False
    freeze_gc: bool = False

    @property
    def any(self) -> bool:
        """Return True if anything is asked for."""
        return bool(self.priority or self.lock_memory or self.freeze_gc)


def options_from_params(values: Mapping[str, Any]) -> Options:
    """Return the :class:`Options` of a node's validated ``realtime_priority`` etc."""
    return Options(int(values.get('realtime_priority', 0)),
                   bool(values.get('lock_memory', False)), bool(values.get('gc_freeze', False)))


@dataclass
class Report:
    """What :func:`apply` did, and why not where it was refused."""

    policy: str = 'default'
    threads: int = 0
    memory_locked: bool = False
    gc_frozen: int = 0
    warnings: list[str] = field(default_factory=list)

    def summary(self) -> str:
        """Return one line for the log."""
        return (f'scheduling {self.policy}'
                + (f' on {self.threads} thread(s)' if self.threads else '')
                + f'; memory {"locked" if self.memory_locked else "not locked"}; gc '
                + (f'frozen ({self.gc_frozen} objects)' if self.gc_frozen else 'not frozen'))


def process_threads() -> list[int]:
    """Return the thread ids of this process (``/proc/self/task``), or ``[0]`` (the caller)."""
    try:
        return sorted(int(name) for name in os.listdir('/proc/self/task'))
    except (OSError, ValueError):
        return [0]


def _reason(error: OSError) -> str:
    code = errno.errorcode.get(error.errno or 0, str(error.errno))
    return f'{code}: {os.strerror(error.errno)}' if error.errno else str(error)


def _libc_mlockall(flags: int) -> int:
    """Call libc's ``mlockall``; return 0 or the errno."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(ctypes.c_int(flags)) == 0:
        return 0
    return ctypes.get_errno()


def set_fifo(priority: int, threads: list[int] | None = None,
             sched_setscheduler: Callable[..., None] | None = None) -> tuple[int, str]:
    """
    Put ``threads`` (default: all of this process) under ``SCHED_FIFO`` ``priority``.

    Returns ``(threads changed, reason)``: the reason is empty on success, else why the OS
    refused (nothing changed then: a refusal of the first thread stops at once; a thread that
    ended meanwhile is skipped).
    """
    if not 1 <= priority <= PRIORITY_MAX:
        raise ValueError(f'priority = {priority} must be in 1..{PRIORITY_MAX}')
    setter = sched_setscheduler or getattr(os, 'sched_setscheduler', None)
    policy = getattr(os, 'SCHED_FIFO', 1)
    if setter is None:
        return 0, 'this OS has no sched_setscheduler'
    changed = 0
    for tid in (process_threads() if threads is None else threads):
        try:
            setter(tid, policy, os.sched_param(priority))
        except ProcessLookupError:
            continue  # the thread ended between the listing and the call
        except OSError as error:
            if error.errno == errno.EPERM:
                why = (f'{_reason(error)}; needs root, CAP_SYS_NICE or RLIMIT_RTPRIO >= '
                       f'{priority}')
            else:
                why = _reason(error)
            return changed, why
        changed += 1
    return changed, ''


def apply(options: Options, threads: list[int] | None = None,
          sched_setscheduler: Callable[..., None] | None = None,
          mlockall: Callable[[int], int] | None = None) -> Report:
    """
    Apply ``options`` to this process; never raise for a refusal (see the module docstring).

    Parameters
    ----------
    options : Options
        What to do.
    threads : list of int, optional
        Thread ids to schedule (default: every thread of the process now).
    sched_setscheduler : callable, optional
        ``(tid, policy, sched_param)``, raising ``OSError`` when refused (default:
        :func:`os.sched_setscheduler`); for tests.
    mlockall : callable, optional
        ``(flags) -> errno`` (0: locked; default: libc's ``mlockall``); for tests.

    Returns
    -------
    Report
        What was done; ``warnings`` name each refusal and its reason.

    """
    report = Report()
    if options.priority:
        changed, why = set_fifo(options.priority, threads, sched_setscheduler)
        if why:
            report.warnings.append(
                f'realtime_priority {options.priority}: SCHED_FIFO refused ({why})'
                + (f' after {changed} thread(s)' if changed else '')
                + ': running under the default scheduling policy')
            if changed:  # a partial change: back to what the others have
                _restore(threads, changed, sched_setscheduler)
        else:
            report.policy = f'SCHED_FIFO {options.priority}'
            report.threads = changed
    if options.lock_memory:
        try:
            code = (mlockall or _libc_mlockall)(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)
        except (OSError, AttributeError) as error:  # no libc with mlockall
            code, text = -1, str(error)
        else:
            text = (f'{errno.errorcode.get(code, code)}: {os.strerror(code)}'
                    if code > 0 else '')
        if code == 0:
            report.memory_locked = True
        else:
            hint = '; needs root, CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK' if code in (
                errno.EPERM, errno.ENOMEM, errno.EAGAIN) else ''
            report.warnings.append(f'lock_memory: mlockall refused ({text}{hint}): memory '
                                   'stays pageable')
    if options.freeze_gc:
        gc.collect()  # what is garbage now is not frozen for good
        gc.freeze()
        report.gc_frozen = gc.get_freeze_count()
    return report


def _restore(threads: list[int] | None, changed: int,
             sched_setscheduler: Callable[..., None] | None) -> None:
    setter = sched_setscheduler or os.sched_setscheduler
    for tid in (process_threads() if threads is None else threads)[:changed]:
        try:
            setter(tid, getattr(os, 'SCHED_OTHER', 0), os.sched_param(0))
        except OSError:
            pass


def thread_cpu_seconds(pid: int) -> float:
    """Return the CPU time (s, user + system) process ``pid`` used so far; NaN if it is gone."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as stream:
            fields = stream.read().rsplit(')', 1)[1].split()
    except (OSError, IndexError):
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def demote(pid: int, sched_setscheduler: Callable[..., None] | None = None) -> int:
    """Put every thread of process ``pid`` back under ``SCHED_OTHER``; return how many."""
    setter = sched_setscheduler or os.sched_setscheduler
    count = 0
    try:
        tids = [int(name) for name in os.listdir(f'/proc/{pid}/task')]
    except OSError:
        return 0
    for tid in tids:
        try:
            setter(tid, getattr(os, 'SCHED_OTHER', 0), os.sched_param(0))
            count += 1
        except OSError:
            pass
    return count


class Guard:
    """
    Demote a process that holds a CPU under ``SCHED_FIFO``: the guard of a real-time run.

    A ``SCHED_FIFO`` thread that never blocks takes its CPU from every process of the default
    policy (up to the kernel's RT throttling, 95 % of each second); on two cores two such
    threads stall the machine. The guard (a process of its own, at a priority above the loop's)
    samples the CPU time of each watched process (every 0.1 s in :func:`guard_main`); one that
    used more than ``limit`` of a core over the last ``window`` s is put back under
    ``SCHED_OTHER`` (all its threads) and reported. A loop node catches up in bursts above
    its mean use; one that never blocks is held at 95 % by RT throttling, which the default
    limit (0.9 of a core over 2 s) still catches. ``step`` does one sample;
    :func:`guard_main` loops.
    """

    def __init__(self, pids: Callable[[], list[int]], limit: float = 0.9,
                 window: float = 2.0,
                 cpu_seconds: Callable[[int], float] = thread_cpu_seconds,
                 demote_process: Callable[[int], int] = demote) -> None:
        self.limit = limit
        self.window = window
        self._pids = pids
        self._cpu = cpu_seconds
        self._demote = demote_process
        self._history: dict[int, list[tuple[float, float]]] = {}
        self.demoted: dict[int, float] = {}

    def step(self, now: float) -> list[str]:
        """Sample every watched process at wall time ``now`` (s); return what was demoted."""
        events = []
        for pid in self._pids():
            history = self._history.setdefault(pid, [])
            used = self._cpu(pid)
            if math.isnan(used) or pid in self.demoted:
                continue
            history.append((now, used))
            while len(history) > 1 and now - history[1][0] >= self.window:
                history.pop(0)
            start, before = history[0]
            if now - start >= self.window and (used - before) / (now - start) > self.limit:
                share = (used - before) / (now - start)
                self.demoted[pid] = share
                threads = self._demote(pid)
                events.append(f'realtime guard: process {pid} ({process_name(pid)}) used '
                              f'{share:.0%} of a core over '
                              f'{now - start:.2f} s under SCHED_FIFO: {threads} thread(s) '
                              'put back under SCHED_OTHER')
        return events


def process_name(pid: int) -> str:
    """Return the module a Python process runs (``-m``), else its command, else ``?``."""
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as stream:
            words = stream.read().decode(errors='replace').split('\0')
    except OSError:
        return '?'
    if '-m' in words[:-1]:
        return words[words.index('-m') + 1].rsplit('.', 1)[-1]
    return words[0] or '?'


def children(parent: int) -> list[int]:
    """Return the ids of the processes whose parent is ``parent`` (from ``/proc``)."""
    found = []
    for name in os.listdir('/proc'):
        if not name.isdigit():
            continue
        try:
            with open(f'/proc/{name}/stat', encoding='ascii') as stream:
                if int(stream.read().rsplit(')', 1)[1].split()[1]) == parent:
                    found.append(int(name))
        except (OSError, IndexError, ValueError):
            continue
    return found


def guard_main(argv: list[str] | None = None) -> int:
    """
    ``python -m piezo_force_control.scheduling PRIORITY PARENT``: guard PARENT's children.

    Runs a :class:`Guard` under ``SCHED_FIFO`` ``PRIORITY`` (above the loop's, so that a
    spinning loop thread cannot starve it) over the child processes of ``PARENT`` (``bringup``)
    until ``PARENT`` has gone.
    """
    import sys
    import time
    args = sys.argv[1:] if argv is None else argv
    priority, parent = int(args[0]), int(args[1])
    changed, why = set_fifo(priority, [0])
    if why:
        print(f'realtime guard: not under SCHED_FIFO ({why})', file=sys.stderr, flush=True)
    me = os.getpid()
    scanned = -math.inf  # when /proc was scanned (once a second), and what it found:
    found: list[int] = []

    def watched() -> list[int]:
        nonlocal scanned, found
        if time.monotonic() - scanned >= 1.0:
            scanned, found = time.monotonic(), [pid for pid in children(parent) if pid != me]
        return found

    guard = Guard(watched)
    while os.path.exists(f'/proc/{parent}') and os.getppid() == parent:
        for event in guard.step(time.monotonic()):
            print(event, file=sys.stderr, flush=True)
        time.sleep(0.1)
    return 0


if __name__ == '__main__':
    raise SystemExit(guard_main())
