"""
Figures of one closed-loop run from its bag: force error, loop rate, latency, bridge state.

Used by the benchmark (``benchmarks/bench_bridge.py --loop``) and the main job's emulator leg.
The force error is the measured ``force`` minus F_d over a steady window that starts
``settle`` seconds after the first sample answered by a command that is not the safe voltage
(the loop closed) and ends at the last sample; a run without a simulator has no ground truth.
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


def diagnostics(bag: str | os.PathLike) -> list[tuple[float, int, str, dict[str, str]]]:
    """Return ``[(stamp s, level, message, values)]`` of every bridge status in the bag."""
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
                if 'applied_voltage' in values:  # the bridge's status
                    statuses.append((stamp, int(status.level), status.message, values))
    return statuses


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
