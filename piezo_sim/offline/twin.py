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

What real time adds to the lockstep order is timing, given per tick by a
:class:`~piezo_sim.offline.schedule.Schedule`: the tick's stamp (s), when the controller
handles the sample, when its answer reaches the gate, and whether the observer's terms of the
step reach the controller before the next sample. A
:class:`~piezo_sim.offline.schedule.Timing` draws a schedule from a seeded model (answer
latency, random misses, late terms, process stalls, tick jitter);
:func:`~piezo_sim.offline.bag_schedule.schedule_from_bag` takes one from a real-time bag, so
a recorded run can be replayed offline. A sensor that answers late, by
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
from typing import Any

import numpy as np

from piezo_force_control import params
from piezo_force_control.evaluation.trace import Trace
from piezo_force_control.loop.delayed_command import command_gate
from piezo_force_control.resources import config_path
from piezo_sim.offline.runner import load_system_params, merge_overrides, System
from piezo_sim.offline.schedule import Schedule, Timing
from piezo_sim.plant.ticks import periods_between

REALTIME_FILE = 'realtime.yaml'
"""The params file of real time under ``config/`` (what ``bringup --realtime`` loads)."""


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
