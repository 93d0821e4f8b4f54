"""
Figures of one closed-loop run from its bag: force error, loop rate, latency, bridge state.

Used by the benchmark (``benchmarks/bench_bridge.py --loop``) and the main job's emulator leg.
:func:`loop_figures`: the force error is the measured ``force`` minus F_d over a steady
window that starts ``settle`` seconds after the first sample answered by a command that is
not the safe voltage (the loop closed) and ends at the last sample; a run without a
simulator has no ground truth. :func:`closed_loop_figures`: what the bridge and the
controller reported on ``/diagnostics`` over the closed loop (rate, periods held, latency,
faults), beside the metrics ``evaluate`` gives.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from piezo_force_control.evaluation.bag import read_trace, typestore

DIAGNOSTIC_KEYS = ('rate', 'missed_deadlines', 'latency_p50_ms', 'latency_p99_ms',
                   'device_errors', 'commands_accepted', 'commands_watchdog')
"""Bridge diagnostics a run reports (the last value in the bag)."""

KEEP_UP_RATE = 0.95
"""A run kept up when the bridge achieved at least this share of ``control_rate`` ..."""
KEEP_UP_HELD = 0.05
"""... and the command gate held the last command in at most this share of the periods."""


def diagnostics(bag: str | os.PathLike, key: str = 'applied_voltage'
                ) -> list[tuple[float, int, str, dict[str, str]]]:
    """
    Return ``[(stamp s, level, message, values)]`` of every status in the bag with ``key``.

    The default key picks the bridge's statuses; ``'mode'`` picks the controller's. Stamps
    are the header stamps (s, the publishing node's clock: system time in real time).
    """
    from rosbags.highlevel import AnyReader
    statuses = []
    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == '/diagnostics']
        for connection, _, raw in (reader.messages(connections=connections)
                                   if connections else ()):
            msg = reader.deserialize(raw, connection.msgtype)
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            for status in msg.status:
                values = {pair.key: pair.value for pair in status.values}
                if key in values:
                    statuses.append((stamp, int(status.level), status.message, values))
    return statuses


def _number(values: dict[str, str], key: str) -> float:
    try:
        return float(values[key])
    except (KeyError, ValueError):
        return math.nan


def closed_loop_figures(bag: str | os.PathLike, control_rate: float,
                        safe_voltage: float = -20.0) -> dict[str, Any]:
    """
    Return what ``/diagnostics`` in ``bag`` says about the closed loop of a stage run.

    The closed loop runs from the first ``command`` other than ``safe_voltage`` (V) to the
    last ``force`` sample. The bridge's counters at the last status before it closed (its
    first status, if it closed before that) are subtracted from those of its last status
    before the end, so that the periods before the controller answered do not count; the
    controller's statuses after the last sample (the
    bridge stopped, the inputs go stale) do not count either.

    Parameters
    ----------
    bag : path-like
        A ``bag_recorder`` bag of a stage run, with ``/diagnostics``.
    control_rate : float
        The loop's nominal rate (Hz).
    safe_voltage : float
        The safe voltage (V).

    Returns
    -------
    dict
        ``closed_s`` (s from the first sample to the loop's closing; NaN if it never closed),
        ``rate_Hz`` (bridge periods per second over the closed loop), ``periods``, ``held``
        (periods the delayed command gate held the last command: no answer in time),
        ``held_fraction``, ``missed_deadlines`` (bridge ticks skipped), ``latency_p50_ms``,
        ``latency_p99_ms``, ``latency_max_ms`` (receipt time minus command stamp over the
        bridge's newest 10,000 commands; NaN where its diagnostics lack one), ``faults``
        (faults the controller latched), ``fault_reasons`` (list), ``device_errors`` and
        ``kept_up`` (:data:`KEEP_UP_RATE`, :data:`KEEP_UP_HELD`).

    """
    trace = read_trace(bag)
    origin = trace.meta['time_origin_s']
    active = np.flatnonzero(np.isfinite(trace.voltage) & (trace.voltage != safe_voltage))
    closed = float(trace.time[active[0]]) if active.size else math.nan
    end = float(trace.time[-1])

    def since_start(statuses: list) -> list:  # stamps in s from the first sample
        return [(stamp - origin, *rest) for stamp, *rest in statuses]

    bridge = [s for s in since_start(diagnostics(bag)) if s[0] <= end + 1e-3]
    figures: dict[str, Any] = {
        'closed_s': closed, 'rate_Hz': math.nan, 'periods': 0, 'held': 0,
        'held_fraction': math.nan, 'missed_deadlines': math.nan, 'latency_p50_ms': math.nan,
        'latency_p99_ms': math.nan, 'latency_max_ms': math.nan, 'device_errors': math.nan}
    before = [s for s in bridge if s[0] <= closed] or bridge[:1]
    if before and bridge[-1][0] > before[-1][0]:
        first, last = before[-1], bridge[-1]

        def grown(key: str) -> float:
            return _number(last[3], key) - _number(first[3], key)

        periods = grown('commands_applied') + grown('commands_missed') + grown(
            'commands_watchdog')
        figures.update(
            rate_Hz=periods / (last[0] - first[0]), periods=int(periods),
            held=int(grown('commands_missed')),
            held_fraction=grown('commands_missed') / periods if periods else math.nan,
            missed_deadlines=grown('missed_deadlines'),
            device_errors=_number(last[3], 'device_errors'),
            **{key: _number(last[3], key)
               for key in ('latency_p50_ms', 'latency_p99_ms', 'latency_max_ms')})
    controller = [s for s in since_start(diagnostics(bag, 'mode')) if s[0] <= end + 1e-3]
    figures['faults'] = int(max((_number(s[3], 'faults') for s in controller), default=0))
    figures['fault_reasons'] = sorted({s[3].get('reason', '') for s in controller
                                       if s[3].get('fault') == 'true'} - {''})
    figures['kept_up'] = bool(figures['rate_Hz'] >= KEEP_UP_RATE * control_rate
                              and figures['held_fraction'] <= KEEP_UP_HELD)
    return figures


def loop_figures(bag: str | os.PathLike, settle: float = 0.5,
                 safe_voltage: float = -20.0) -> dict[str, Any]:
    """
    Return the figures of a closed-loop run recorded in ``bag``.

    Parameters
    ----------
    bag : path-like
        A bag of ``bag_recorder`` (``force``, ``command``; ``/diagnostics`` on a stage).
    settle : float
        Time (s) after the loop closed that the steady window starts.
    safe_voltage : float
        The safe voltage (V): commands equal to it do not close the loop.

    Returns
    -------
    dict
        ``rms_force_error_N``, ``max_force_error_N`` over the window, ``window_s`` (its
        length), ``samples``, ``sample_rate_Hz`` (samples per second over the run),
        ``answered`` (share of samples with a command of the same stamp), and the last
        value of each of :data:`DIAGNOSTIC_KEYS` (strings, where the bag has diagnostics).

    """
    trace = read_trace(bag)
    time = trace.time
    answered = np.isfinite(trace.voltage)
    active = np.flatnonzero(answered & (trace.voltage != safe_voltage))
    figures: dict[str, Any] = {
        'samples': int(time.size),
        'sample_rate_Hz': (float((time.size - 1) / (time[-1] - time[0]))
                           if time.size > 1 else math.nan),
        'answered': float(answered.mean()) if time.size else math.nan,
        'rms_force_error_N': math.nan, 'max_force_error_N': math.nan, 'window_s': 0.0}
    if active.size:
        inside = time >= time[active[0]] + settle
        error = (trace.force - trace.setpoint)[inside]
        if error.size:
            figures.update(rms_force_error_N=float(np.sqrt(np.mean(error ** 2))),
                           max_force_error_N=float(np.max(np.abs(error))),
                           window_s=float(time[-1] - time[inside][0]))
    statuses = diagnostics(bag)
    if statuses:
        last = statuses[-1][3]
        figures.update({key: last.get(key) for key in DIAGNOSTIC_KEYS})
    return figures
