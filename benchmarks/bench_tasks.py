"""
Force-task targets, offline (``python benchmarks/bench_tasks.py [--out docs/force_tasks.md]``).

Prints, from runs of the offline runner (the nodes' own loop objects):

* on ``setpoint_step``, ``setpoint_ramp`` and ``contact_loss``: the RMS force error and the
  overshoot (force above the setpoint envelope of the last 20 ms) of ``proposed_2dof``
  against the tuned PI baseline; target: RMS below PI's and overshoot not above PI's;
* under the paper's 20 Hz disturbance: ``proposed_2dof`` against the paper's proposed law;
  target: RMS within 2 times;
* ``approach`` from 20 um at the speed limit: peak force for every law; target <= F_d + 10 %.

``--out FILE`` (from the repository root) also writes ``task_table`` into FILE
(``doc_blocks``): every task scenario with every controller the report compares, RMS error and
overshoot (peak force for ``approach``), over the run's second half.
"""

from __future__ import annotations

import argparse
import sys

import doc_blocks
from piezo_force_control.evaluation.task_metrics import task_metrics
from piezo_sim.offline.runner import (default_duration, run_scenario, TASK_CONTROLLERS,
                                      TASK_SCENARIOS)

F_D = 0.05

HEADERS = {'task_table': ('| scenario | ' + ' | '.join(
    f'{mode} RMS / overshoot (mN)' for mode in TASK_CONTROLLERS) + ' |',)}
"""The header row of the table this benchmark writes (``doc_blocks``)."""


def _metrics(scenario: str, mode: str):
    return task_metrics(run_scenario(scenario, mode, default_duration(scenario)))


def task_table() -> str:
    """Return ``task_table``: RMS / overshoot (mN) of each task scenario and controller."""
    lines = [HEADERS['task_table'][0], '| --- |' + ' --- |' * len(TASK_CONTROLLERS)]
    for scenario in TASK_SCENARIOS:
        found = [_metrics(scenario, mode) for mode in TASK_CONTROLLERS]
        if scenario == 'approach':
            cells = [f'{m.peak_force_N * 1e3:.4g} mN' for m in found]
            scenario = 'approach (peak force)'
        else:
            cells = [f'{m.rms_force_error_N * 1e3:.4g} / {m.overshoot_N * 1e3:.4g}'
                     for m in found]
        lines.append(f'| {scenario} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print every target with its figures; exit code 1 if one is missed."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--out', metavar='FILE',
                        help='also write the block of this benchmark that FILE holds')
    args = parser.parse_args(argv)
    missed = 0
    print('| target | improved | reference | met |')
    print('| --- | --- | --- | --- |')
    for scenario in ('setpoint_step', 'setpoint_ramp', 'contact_loss'):
        two_dof, pi = _metrics(scenario, 'proposed_2dof'), _metrics(scenario, 'pi')
        for name, a, b in (('RMS error', two_dof.rms_force_error_N, pi.rms_force_error_N),
                           ('overshoot', two_dof.overshoot_N, pi.overshoot_N)):
            met = a < b if name == 'RMS error' else a <= b
            missed += not met
            print(f'| {scenario}: proposed_2dof {name} {"<" if name == "RMS error" else "<="}'
                  f' pi | {a * 1e3:.4g} mN | {b * 1e3:.4g} mN | {"yes" if met else "NO"} |')
    two_dof = run_scenario('disturbance_20hz', 'proposed_2dof', 2.0)
    paper = run_scenario('disturbance_20hz', 'proposed', 2.0)
    a, b = task_metrics(two_dof).rms_force_error_N, task_metrics(paper).rms_force_error_N
    met = a <= 2.0 * b
    missed += not met
    print(f'| disturbance_20hz: proposed_2dof RMS <= 2 x proposed | {a * 1e3:.4g} mN | '
          f'{b * 1e3:.4g} mN (ratio {a / b:.2f}) | {"yes" if met else "NO"} |')
    for mode in ('proposed', 'pi', 'proposed_2dof'):
        peak = _metrics('approach', mode).peak_force_N
        met = peak <= 1.1 * F_D
        missed += not met
        print(f'| approach from 20 um: {mode} peak force <= F_d + 10 % | {peak * 1e3:.4g} mN | '
              f'{1.1 * F_D * 1e3:.4g} mN | {"yes" if met else "NO"} |')
    print(f'\n{missed} target(s) missed')
    if args.out:
        doc_blocks.write(args.out, {'task_table': task_table}, doc_blocks.command(
            __file__, sys.argv[1:] if argv is None else argv))
    return 1 if missed else 0


if __name__ == '__main__':
    sys.exit(main())
