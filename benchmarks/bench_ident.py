"""
Print the identification figures against the identification targets (not a test).

    python benchmarks/bench_ident.py [--lengths] [--out docs/identification.md]

- ``identify`` on the bags of one free-space and one contact excitation (4.25 s each at
  10 kHz): compute time (target < 30 s), and the identified m, c, k against the plant's;
- the 20 Hz disturbance scenario, proposed controller, with the identified params file
  instead of the ground truth: RMS force error ratio (target <= 1.5x), both measured here.

``--lengths``: the same for excitations of several lengths on the main job's stage (the
``nominal`` scenario's files, as ``ident_report`` records them): the default, the main job's
former one and :data:`piezo_sim.reports.ident_report.SHORT`; with ``--out`` the table goes
into that file's ``excitation_lengths`` block.
"""

import argparse
from pathlib import Path
import shutil
import sys
import tempfile
import time

import doc_blocks

from piezo_force_control import params
from piezo_force_control.evaluation.bag import write_trace
from piezo_force_control.model import ActuatorModel
from piezo_force_control.stage_id.cli import main as identify
from piezo_force_control.stage_id.excitation import Excitation
from piezo_force_control.stage_id.recording import load
from piezo_force_control.stage_id.stage import identify_stage, write
from piezo_sim.bringup.excite_run import excite_values, simulate_excitation
from piezo_sim.offline.runner import params_files
from piezo_sim.reports.ident_report import check, PARAMETERS, SHORT

LENGTHS = {
    'default': {},
    'main job until 2026-12-22': {'excite.sine_duration': 2.0, 'excite.sine_frequency': 1.5,
                                  'excite.step_duration': 0.1, 'excite.chirp_duration': 0.5},
    'ident_report.SHORT': SHORT,
}
"""Excitations compared by ``--lengths`` (``excite`` overrides)."""
COLUMNS = ('excitation', 'length (s)', 'm error (%)', 'c error (%)', 'k error (%)',
           'hysteresis operators, RMS residue (nm)', '20 Hz RMS force error vs true parameters')
HEADERS = {'excitation_lengths': ('| ' + ' | '.join(COLUMNS) + ' |',)}
"""The header row of each table this script writes, by block (``test_readme`` checks them)."""


def lengths() -> str:
    """Identify the main job's stage from each of :data:`LENGTHS`; return a Markdown table."""
    rows = [HEADERS['excitation_lengths'][0], '| ' + ' | '.join('---' for _ in COLUMNS) + ' |']
    folder = Path(tempfile.mkdtemp(prefix='bench-ident-'))
    try:
        for label, overrides in LENGTHS.items():
            bags = []
            for name, reach in (('free', {'environment.contact_position': 1.0}),
                                ('contact', {})):
                values = params.load_params(params.NODE_PLANT, params_files('nominal'), reach)
                excite = excite_values(values, overrides)
                bags.append(folder / f'{len(rows)}_{name}')
                write_trace(simulate_excitation(values, excite), bags[-1])
            result = identify_stage([load(bag) for bag in bags])
            stage = folder / f'{len(rows)}.yaml'
            write(result, stage)
            found = check(result, stage)
            errors = ' | '.join(f'{found.errors_percent[n]:+.3f}' for n in PARAMETERS)
            fit = result.hysteresis
            rows.append(f'| {label} | {Excitation.from_params(excite).duration + 0.05:.2f} | '
                        f'{errors} | {fit.model.n_operators}, '
                        f'{fit.report.rms_error_m * 1e9:.1f} | {found.ratio:.3f}x |')
            print(rows[-1], flush=True)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return '\n'.join(rows) + '\n'


def main() -> None:
    """Record, identify, run the closed loop with both files, print."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--lengths', action='store_true',
                        help='compare the excitation lengths (LENGTHS) on the main job\'s stage')
    parser.add_argument('--out', help='with --lengths: write the table into this file')
    args = parser.parse_args()
    if args.lengths:
        text = lengths()
        if args.out:
            doc_blocks.write(args.out, {'excitation_lengths': lambda: text},
                             doc_blocks.command(__file__, sys.argv[1:]))
        return
    folder = Path(tempfile.mkdtemp(prefix='bench-ident-'))
    try:
        free = params.load_params(params.NODE_PLANT, (), {'environment.contact_position': 1.0})
        contact = params.load_params(params.NODE_PLANT)
        for name, values in (('free', free), ('contact', contact)):
            write_trace(simulate_excitation(values, excite_values(values)), folder / name)
        out = folder / 'stage.yaml'
        start = time.perf_counter()
        code = identify([str(folder / 'free'), str(folder / 'contact'), '--out', str(out),
                         '--no-figures'])
        wall = time.perf_counter() - start
        print(f'identify (2 bags of 4.25 s at 10 kHz): {wall:.1f} s wall, exit {code} '
              '(target < 30 s)')
        identified = ActuatorModel.from_params(params.load_params(params.NODE_CONTROLLER, [out]))
        found = check(identified, out)
        for name in PARAMETERS:
            print(f'model.{name}: identified {getattr(identified, name):.6g}, true '
                  f'{found.true[name]:.6g} ({found.errors_percent[name]:+.3f} %)')
        print(f'20 Hz, proposed: RMS force error {found.rms_identified_N * 1e6:.2f} uN with '
              f'the identified file, {found.rms_true_N * 1e6:.2f} uN with the true '
              f'parameters: {found.ratio:.2f}x (target <= 1.5x)')
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == '__main__':
    main()
