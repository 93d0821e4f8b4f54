"""
Offline twin of the real-time path: the nodes' gate, effort report and loops on a timing model.

In real time (``lockstep`` false) the plant (or ``stage_bridge``) ticks on its own clock and the
controller and observer act on what has arrived. :func:`simulate_realtime` runs the same
objects the nodes run, in one process, on a simulated clock:

* the plant's command gate (:func:`~piezo_force_control.loop.delayed_command.command_gate`, the
  one ``plant_sim`` and ``stage_bridge`` use) and its effort report (``joint_states`` effort:
  the effort of the command applied from a sample on);
* the observer's and the controller's loops (``ObserverLoop``, ``ControlLoop``), fed stamped
  values with receipt times, the watchdog aging them on that clock.

What real time adds to the lockstep order is timing, given per tick by a :class:`Schedule`:
the tick's stamp (s), when the controller handles the sample, when its answer reaches the
gate, and whether the observer's terms of the step reach the controller before the next
sample. A :class:`Timing` draws a schedule from a seeded model (answer latency, random
misses, late terms, process stalls, tick jitter); :func:`schedule_from_bag` takes one from a
real-time bag, so a recorded run can be replayed offline. A sensor that answers late, by
periods the design does not know, is the plant's ``sensor.delay``.

One tick n (time ``t_n``, the real-time plant's order, ``piezo_sim.plant.node``):

1. the controller finishes what a stall held back; the answers in by ``t_n`` reach the gate;
2. the gate picks the voltage of ``[t_n, t_n+1]`` (the answer to the sample of tick n - D, or
   the last one held: a miss) and the sample of tick n leaves with the effort it applies;
3. the observer integrates the sample and sends its terms (before the stage reports efforts:
   once it has the command); the controller takes the sample (the terms of step n - 1 first,
   unless they are late) and answers;
4. the plant holds the voltage until the next tick (the whole periods between the stamps).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import heapq
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from piezo_force_control import params
from piezo_force_control.evaluation.trace import Trace
from piezo_force_control.loop.delayed_command import command_gate
from piezo_force_control.resources import config_path
from piezo_sim.offline.runner import load_system_params, merge_overrides, System
from piezo_sim.plant.ticks import periods_between

EPOCH_NS = 1_700_000_000 * 1_000_000_000
"""ns: stamps of a twin run start here, like the system time that stamps real-time samples."""

REALTIME_FILE = 'realtime.yaml'
"""The params file of real time under ``config/`` (what ``bringup --realtime`` loads)."""

NEVER = math.inf
"""A latency that never arrives (s)."""


@dataclass(frozen=True)
class Schedule:
    """
    The timing of a real-time run, per tick (arrays of equal length, times in s).

    Attributes
    ----------
    stamps : ndarray of int
        Stamp of each tick's sample (ns, the plant's clock).
    handled : ndarray
        Time the controller handles the tick's sample (s, >= the stamp; a stall delays it).
    answered : ndarray
        Time its answer reaches the gate (s; ``inf``: never).
    terms_late : ndarray of bool
        The observer's terms of the tick's step reach the controller only after the next
        sample (the controller then continues or holds its newest estimate).
    terms_lost : ndarray of bool, optional
        The terms of the tick's step never reach the controller (it was not up yet).
    controller_from, observer_from : int
        The first tick whose sample the controller (the observer) gets: a node that starts
        after the stage misses the samples before.
    skipped : ndarray of bool, optional
        Samples the controller never answers (it was behind and took a newer one first).
    terms_at : ndarray, optional
        Time (s) the terms of each step reach the controller (NaN: by ``terms_late``).

    """

    stamps: np.ndarray
    handled: np.ndarray
    answered: np.ndarray
    terms_late: np.ndarray
    terms_lost: np.ndarray | None = None
    controller_from: int = 0
    observer_from: int = 0
    skipped: np.ndarray | None = None
    terms_at: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.stamps)
        for name in ('terms_lost', 'skipped'):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(n, dtype=bool))
        if self.terms_at is None:
            object.__setattr__(self, 'terms_at', np.full(n, math.nan))
        for name in ('handled', 'answered', 'terms_late', 'terms_lost', 'skipped',
                     'terms_at'):
            if len(getattr(self, name)) != n:
                raise ValueError(f'Schedule.{name} has {len(getattr(self, name))} ticks, '
                                 f'stamps {n}')
        if n > 1 and not np.all(np.diff(self.stamps) > 0):
            raise ValueError('Schedule.stamps must increase')

    @property
    def times(self) -> np.ndarray:
        """Return the stamps in s."""
        return self.stamps * 1e-9

    def __len__(self) -> int:
        return len(self.stamps)

    def misses(self, delay: int) -> float:
        """Return the share of answers not in at their tick, ``delay`` ticks later."""
        n = len(self) - delay
        if n <= 0:
            return 0.0
        due = self.times[delay:]
        return float(np.mean(self.answered[:n] > due))


@dataclass(frozen=True)
class Timing:
    """
    A seeded model of real-time timing (see :class:`Schedule`), drawn by :meth:`schedule`.

    Parameters
    ----------
    latency : float
        Answer latency (s) from a sample's stamp to its answer at the gate, when on time.
    misses : float
        Probability in [0, 1] that an answer comes too late for its tick (it reaches the gate
        ``transport_delay`` + 1 periods after its sample: the gate drops it as late).
    late_terms : float
        Probability in [0, 1] that a step's observer terms reach the controller after the
        next sample.
    stall : float
        Length (s) of each stall of the control processes (controller and observer): the
        samples that come meanwhile are handled when it ends; 0: none.
    stall_every : float
        Time (s) between the starts of two stalls (the first one after ``stall_every``).
    jitter : float
        Standard deviation (s) of the ticks' stamps around the nominal grid (clipped to a
        third of a period, so that stamps stay in order).
    seed : int
        Seed of the random draws.

    """

    latency: float = 0.0
    misses: float = 0.0
    late_terms: float = 0.0
    stall: float = 0.0
    stall_every: float = 1.0
    jitter: float = 0.0
    seed: int = 1

    def __post_init__(self) -> None:
        for name in ('misses', 'late_terms'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f'Timing.{name} = {value!r} must be a probability in [0, 1]')
        for name in ('latency', 'stall', 'jitter'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'Timing.{name} = {value!r} must be finite and >= 0 s')
        if not self.stall_every > 0.0:
            raise ValueError(f'Timing.stall_every = {self.stall_every!r} must be > 0 s')

    def schedule(self, steps: int, period: float, delay: int) -> Schedule:
        """Return the schedule of ``steps`` ticks of ``period`` (s), ``delay`` periods."""
        rng = np.random.default_rng(self.seed)
        ns = 1e-9
        period_ns = int(round(period / ns))
        jitter = np.clip(rng.normal(0.0, self.jitter, steps) if self.jitter else
                         np.zeros(steps), -period / 3.0, period / 3.0)
        # Integer ns throughout: a stall's end and a tick compare exactly.
        stamps = EPOCH_NS + np.arange(steps, dtype=np.int64) * period_ns + np.round(
            jitter / ns).astype(np.int64)
        handled_ns = stamps.copy()
        if self.stall > 0.0:
            every, length = int(round(self.stall_every / ns)), int(round(self.stall / ns))
            start = every
            while start < steps * period_ns:
                since = stamps - EPOCH_NS
                handled_ns[(since >= start) & (since < start + length)] = (
                    EPOCH_NS + start + length)
                start += every
        handled = handled_ns * ns
        miss = rng.random(steps) < self.misses
        late_due = (stamps + (delay + 1) * period_ns) * ns  # after the tick of its turn
        answered = np.where(miss, np.maximum(handled, late_due), handled + self.latency)
        terms_late = rng.random(steps) < self.late_terms
        return Schedule(stamps, handled, answered, terms_late)


@dataclass
class TwinRun:
    """The outcome of :func:`simulate_realtime`: the trace and what the gate counted."""

    trace: Trace
    gate: dict[str, int] = field(default_factory=dict)
    commands: dict[int, tuple[float, float]] = field(default_factory=dict)  # ns: (V, N)
    reasons: list[str] = field(default_factory=list)  # the gate's reason per tick
    faults: int = 0
    fault: str = ''


def realtime_params(scenario: str | None = None, mode: str | None = None,
                    files: Sequence[str | os.PathLike] = (),
                    overrides: Mapping[str, Mapping[str, Any]] | None = None,
                    ) -> dict[str, dict[str, Any]]:
    """Return the nodes' parameter sets of a real-time run: ``config/realtime.yaml`` first."""
    return load_system_params(scenario, mode, [str(config_path(REALTIME_FILE)), *files],
                              overrides)


def simulate_realtime(system: System, schedule: Schedule, report: bool = True) -> TwinRun:
    """
    Run ``system`` (built from real-time parameters) through ``schedule``; return the run.

    ``report``: the plant reports the effort it applies (``joint_states`` effort, as
    ``plant_sim`` and ``stage_bridge`` do with ``transport_delay`` >= 1); False withholds it.
    The trace's time is from the first tick (s); ``meta`` has the gate's counters.
    """
    plant, observer, controller = system.plant, system.observer_loop, system.control_loop
    if controller.lockstep or observer.lockstep:
        raise ValueError('simulate_realtime needs lockstep false (use realtime_params)')
    delay = system.delay
    period_ns = int(round(system.period * 1e9))
    gate = command_gate(delay, plant.voltage, math.inf)
    stamps = schedule.times
    steps = len(schedule)
    ns = [int(s) for s in schedule.stamps]
    rows = np.full((steps, 10), math.nan)
    reasons: list[str] = []
    arrivals: list[tuple[float, int, int, Any, list]] = []  # (time, order, stamp, answer, plan)
    order = 0
    queue: list[int] = []          # ticks whose sample the controller has not handled yet
    held_terms: list[tuple[int, Any]] = []  # late terms: delivered after the next sample
    timed_terms: list[tuple[float, int, int, Any]] = []  # (arrival, order, stamp, terms) heap
    last_answer = None
    commands: dict[int, tuple[float, float]] = {}

    def deliver(answers: list, when: float) -> None:
        nonlocal order, last_answer
        # the node sends the plan of the last answer after it, on its own topic
        plan = [(c.voltage, c.effort) for c in controller.plan()] if answers else []
        for answer in answers:
            index = tick_of.get(answer.stamp)
            at = when if index is None else max(when, schedule.answered[index])
            heapq.heappush(arrivals, (at, order, answer.stamp, answer,
                                      plan if answer is answers[-1] else []))
            order += 1
            last_answer = answer
            commands[answer.stamp] = (answer.command.voltage, answer.command.effort)

    def handle(index: int) -> None:
        nonlocal held_terms, order
        now = float(schedule.handled[index])
        sample = samples[index]
        stamp = ns[index]
        applied = efforts[index] if report else math.nan
        # the observer sees the sample first: its terms go out one hop later
        terms = []
        if index >= schedule.observer_from:
            terms = observer.on_force(stamp, sample.force)
            terms += observer.on_state(stamp, sample.measured_position,
                                       sample.measured_velocity, applied)
        answers = []
        while timed_terms and timed_terms[0][0] <= now:
            _, _, terms_stamp, value = heapq.heappop(timed_terms)
            answers += controller.on_terms(terms_stamp, value, now)
        if index >= schedule.controller_from and not schedule.skipped[index]:
            answers = controller.on_force(stamp, sample.force, now)
            answers += controller.on_state(stamp, sample.measured_position,
                                           sample.measured_velocity, now, applied)
        for terms_stamp, late in held_terms:
            answers += controller.on_terms(terms_stamp, late, now)
        held_terms = []
        for answer in answers:  # the observer takes the command (until the stage reports)
            if index >= schedule.observer_from:
                terms += observer.on_command(answer.stamp, answer.command.effort)
        for terms_stamp, value in terms:
            if schedule.terms_lost[index]:
                continue
            if math.isfinite(schedule.terms_at[index]):
                heapq.heappush(timed_terms, (float(schedule.terms_at[index]), order,
                                             terms_stamp, value))
                order += 1
            elif schedule.terms_late[index]:
                held_terms.append((terms_stamp, value))
            else:
                answers += controller.on_terms(terms_stamp, value, now)
        deliver(answers, now)

    tick_of = {stamp: k for k, stamp in enumerate(ns)}
    samples: list = [None] * steps
    efforts = np.full(steps, math.nan)
    for k in range(steps):
        t = float(stamps[k])
        while queue and schedule.handled[queue[0]] <= t:
            handle(queue.pop(0))
        while arrivals and arrivals[0][0] <= t:
            at, _, stamp, answer, plan = heapq.heappop(arrivals)
            gate.offer(stamp * 1e-9, answer.command.voltage, at, answer.command.effort, plan)
        if not queue and k >= schedule.controller_from:
            deliver(controller.on_tick(t), t)  # the controller node's watchdog timer
        decision = gate.tick(t, t)
        reasons.append(decision.reason)
        sample = plant.sample()
        samples[k] = sample
        efforts[k] = decision.effort
        queue.append(k)
        if schedule.handled[k] <= t:
            handle(queue.pop(0))
        answer = last_answer
        rows[k] = (t - float(stamps[0]), controller.setpoint, sample.force,
                   sample.contact_force, sample.position, sample.velocity, sample.disturbance,
                   math.nan if answer is None else answer.estimate,
                   decision.effort, decision.voltage)
        # The stage moves for the time to the next tick (whole periods), as plant_sim does.
        steps_held = 1 if k + 1 == steps else periods_between(ns[k], ns[k + 1], period_ns)
        for _ in range(steps_held):
            plant.step(decision.voltage)
    trace = Trace(*rows.T)
    safety = controller.safety
    trace.meta.update(faults=safety.faults, fault=safety.reason, source='twin',
                      law=controller.controller.mode, fallback=controller.fallback,
                      gate=dict(gate.counters) if hasattr(gate, 'counters') else {})
    return TwinRun(trace, dict(trace.meta['gate']), commands, reasons, safety.faults,
                   safety.reason)


def run_realtime(scenario: str, mode: str | None = None, duration: float = 2.0,
                 timing: Timing | Schedule | None = None,
                 files: Sequence[str | os.PathLike] = (),
                 overrides: Mapping[str, Mapping[str, Any]] | None = None,
                 sensor_delay: int = 0, report: bool = True) -> TwinRun:
    """
    Run a scenario through the twin with the real-time parameters; return the run.

    ``mode`` None keeps ``config/realtime.yaml``'s. ``sensor_delay`` (periods) makes the
    plant's sensors answer that late (``sensor.delay``), a delay the design does not know.
    """
    extra = {params.NODE_PLANT: {'sensor.delay': int(sensor_delay)}} if sensor_delay else None
    values = realtime_params(scenario, mode, files, merge_overrides(overrides, extra))
    system = System.from_params(values)
    timing = timing if timing is not None else Timing()
    steps = int(round(duration / system.period))
    schedule = (timing.schedule(steps, system.period, system.delay)
                if isinstance(timing, Timing) else timing)
    run = simulate_realtime(system, schedule, report)
    run.trace.meta.update(scenario=scenario, controller=values[params.NODE_CONTROLLER]['mode'])
    return run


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
