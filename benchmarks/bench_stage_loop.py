"""
Force control through the emulator in real time against lockstep.

For each controller, measured in this run on the machine it runs on:

1. ``bringup --stage emulator`` (``stage_emulator`` + ``stage_bridge`` + observer + controller
   + recorder, real time, ``config/realtime.yaml`` and the ``--params`` files) for
   ``--seconds`` of closed loop, F_d = 50 mN on the nominal scenario: the bridge's achieved
   rate, command latency p50/p99 (its ``/diagnostics``), the steady-state RMS error of the
   measured force (from ``--settle`` s after the loop closed), latched faults;
2. ``bringup --stage sim`` in lockstep with the same params files at the same rate (plus
   ``lockstep: true``, ``transport_delay: 0``: no transport delay is what lockstep means), the
   same sensors, for the same time: the same RMS error;
3. their ratio (target: <= 2), only where neither run latched a fault (a latched run's error
   is that of a retracted stage).

Usage: ``python benchmarks/bench_stage_loop.py [--modes pi,proposed_discrete,proposed]
[--params FILE] [--seconds S] [--settle S]``.
"""

import argparse
import math
from pathlib import Path
import tempfile

from piezo_force_control.resources import config_path
from piezo_sim.bringup import cli as bringup
from piezo_sim.reports.stage_figures import loop_figures

LOCKSTEP = '/**:\n  ros__parameters:\n    lockstep: true\n    transport_delay: 0\n'


def _mn(value):
    return f'{value * 1e3:.4g}' if value is not None and math.isfinite(value) else '-'


def measure(mode, files, seconds, settle, folder):
    """Return the emulator and lockstep figures of one controller."""
    emulator_bag = folder / f'emulator_{mode}'
    result = bringup.run('nominal', mode, seconds, files, bag=str(emulator_bag),
                         log_dir=str(folder / f'logs_emulator_{mode}'), stage='emulator',
                         expect_fault=True)
    emulator = loop_figures(emulator_bag, settle) if emulator_bag.exists() else {}
    emulator.update(error=result.error, faults=result.faults)
    lockstep_file = folder / 'lockstep.yaml'
    lockstep_file.write_text(LOCKSTEP, encoding='utf-8')
    lockstep_bag = folder / f'lockstep_{mode}'
    result = bringup.run('nominal', mode, seconds,
                         [str(config_path('realtime.yaml')), *files, str(lockstep_file)],
                         bag=str(lockstep_bag), log_dir=str(folder / f'logs_lockstep_{mode}'),
                         expect_fault=True)
    lockstep = loop_figures(lockstep_bag, settle) if lockstep_bag.exists() else {}
    lockstep.update(error=result.error, faults=result.faults)
    return emulator, lockstep


def main():
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--modes', default='pi,proposed_discrete,proposed')
    parser.add_argument('--params', action='append', default=[], metavar='FILE',
                        help='params file loaded after realtime.yaml in both runs')
    parser.add_argument('--seconds', type=float, default=4.0)
    parser.add_argument('--settle', type=float, default=1.0)
    args = parser.parse_args()
    print(f'params: realtime.yaml {" ".join(args.params)}; {args.seconds:g} s closed loop, '
          f'steady window from {args.settle:g} s after the loop closed')
    print('| controller | rate (Hz) | missed | latency p50 / p99 (ms) | real-time RMS (mN) | '
          'lockstep RMS (mN) | ratio | faults (real time) |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- |')
    with tempfile.TemporaryDirectory(prefix='bench-stage-') as tmp:
        for mode in args.modes.split(','):
            emulator, lockstep = measure(mode, args.params, args.seconds, args.settle,
                                         Path(tmp))
            rt, ls = emulator.get('rms_force_error_N'), lockstep.get('rms_force_error_N')
            clean = not any(run['faults'] or run['error'] for run in (emulator, lockstep))
            ratio = rt / ls if clean and rt is not None and ls else math.nan  # both held
            faults = '; '.join(emulator['faults'] + [emulator['error']][:bool(emulator['error'])])
            if lockstep['faults'] or lockstep['error']:
                faults += f' (lockstep: {"; ".join(lockstep["faults"]) or lockstep["error"]})'
            faults = faults or 'none'
            print(f'| {mode} | {emulator.get("rate", "-")} | '
                  f'{emulator.get("missed_deadlines", "-")} | '
                  f'{emulator.get("latency_p50_ms", "-")} / {emulator.get("latency_p99_ms", "-")} '
                  f'| {_mn(rt)} | {_mn(ls)} | {ratio:.3g} | {faults} |', flush=True)


if __name__ == '__main__':
    main()
