"""
Print the robustness study's throughput against its targets (not a test).

    python benchmarks/bench_robustness.py [--cases N] [--duration S] [--out FILE]

- runs/s serial vs the local process pool (one worker per core) and the speed-up (target
  >= 1.8x on 2 cores);
- throughput per core vs the offline runner's single-run rate (``run_scenario``);
- the time for 1,000 runs of 2 s at 10 kHz (target < 10 min on 2 cores), extrapolated from the
  measured pool rate (a run: one controller on one sampled stage), and for 1,000 stages with
  every controller.

Serial and pool runs are measured in the same process one after the other, so their ratio is
meaningful on a shared machine; absolute figures vary with the load.

The pool runs are the default study (seed 0) of ``--cases`` stages with every controller, the
records ``robustness --runs N --seed 0 --duration S`` makes; ``--out FILE`` (from the
repository root) writes their summary table into FILE's ``robustness_table`` block
(``doc_blocks``; docs/robustness.md: ``--cases 40 --duration 0.5``).
"""

import argparse
import os
import sys
import time

import doc_blocks
from piezo_force_control.laws.chain import MODES
from piezo_sim.offline.runner import run_scenario
from piezo_sim.studies.robustness import summary
from piezo_sim.studies.robustness.execute import execute
from piezo_sim.studies.robustness.study import DEFAULT_STUDY, Study

HEADERS = {'robustness_table': (summary.markdown([], MODES).splitlines()[0],)}
"""The header row of the table this benchmark writes (``doc_blocks``)."""


def main(argv: list[str] | None = None) -> None:
    """Measure and print (and write the table of ``--out``)."""
    parser = argparse.ArgumentParser()
    parser.add_argument('--cases', type=int, default=4, help='stages of the pool run')
    parser.add_argument('--duration', type=float, default=2.0, help='sim time per run (s)')
    parser.add_argument('--out', metavar='FILE',
                        help='also write the block of this benchmark that FILE holds')
    args = parser.parse_args(argv)
    study = Study.from_mapping(DEFAULT_STUDY, 0)
    workers = os.cpu_count() or 1
    single = []
    for mode in MODES:
        start = time.perf_counter()
        run_scenario('nominal', mode, args.duration)
        single.append(time.perf_counter() - start)
    single_rate = len(single) / sum(single)

    serial_cases = max(1, args.cases // workers)
    start = time.perf_counter()
    serial = execute(study, serial_cases, MODES, args.duration)
    serial_rate = len(serial) / (time.perf_counter() - start)

    start = time.perf_counter()
    pooled = execute(study, args.cases, MODES, args.duration, 'processes', workers=workers)
    pool_rate = len(pooled) / (time.perf_counter() - start)
    assert pooled[:len(serial)] == serial, 'the pool records differ from the serial ones'

    print(f'{args.duration:g} s runs at 10 kHz, {workers} cores, controllers {", ".join(MODES)}')
    print(f'offline runner, single runs: {single_rate:.3f} runs/s')
    print(f'serial study ({len(serial)} runs): {serial_rate:.3f} runs/s '
          f'({serial_rate / single_rate:.2f}x the single-run rate)')
    print(f'process pool ({len(pooled)} runs, {workers} workers): {pool_rate:.3f} runs/s, '
          f'speed-up {pool_rate / serial_rate:.2f}x over serial (target >= 1.8x on 2 cores)')
    print(f'per core: {pool_rate / workers:.3f} runs/s = '
          f'{pool_rate / workers / single_rate:.2f}x the offline single-run rate')
    print(f'1,000 runs of {args.duration:g} s (extrapolated from {len(pooled)}): '
          f'{1000 / pool_rate / 60:.1f} min (target < 10 min); 1,000 stages x {len(MODES)} '
          f'controllers: {1000 * len(MODES) / pool_rate / 60:.1f} min')
    if args.out:
        doc_blocks.write(args.out, {'robustness_table': lambda: summary.markdown(pooled, MODES)},
                         doc_blocks.command(__file__, sys.argv[1:] if argv is None else argv))


if __name__ == '__main__':
    main()
