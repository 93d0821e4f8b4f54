"""
Monte Carlo robustness study of every force controller (``robustness`` console script).

``robustness --runs N --seed S --json PATH [--scheduler serial|processes|tcp://HOST:PORT]``
samples N stages (cases) of a study (default :data:`.study.DEFAULT_STUDY`), runs every
controller on each (common random numbers), and writes one record per case and controller to
PATH. Finished runs are kept in ``PATH.partial.jsonl`` as they arrive; the same command after
an interruption resumes from it. Prints the per-controller summary; ``--worst-dir`` gets the
worst cases as scenario params files, ``--plot`` the box plots.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from piezo_force_control.laws.chain import MODES
from piezo_sim.studies.robustness import summary
from piezo_sim.studies.robustness.execute import check_scheduler, Checkpoint, execute
from piezo_sim.studies.robustness.study import DEFAULT_STUDY, Study, StudyError


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f'{text} must be > 0')
    return value


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f'{text} must be >= 1')
    return value


def build_parser() -> argparse.ArgumentParser:
    """Return the command's argument parser."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--runs', type=_positive_int, required=True,
                        help='number of sampled stages (each run by every controller)')
    parser.add_argument('--seed', type=int, default=0, help='study seed (>= 0)')
    parser.add_argument('--json', required=True, metavar='PATH', help='records file to write')
    parser.add_argument('--scheduler', default='serial', help='serial, processes, or a Dask '
                        'scheduler address tcp://HOST:PORT')
    parser.add_argument('--workers', type=_positive_int, default=None,
                        help='processes of the local pool (default: one per core)')
    parser.add_argument('--duration', type=_positive_float, default=2.0,
                        help='simulated time per run (s)')
    parser.add_argument('--controller', action='append', choices=MODES,
                        help='only this controller (repeatable; default all)')
    parser.add_argument('--study', metavar='FILE', help='YAML study definition (default: the '
                        'built-in study)')
    parser.add_argument('--worst', type=int, default=3, help='worst cases saved per controller')
    parser.add_argument('--worst-dir', metavar='DIR', help='folder for the worst-case scenario '
                        'files (default: PATH without .json + _worst)')
    parser.add_argument('--plot', metavar='PNG', help='write the box plots here')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    return parser


def run(args: argparse.Namespace) -> tuple[Study, list[dict], tuple[str, ...]]:
    """Validate everything, execute (or resume) the study, write the records; return them."""
    study = (Study.from_file(args.study, args.seed) if args.study
             else Study.from_mapping(DEFAULT_STUDY, args.seed))
    scheduler = check_scheduler(args.scheduler)
    controllers = tuple(args.controller or MODES)
    header = {'fingerprint': study.fingerprint(duration=args.duration),
              'study': study.definition(), 'seed': study.seed, 'duration_s': args.duration}
    checkpoint = Checkpoint(args.json + '.partial.jsonl', header)
    try:
        records = execute(study, args.runs, controllers, args.duration, scheduler,
                          checkpoint, args.workers, progress=not args.no_progress)
    finally:
        checkpoint.close()
    with open(args.json, 'w', encoding='utf-8') as stream:
        json.dump(records, stream, indent=1, sort_keys=True)
    return study, records, controllers


def finish(args: argparse.Namespace, study: Study, records: list[dict],
           controllers: tuple[str, ...]) -> list[str]:
    """Save the worst cases and the plot, drop the checkpoint; return the worst-case files."""
    folder = args.worst_dir or os.path.splitext(args.json)[0] + '_worst'
    paths = (summary.save_worst_cases(records, controllers, study, folder, args.worst)
             if args.worst > 0 else [])
    if args.plot:
        summary.plot(records, controllers, args.plot)
    os.remove(args.json + '.partial.jsonl')  # the records file holds everything now
    return paths


def main(argv: list[str] | None = None) -> int:
    """Run the study; exit 2 on an invalid study, 130 when interrupted (resumable)."""
    args = build_parser().parse_args(argv)
    start = time.monotonic()
    try:
        study, records, controllers = run(args)
    except StudyError as error:
        print(f'robustness: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'\nrobustness: interrupted; finished runs are in {args.json}.partial.jsonl, '
              'the same command resumes', file=sys.stderr)
        return 130
    wall = time.monotonic() - start
    print(summary.markdown(records, controllers))
    print(f'\n{args.runs} cases x {len(controllers)} controllers, {args.duration:g} s each, '
          f'in {wall:.1f} s ({args.scheduler})')
    paths = finish(args, study, records, controllers)
    if paths:
        print(f'worst cases: {len(paths)} scenario files in {os.path.dirname(paths[0])}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
