"""
Print how the real-time loop's imperfections cost each controller, offline (not a test).

    python benchmarks/bench_realtime_offline.py [--rate 1000] [--delay 1] [--scenario ...]

The nodes' own loop objects (``ControlLoop``, ``ObserverLoop``, real time: ``lockstep``
false) and the plant's real command gate (``DelayedCommand``, ``transport_delay`` D), with
two imperfections the nodes show, drawn at random with a fixed seed:

* misses: the answer to a sample is not in at its tick (probability ``p``): the gate holds the
  last command, and the plant reports what it applies (``joint_states`` effort) unless
  ``--no-report``;
* late terms: the observer's terms of a step reach the controller only after its next sample
  (probability ``q``): the controller holds the newest estimate.

Prints the 20 Hz RMS and largest force error after the transient, the peak contact force of
the whole run and the faults latched, for ``proposed_discrete`` and PI (re-tuned by
``tune(rate, delay)``) over a grid of p and q. The miss and lateness rates measured through
the nodes are in the README ("Real sensors, real rates").
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from piezo_force_control.delayed_command import DelayedCommand
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_force_control.evaluation.trace import Trace
from piezo_sim.rate_sweep import mode_overrides, pi_overrides
from piezo_sim.runner import load_system_params, merge_overrides, System

EPOCH_NS = 1_700_000_000 * 1_000_000_000


def run(mode: str, rate: float, delay: int, misses: float, late: float, report: bool = True,
        scenario: str = 'disturbance_20hz', duration: float = 2.0, seed: int = 1,
        pi: dict | None = None) -> tuple[Trace, int]:
    """Return the trace of one run and the faults its controller latched."""
    rng = np.random.default_rng(seed)
    realtime = {node: {'lockstep': False} for node in ('force_controller',
                                                       'disturbance_observer')}
    overrides = merge_overrides(mode_overrides(mode, rate, delay, pi or {}), realtime)
    system = System.from_params(load_system_params(scenario, mode, (), overrides))
    plant, observer, controller = system.plant, system.observer_loop, system.control_loop
    period_ns = int(round(system.period * 1e9))
    gate = DelayedCommand(delay, plant.voltage, math.inf)
    steps = int(round(duration / system.period))
    rows = np.empty((steps, 10))
    late_terms: list = []
    for k in range(steps):
        stamp = EPOCH_NS + k * period_ns
        now = stamp * 1e-9
        decision = gate.tick(now, now)  # the voltage of [t_k, t_k+1], before sample k goes
        sample = plant.sample()
        applied = decision.effort if report else math.nan
        observer.on_force(stamp, sample.force)
        observer.on_state(stamp, sample.measured_position, sample.measured_velocity, applied)
        answers = controller.on_force(stamp, sample.force, now)
        answers += controller.on_state(stamp, sample.measured_position,
                                       sample.measured_velocity, now, applied)
        answer = answers[-1]
        for terms_stamp, terms in late_terms:
            controller.on_terms(terms_stamp, terms, now)
        late_terms = []
        for terms_stamp, terms in observer.on_command(stamp, answer.command.effort):
            if rng.random() < late:
                late_terms.append((terms_stamp, terms))
            else:
                controller.on_terms(terms_stamp, terms, now)
        if rng.random() >= misses:
            gate.offer(now, answer.command.voltage, now, answer.command.effort)
        rows[k] = (sample.time, controller.setpoint, sample.force, sample.contact_force,
                   sample.position, sample.velocity, sample.disturbance, answer.estimate,
                   answer.command.effort, answer.command.voltage)
        plant.step(decision.voltage)
    return Trace(*rows.T), controller.safety.faults


def main() -> None:
    """Print the grid."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rate', type=float, default=1000.0, help='control rate (Hz)')
    parser.add_argument('--delay', type=int, default=1, help='transport_delay (periods)')
    parser.add_argument('--scenario', default='disturbance_20hz')
    parser.add_argument('--no-report', action='store_true',
                        help='the plant does not report the effort it applies')
    args = parser.parse_args()
    pi = pi_overrides(args.rate, args.delay)
    print(f'{args.scenario}, {args.rate:g} Hz, transport_delay {args.delay}, report '
          f'{not args.no_report}')
    print('| mode | misses p | late terms q | RMS (mN) | max after transient (mN) | peak F (mN) '
          '| faults |')
    print('| --- | --- | --- | --- | --- | --- | --- |')
    for mode in ('proposed_discrete', 'pi'):
        for misses, late in ((0.0, 0.0), (0.15, 0.0), (0.4, 0.0), (0.15, 0.3), (0.15, 0.7)):
            trace, faults = run(mode, args.rate, args.delay, misses, late,
                                not args.no_report, args.scenario,
                                pi=pi if mode == 'pi' else None)
            metrics = compute_metrics(trace)
            print(f'| {mode} | {misses:g} | {late:g} | {metrics.rms_force_error_N * 1e3:.3f} | '
                  f'{metrics.max_force_error_N * 1e3:.2f} | '
                  f'{np.max(trace.contact_force) * 1e3:.1f} | {faults} |', flush=True)


if __name__ == '__main__':
    main()
