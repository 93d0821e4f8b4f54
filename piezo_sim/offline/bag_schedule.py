"""
A real-time bag's timing and commands as a twin :class:`~piezo_sim.offline.schedule.Schedule`.

:func:`schedule_from_bag` reads what a recorded run says of each sample (which answers the
gate applied, when the controller handled the sample, when the observer's terms came), so
that :func:`piezo_sim.offline.twin.simulate_realtime` can replay the run offline.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from piezo_sim.offline.schedule import NEVER, Schedule


@dataclass
class Recorded:
    """What a real-time bag says of its run, per sample (arrays by ``force`` stamp)."""

    schedule: Schedule
    voltage: np.ndarray   # V: the command answering each sample (NaN: none recorded)
    effort: np.ndarray    # N: its effort T
    applied: np.ndarray   # N: the effort the stage reported applying from the sample on
    first: int            # index of the first sample the controller controlled (not safe)


def schedule_from_bag(bag_path: str | os.PathLike, delay: int, safe_voltage: float,
                      namespace: str = '') -> Recorded:
    """
    Return the timing of a real-time bag (``transport_delay`` ``delay``) and its commands.

    The stage's effort reports say which answers the gate applied: the answer to sample n was
    in time if the report of sample n + D carries its effort, else it was late (its arrival
    is put after its tick). The observer's terms of step n count as late when the recorder
    got them after sample n + 1 (the controller, a peer of the recorder, saw about the same
    order), and arrive when the recorder got them. The controller handles a sample when the
    recorder got its first answer (its watchdog ages inputs by that time), from the first
    sample it answered; a sample it never answered was skipped (it was behind). The terms of
    the steps before its first controlled one (start-up: the safe voltage) count as lost,
    and the observer as up from the step before it at the latest. What the bag cannot say:
    when the observer and the estimators really started (for PI none of that matters).
    """
    from rosbags.highlevel import AnyReader

    from piezo_force_control.messages import cdr, topics
    from piezo_force_control.evaluation.bag import topic_name
    from piezo_force_control.evaluation.bag_files import typestore

    names = {topic_name(t, namespace): t.name for t in
             (topics.FORCE, topics.JOINT_STATES, topics.COMMAND, topics.ESTIMATE_TERMS)}
    received: dict[str, dict[int, int]] = {name: {} for name in names.values()}
    values: dict[str, dict[int, Any]] = {name: {} for name in names.values()}
    with AnyReader([Path(bag_path)], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic in names]
        for connection, log_time, raw in reader.messages(connections=connections):
            name = names[connection.topic]
            stamp = cdr.stamp(raw)
            if stamp in values[name] and name != topics.COMMAND.name:
                continue  # a re-sent message
            received[name].setdefault(stamp, log_time)
            if name == topics.JOINT_STATES.name:
                values[name][stamp] = cdr.joint_state_effort(raw)
            elif name == topics.COMMAND.name:  # the last answer counts (it supersedes)
                values[name].setdefault(stamp, []).append((log_time, cdr.vector3_values(raw)))
            else:
                values[name][stamp] = True
    stamps_ns = sorted(values[topics.FORCE.name])
    if not stamps_ns:
        raise ValueError(f'{bag_path}: no force samples')
    n = len(stamps_ns)
    stamps = np.asarray(stamps_ns, dtype=float) * 1e-9  # s, for the arrival times
    # Answers that came after the run's last tick could not be applied (the controller's
    # safe answer once the stage has stopped): the last answer received before it counts.
    force_log = received[topics.FORCE.name]
    end = force_log[stamps_ns[-1]] + (delay + 1) * float(np.median(np.diff(stamps_ns)))
    commands, sent = {}, {}
    for stamp, answers in values[topics.COMMAND.name].items():
        before = [(log_time, value) for log_time, value in answers if log_time <= end]
        if before:
            sent[stamp], commands[stamp] = before[0][0], before[-1][1]
    reports = values[topics.JOINT_STATES.name]
    voltage = np.asarray([commands.get(s, (math.nan,) * 3)[0] for s in stamps_ns])
    effort = np.asarray([commands.get(s, (math.nan,) * 3)[1] for s in stamps_ns])
    applied = np.asarray([reports.get(s, math.nan) for s in stamps_ns])
    answered = np.full(n, NEVER)
    for k in range(n - delay):
        if np.isfinite(effort[k]) and applied[k + delay] == effort[k]:
            answered[k] = stamps[k]
        else:
            answered[k] = stamps[k + delay] + 1e-6  # after the tick of its turn
    terms_log = received[topics.ESTIMATE_TERMS.name]
    late = np.zeros(n, dtype=bool)
    terms_at = np.full(n, math.nan)
    for k in range(n - 1):
        got = terms_log.get(stamps_ns[k])
        late[k] = got is not None and got > force_log[stamps_ns[k + 1]]
        if late[k]:
            terms_at[k] = got * 1e-9  # when the recorder, a peer of the controller, got them
    # The controller controls from the first step after terms it got; before, it sent the
    # safe voltage: the terms of the steps before that one never reached it.
    controlled = np.flatnonzero(np.isfinite(voltage) & (voltage != safe_voltage))
    first = int(controlled[0]) if controlled.size else n
    lost = np.arange(n) < first - 1
    terms = np.asarray([stamp in terms_log for stamp in stamps_ns])
    answered_at = np.flatnonzero(np.isfinite(voltage))
    controller_from = int(answered_at[0]) if answered_at.size else n
    # The observer was up by the step before the first controlled one (the controller had its
    # terms), whatever the recorder got of them (its subscription may match later).
    observer_from = min(int(np.flatnonzero(terms)[0]) if terms.any() else n, max(first - 1, 0))
    skipped = ~np.isfinite(voltage) & (np.arange(n) >= controller_from)
    # The controller handled a sample about when the recorder got its answer (the watchdog
    # ages inputs by that time); before the recorder's clock, never before the stamp.
    handled = np.maximum(stamps, [sent.get(s, 0) * 1e-9 for s in stamps_ns])
    on_time = np.flatnonzero(answered[:n - delay] <= stamps[delay:])
    handled[on_time] = np.minimum(handled[on_time], stamps[on_time + delay] - 1e-9)
    return Recorded(Schedule(np.asarray(stamps_ns, dtype=np.int64), handled, answered,
                             late, lost, controller_from, observer_from, skipped,
                             terms_at), voltage,
                    effort,
                    applied, first)
