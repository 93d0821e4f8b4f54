"""
Print the core library's figures against the core's targets (not a test).

    python benchmarks/bench_core.py [--out README.md] [--out docs/adrc.md]

- 20 Hz disturbance: proposed RMS force error <= 0.1 % of F_d and >= 20x below the tuned PI;
- 20 % deviation: proposed steady-state error <= 0.01 % of F_d;
- all 12 paper runs (2 s at 10 kHz) in <= 10 s on one core;
- per-call cost of the pieces of one control period.

``--out FILE`` (repeatable, from the repository root) also writes the tables FILE holds
(``doc_blocks``): ``paper_table``, the paper's four scenarios with its three controllers on
ideal sensors (README.md), and ``adrc_table``, the same runs against the ADRC baseline
(docs/adrc.md).
"""

import argparse
import sys
import time

import doc_blocks
from piezo_force_control import params
from piezo_force_control.estimation.observer import DisturbanceObserver
from piezo_force_control.evaluation import table
from piezo_force_control.laws.chain import ForceController
from piezo_force_control.model import Measurement
from piezo_sim.offline.paper_scenarios import PAPER_MODES, run_all
from piezo_sim.offline.runner import ideal_sensors, load_system_params, SCENARIOS
from piezo_sim.plant.config import config_from_params
from piezo_sim.plant.simulator import PiezoPlant

ADRC_COLUMNS = ('scenario', 'proposed RMS (mN)', 'PI RMS (mN)', 'ADRC RMS (mN)',
                'ADRC settling (ms)', 'ADRC overshoot (%)')
"""Columns of ``adrc_table``."""

HEADERS = {'paper_table': (table.markdown([]).splitlines()[0],),
           'adrc_table': ('| ' + ' | '.join(ADRC_COLUMNS) + ' |',)}
"""The header row of each table of each block this benchmark writes (``doc_blocks``)."""


def _per_call(fn, n=20000):
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - start) / n * 1e6


def adrc_table(paper: list[dict]) -> str:
    """Return ``adrc_table``: the ADRC runs (ideal sensors, 2 s) beside the paper records."""
    adrc = run_all(SCENARIOS, ('adrc',), 2.0, (ideal_sensors(),))
    by = {(r['scenario'], r['controller']): r for r in paper + adrc}
    lines = [HEADERS['adrc_table'][0], '|' + '|'.join(' --- ' for _ in ADRC_COLUMNS) + '|']
    for scenario in SCENARIOS:
        ours = by[scenario, 'adrc']
        lines.append(
            f'| {scenario} | {by[scenario, "proposed"]["rms_force_error_N"] * 1e3:.4g} | '
            f'{by[scenario, "pi"]["rms_force_error_N"] * 1e3:.4g} | '
            f'{ours["rms_force_error_N"] * 1e3:.4g} | {ours["settling_time_s"] * 1e3:.1f} | '
            f'{ours["overshoot_pct"]:.2f} |')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run and print (and write the tables of ``--out``)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--out', action='append', default=[], metavar='FILE',
                        help='also write the blocks of this benchmark that FILE holds')
    args = parser.parse_args(argv)
    start = time.perf_counter()
    # The paper's setting: its three controllers on ideal sensors (bench_sensors.py: real ones).
    records = run_all(SCENARIOS, PAPER_MODES, 2.0, (ideal_sensors(),))
    wall = time.perf_counter() - start
    by = {(r['scenario'], r['controller']): r for r in records}
    f_d = params.defaults(params.NODE_CONTROLLER)['force_setpoint']
    rms_20 = by['disturbance_20hz', 'proposed']['rms_force_error_N']
    rms_20_pi = by['disturbance_20hz', 'pi']['rms_force_error_N']
    steady = abs(by['deviation_20', 'proposed']['mean_force_error_N'])
    print(f'20 Hz: proposed RMS error {rms_20 * 1e6:.2f} uN = {rms_20 / f_d * 100:.4f} % of F_d '
          f'(target <= 0.1 %)')
    print(f'20 Hz: PI / proposed RMS error = {rms_20_pi / rms_20:.1f}x (target >= 20x)')
    print(f'20 % deviation: proposed steady-state error {steady:.3e} N = '
          f'{steady / f_d * 100:.2e} % of F_d (target <= 0.01 %)')
    print(f'12 runs of 2 s at 10 kHz: {wall:.2f} s wall (target <= 10 s on one core)')

    values = load_system_params('disturbance_20hz', 'proposed', [ideal_sensors()])
    plant = PiezoPlant(config_from_params(values[params.NODE_PLANT]))
    observer = DisturbanceObserver.from_params(values[params.NODE_OBSERVER])
    controller = ForceController.from_params(values[params.NODE_CONTROLLER])
    sample = Measurement(45e-6, 0.0, 0.05)
    print('per call (us): plant.step '
          f'{_per_call(lambda: plant.step(0.0)):.1f}, plant.sample {_per_call(plant.sample):.1f}, '
          f'observer.step {_per_call(lambda: observer.step(sample, 4.5, 1e-4)):.1f}, '
          f'controller.step (proposed, incl. H^-1) '
          f'{_per_call(lambda: controller.step(sample, 0.05, 0.0, 1e-4)):.1f}')
    line = doc_blocks.command(__file__, sys.argv[1:] if argv is None else argv)
    for path in args.out:
        doc_blocks.write(path, {'paper_table': lambda: table.markdown(records),
                                'adrc_table': lambda: adrc_table(records)}, line)
    return 0


if __name__ == '__main__':
    sys.exit(main())
