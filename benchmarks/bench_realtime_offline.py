"""
Print how real-time imperfections cost each controller, on the offline twin (not a test).

    python benchmarks/bench_realtime_offline.py [--duration 2] [--out docs/realtime_twin.md]

The twin (``piezo_sim.offline.twin``) runs the nodes' own objects (command gate, effort report,
real-time loops) with ``config/realtime.yaml`` (1 kHz, ``transport_delay`` 1, the default
mode and PI with the gains ``tune(1000, 1)`` finds) on seeded timing models:

* the target conditions at 20 Hz: nominal, a sensor answering 1 and 2 periods late (delay
  D + 1, D + 2 that the design does not know), 40 % misses, 70 % late observer terms, stalls
  of the control processes of 20 ms once a second; RMS error after the transient, the peak
  contact force and faults, and the default mode's RMS over PI's;
* the four paper scenarios at nominal timing: faults;
* the default mode's margins without its model check (``fallback.*``), each imperfection
  alone: the largest sensor delay, miss rate and stall length (of the grids printed) that
  run 2 s with no fault; with the check, the law it ends with (the fallback, PI, where the
  model failed).

With ``--out FILE`` (from the repository root) the tables are also written into FILE's
``twin`` block (``doc_blocks``; docs/realtime_twin.md, which docs/benchmarks.md links).
"""

from __future__ import annotations

import argparse
import sys

import doc_blocks
import numpy as np
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_sim.offline.runner import SCENARIOS
from piezo_sim.offline.schedule import Timing
from piezo_sim.offline.twin import run_realtime

CONDITIONS = (
    ('nominal', Timing(), 0),
    ('sensor delay +1 period (D + 1)', Timing(), 1),
    ('sensor delay +2 periods (D + 2)', Timing(), 2),
    ('40 % misses', Timing(misses=0.4), 0),
    ('70 % late observer terms', Timing(late_terms=0.7), 0),
    ('20 ms stalls once a second', Timing(stall=0.02, stall_every=1.0), 0),
)
"""(label, timing, sensor delay in periods) of the target conditions."""

MISS_GRID = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
STALL_GRID = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)  # s
DELAY_GRID = (1, 2, 3)  # periods


NO_CHECK = {'force_controller': {'fallback.mode': 'none'}}
"""Overrides that turn the model check (``fallback.*``) off."""

HEADERS = {'twin': (
    '| condition | default mode RMS | its law at the end | without the model check | PI RMS | '
    'default / PI | default peak F | PI peak F | faults (default, PI) |',
    '| scenario | default RMS (mN) | faults |')}
"""The header rows of the tables of the block this benchmark writes (``doc_blocks``)."""


def measure(mode: str | None, timing: Timing, sensor_delay: int, scenario: str,
            duration: float, overrides: dict | None = None) -> dict:
    """Return RMS and peak force (mN), the faults and the law at the end of one twin run."""
    run = run_realtime(scenario, mode, duration, timing, sensor_delay=sensor_delay,
                       overrides=overrides)
    metrics = compute_metrics(run.trace)
    return {'mode': run.trace.meta['controller'], 'law': run.trace.meta['law'],
            'rms': metrics.rms_force_error_N * 1e3,
            'peak': float(np.max(run.trace.contact_force)) * 1e3, 'faults': run.faults,
            'fault': run.fault, 'missed': run.gate.get('missed', 0)}


def _holds(result: dict) -> bool:
    return result['faults'] == 0


def margin(label: str, values, make, duration: float) -> str:
    """Return the largest value of ``values`` whose run (``make(value)``) holds, as text."""
    held = None
    for value in values:
        timing, delay = make(value)
        result = measure(None, timing, delay, 'disturbance_20hz', duration, NO_CHECK)
        if not _holds(result):
            break
        held = value
    return f'{label}: ' + ('none of the grid' if held is None else f'{held:g}')


def main(argv: list[str] | None = None) -> int:
    """Print (and write) the tables."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=2.0, help='run length (s)')
    parser.add_argument('--out', metavar='FILE',
                        help='also write the block of this benchmark that FILE holds')
    args = parser.parse_args(argv)
    lines = [f'Offline twin of the real-time path, {args.duration:g} s runs: '
             '`config/realtime.yaml` (1 kHz, `transport_delay` 1), realistic sensors, 20 Hz '
             'disturbance, mN after the transient; PI with the gains `tune(1000, 1)` finds.', '',
             HEADERS['twin'][0], '| --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    default_mode = None
    for label, timing, delay in CONDITIONS:
        own = measure(None, timing, delay, 'disturbance_20hz', args.duration)
        bare = measure(None, timing, delay, 'disturbance_20hz', args.duration, NO_CHECK)
        pi = measure('pi', timing, delay, 'disturbance_20hz', args.duration)
        default_mode = own['mode']
        ratio = own['rms'] / pi['rms'] if own['faults'] == 0 else float('nan')
        lines.append(f'| {label} | {own["rms"]:.3f} | {own["law"]} | '
                     + ('trips' if bare['faults'] else f'{bare["rms"]:.3f}')
                     + f' | {pi["rms"]:.3f} | '
                     + ('trips' if own['faults'] else f'{ratio:.2f}')
                     + f' | {own["peak"]:.1f} | {pi["peak"]:.1f} | {own["faults"]}, '
                     f'{pi["faults"]} |')
        print(lines[-1], flush=True)
    lines += ['', f'Default mode: `{default_mode}`. Paper scenarios at nominal timing:', '',
              HEADERS['twin'][1], '| --- | --- | --- |']
    for scenario in SCENARIOS:
        own = measure(None, Timing(), 0, scenario, args.duration)
        lines.append(f'| {scenario} | {own["rms"]:.3f} | {own["faults"]} |')
        print(lines[-1], flush=True)
    lines += ['', 'Margins of the default mode without the model check (each imperfection '
              f'alone, 20 Hz, no fault in {args.duration:g} s; largest value of the grid that '
              'holds):', '']
    for text in (
            margin('sensor delay (periods beyond the design D)', DELAY_GRID,
                   lambda e: (Timing(), e), args.duration),
            margin('miss probability', MISS_GRID, lambda p: (Timing(misses=p), 0),
                   args.duration),
            margin('stall once a second (s)', STALL_GRID,
                   lambda s: (Timing(stall=s, stall_every=1.0), 0), args.duration)):
        lines.append(f'- {text}')
        print(lines[-1], flush=True)
    if args.out:
        doc_blocks.write(args.out, {'twin': lambda: '\n'.join(lines)}, doc_blocks.command(
            __file__, sys.argv[1:] if argv is None else argv))
    return 0


if __name__ == '__main__':
    sys.exit(main())
