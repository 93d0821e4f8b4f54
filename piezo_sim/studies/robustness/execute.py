"""
Running a study's (case, controller) runs on one core, a process pool or a Dask cluster.

Every run is the pure function :func:`run_one` of (study, case, controller, duration): the
record does not depend on where or in which order it runs, so every scheduler gives the same
records. Finished records go to an append-only JSON-lines checkpoint as they arrive; a study
started again with the same checkpoint runs only what is missing.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
import concurrent.futures
from dataclasses import dataclass
import json
import math
import os
import sys
import time
from typing import Any, TextIO

import numpy as np
from piezo_force_control.evaluation.metrics import compute_metrics, Metrics
from piezo_sim.offline.runner import load_system_params, simulate, System
from piezo_sim.studies.robustness.study import Study, StudyError

UNSTABLE_ERROR_FRACTION = 0.5
"""A run counts as unstable when its largest steady-window force error exceeds this fraction
of F_d, or when any signal is not finite."""

_METRIC_KEYS = tuple(Metrics.__dataclass_fields__)


@dataclass(frozen=True)
class Task:
    """One run: case index and controller mode."""

    case: int
    controller: str


def run_one(study: Study, task: Task, duration: float) -> dict[str, Any]:
    """
    Return the record of one run (never raises for a failing run: it is recorded).

    Keys: ``case``, ``controller``, the :class:`Metrics` fields (None where undefined),
    ``stable`` (bool), ``failure`` (None or the reason) and ``parameters`` (the case).
    """
    values = study.case(task.case)
    record: dict[str, Any] = {'case': task.case, 'controller': task.controller}
    record.update({key: None for key in _METRIC_KEYS})
    try:
        system = System.from_params(load_system_params(
            'nominal', task.controller, overrides=study.overrides(values, task.case)))
        trace = simulate(system, duration)
        metrics = compute_metrics(trace)
        finite = bool(np.all(np.isfinite(trace.contact_force))
                      and np.all(np.isfinite(trace.voltage)))
        limit = UNSTABLE_ERROR_FRACTION * abs(system.setpoint)
        largest = metrics.max_force_error_N
        stable = finite and math.isfinite(largest) and largest <= limit
        record.update(metrics.as_record())
        record['stable'] = stable
        record['failure'] = None if stable else (
            'non-finite signal' if not finite else
            f'unstable: steady-window error {largest:.4g} N > {limit:.4g} N')
    except Exception as error:  # a failing run is a result, never a silent drop
        record['stable'] = False
        record['failure'] = f'{type(error).__name__}: {error}'
    record['parameters'] = values
    return record


def _run_packed(args: tuple[Study, Task, float]) -> dict[str, Any]:
    return run_one(*args)


class Checkpoint:
    """
    Append-only JSON-lines file: a header line (the study's fingerprint), then one record a line.

    Parameters
    ----------
    path : str
        File to resume from and append to.
    header : dict
        Identifies the study; an existing file with another header is refused.

    """

    def __init__(self, path: str, header: dict[str, Any]) -> None:
        self.path = path
        self.records: dict[tuple[int, str], dict[str, Any]] = {}
        if os.path.exists(path):
            with open(path, encoding='utf-8') as stream:
                lines = stream.read().splitlines()
            if lines:
                try:
                    found = json.loads(lines[0])
                except json.JSONDecodeError:
                    found = None
                if found != header:
                    raise StudyError(f'checkpoint {path} belongs to another study (header '
                                     f'{found}); delete it or choose another --json path')
                for line in lines[1:]:
                    try:
                        record = json.loads(line)
                    except json.JSONDecodeError:
                        continue  # a line cut by the interruption: that run runs again
                    self.records[record['case'], record['controller']] = record
        self._stream: TextIO = open(path, 'a', encoding='utf-8')
        if not self.records and self._stream.tell() == 0:
            self._write(header)

    def _write(self, data: dict[str, Any]) -> None:
        self._stream.write(json.dumps(data, sort_keys=True) + '\n')
        self._stream.flush()

    def add(self, record: dict[str, Any]) -> None:
        """Keep ``record`` and append it to the file at once."""
        self.records[record['case'], record['controller']] = record
        self._write(record)

    def close(self) -> None:
        """Close the file."""
        self._stream.close()


class Progress:
    """A one-line progress bar with rate and ETA on stderr (``enabled=False``: silent)."""

    def __init__(self, total: int, done: int = 0, enabled: bool = True,
                 stream: TextIO = sys.stderr) -> None:
        self.total, self.done, self.start_done = total, done, done
        self.enabled, self.stream = enabled, stream
        self.start = self._last = time.monotonic()
        self.tty = bool(getattr(stream, 'isatty', lambda: False)())

    def update(self, failures: int = 0) -> None:
        """Count one finished run and redraw at most twice a second (every 5 s off a tty)."""
        self.done += 1
        now = time.monotonic()
        if not self.enabled or (now - self._last < (0.5 if self.tty else 5.0)
                                and self.done < self.total):
            return
        self._last = now
        rate = (self.done - self.start_done) / max(now - self.start, 1e-9)
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        text = (f'[{"#" * filled}{"." * (width - filled)}] {self.done}/{self.total} runs '
                f'{rate:.2f}/s ETA {_clock(eta)} failures {failures}')
        self.stream.write(('\r' + text) if self.tty else (text + '\n'))
        if self.tty and self.done >= self.total:
            self.stream.write('\n')
        self.stream.flush()


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return '--:--'
    minutes, secs = divmod(int(round(seconds)), 60)
    return f'{minutes // 60:d}:{minutes % 60:02d}:{secs:02d}'


def _serial(jobs: Sequence[tuple[Study, Task, float]]) -> Iterable[dict[str, Any]]:
    for job in jobs:
        yield _run_packed(job)


def _processes(jobs: Sequence[tuple[Study, Task, float]],
               workers: int | None) -> Iterable[dict[str, Any]]:
    with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(_run_packed, job): job for job in jobs}
        try:
            for future in concurrent.futures.as_completed(futures):
                yield _result(future, futures[future])
        finally:
            for future in futures:
                future.cancel()


def _dask(jobs: Sequence[tuple[Study, Task, float]], address: str) -> Iterable[dict[str, Any]]:
    from distributed import as_completed, Client
    with Client(address) as client:
        futures = {}
        for job in jobs:
            study, task, duration = job
            key = (f'robustness-{study.fingerprint(duration=duration)}-{task.case}-'
                   f'{task.controller}')
            futures[client.submit(_run_packed, job, key=key, pure=False)] = job
        try:
            for future in as_completed(list(futures)):
                yield _result(future, futures[future])
        finally:
            client.cancel(list(futures))


def _result(future: Any, job: tuple[Study, Task, float]) -> dict[str, Any]:
    """Return a future's record, or a failure record of its case if the worker failed."""
    try:
        return future.result()
    except Exception as error:  # worker lost, unpicklable result, ...
        study, task, _ = job
        record: dict[str, Any] = {'case': task.case, 'controller': task.controller}
        record.update({key: None for key in _METRIC_KEYS})
        record.update(stable=False, failure=f'{type(error).__name__}: {error}',
                      parameters=study.case(task.case))
        return record


def check_scheduler(scheduler: str) -> str:
    """Return ``scheduler`` if it is serial, processes or a ``tcp://HOST:PORT`` address."""
    if scheduler in ('serial', 'processes') or scheduler.startswith(('tcp://', 'tls://')):
        return scheduler
    raise StudyError(f'--scheduler {scheduler!r} must be serial, processes or a Dask '
                     'scheduler address tcp://HOST:PORT')


def execute(study: Study, cases: int, controllers: Sequence[str], duration: float,
            scheduler: str = 'serial', checkpoint: Checkpoint | None = None,
            workers: int | None = None, progress: bool = False,
            on_record: Callable[[dict[str, Any]], None] | None = None,
            ) -> list[dict[str, Any]]:
    """
    Run every (case, controller) not yet in ``checkpoint``; return all records, sorted.

    Records are sorted by case, then by the order of ``controllers``. An interruption
    (KeyboardInterrupt) leaves every finished record in the checkpoint and propagates.
    """
    scheduler = check_scheduler(scheduler)
    done = checkpoint.records if checkpoint is not None else {}
    records = dict(done)
    jobs = [(study, Task(case, controller), duration) for case in range(cases)
            for controller in controllers if (case, controller) not in done]
    bar = Progress(cases * len(controllers), cases * len(controllers) - len(jobs), progress)
    failures = sum(1 for r in records.values() if not r['stable'])
    if scheduler == 'serial':
        stream = _serial(jobs)
    elif scheduler == 'processes':
        stream = _processes(jobs, workers)
    else:
        stream = _dask(jobs, scheduler)
    for record in stream:
        records[record['case'], record['controller']] = record
        if checkpoint is not None:
            checkpoint.add(record)
        failures += not record['stable']
        bar.update(failures)
        if on_record is not None:
            on_record(record)
    order = {name: i for i, name in enumerate(controllers)}
    return sorted((r for (case, name), r in records.items()
                   if case < cases and name in order),
                  key=lambda r: (r['case'], order[r['controller']]))
