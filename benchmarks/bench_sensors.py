"""
Print the figures of real sensors and real rates against their targets (not a test).

    python benchmarks/bench_sensors.py [--out docs/realtime.md]

- realistic default sensors, estimated velocity, 10 kHz: 20 Hz RMS error <= 0.1 % of F_d and
  >= 10x below the tuned PI with the same sensors;
- 2 kHz / 1 kHz with one period of transport delay: the discrete form stable in all four paper
  scenarios, 20 Hz RMS error >= 3x / 1.5x below PI re-tuned at that rate and delay;
- ideal sensors (config/sensors/ideal.yaml): the paper table of README.md unchanged.

``--out FILE`` (from the repository root) also measures and writes the blocks FILE holds
(``doc_blocks``): ``rate_sweep``, the table of ``rate_sweep --delay 1``, and ``sensitivity``,
the table of ``sensitivity --full`` (both in docs/realtime.md; each re-tunes PI, the sweep
also ADRC, at every rate: minutes).
"""

import argparse
from pathlib import Path
import re
import sys

import doc_blocks
from piezo_force_control.evaluation import table
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_sim.offline.paper_scenarios import run_all
from piezo_sim.offline.runner import ideal_sensors, run_scenario, SCENARIOS
from piezo_sim.studies import rate_sweep, sensitivity
from piezo_sim.studies.rate_sweep import mode_overrides, pi_overrides

F_D = 0.05
PAPER_MODES = ('proposed', 'impedance', 'pi')

HEADERS = {
    'rate_sweep': (rate_sweep.markdown([]).splitlines()[0],),
    'sensitivity': (sensitivity.markdown([
        {'rate_Hz': rate, 'position_noise_m': 0.0, 'controller': 'pi', 'estimator': None,
         'rms_force_error_N': 0.0, 'stable': True}
        for rate in sensitivity.GRIDS['full']['rates']]).splitlines()[0],),
}
"""The header row of the table of each block this benchmark writes (``doc_blocks``)."""

BLOCKS = {
    'rate_sweep': lambda: rate_sweep.markdown(rate_sweep.sweep(delay=1)),
    'sensitivity': lambda: sensitivity.markdown(sensitivity.study('full', delay=1)),
}
"""How each block is measured: the study's own function and table, at its defaults."""


def _metrics(scenario, mode, rate, delay, pi):
    overrides = mode_overrides(mode, rate, delay, pi)
    return compute_metrics(run_scenario(scenario, mode, 2.0, overrides=overrides))


def _readme_rows():
    text = (Path(__file__).resolve().parents[1] / 'README.md').read_text(encoding='utf-8')
    return [line for line in text.splitlines()
            if re.match(r'\| (nominal|deviation_20|disturbance_1hz|disturbance_20hz) \| '
                        r'(proposed|impedance|pi) \|', line)]


def main(argv: list[str] | None = None) -> None:
    """Run and print (and write the blocks of ``--out``)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--out', metavar='FILE',
                        help='also write the blocks of this benchmark that FILE holds')
    args = parser.parse_args(argv)
    print('10 kHz, realistic sensors, Kalman-estimated velocity, no transport delay:')
    pi10 = {}  # the shipped config/pi_tuned.yaml (tuned at 10 kHz)
    pi = _metrics('disturbance_20hz', 'pi', 10000.0, 0, pi10).rms_force_error_N
    for mode in ('proposed', 'proposed_discrete'):
        rms = _metrics('disturbance_20hz', mode, 10000.0, 0, pi10).rms_force_error_N
        print(f'  {mode:17s} 20 Hz RMS {rms * 1e6:7.2f} uN = {rms / F_D * 100:.3f} % of F_d '
              f'(target <= 0.1 %), PI {pi * 1e6:.1f} uN = {pi / rms:.1f}x (target >= 10x)')
    for rate, target in ((2000.0, 3.0), (1000.0, 1.5)):
        print(f'{rate / 1e3:g} kHz, one period of transport delay, realistic sensors:')
        pi_rate = pi_overrides(rate, 1)
        worst = 0.0
        for scenario in SCENARIOS:
            m = _metrics(scenario, 'proposed_discrete', rate, 1, pi_rate)
            worst = max(worst, m.max_force_error_N)
            print(f'  proposed_discrete {scenario:17s} max error {m.max_force_error_N * 1e3:.3f}'
                  f' mN, peak {m.peak_voltage_V:.1f} V')
        paper = _metrics('nominal', 'proposed', rate, 1, pi_rate).max_force_error_N
        print(f'  stable in all four: {worst < 0.5 * F_D} (largest error {worst / F_D * 100:.2f} '
              f'% of F_d); paper form, nominal: max error {paper * 1e3:.4g} mN')
        rms = _metrics('disturbance_20hz', 'proposed_discrete', rate, 1, pi_rate)
        rms_pi = _metrics('disturbance_20hz', 'pi', rate, 1, pi_rate)
        ratio = rms_pi.rms_force_error_N / rms.rms_force_error_N
        print(f'  20 Hz RMS: discrete {rms.rms_force_error_N * 1e3:.4g} mN, PI re-tuned '
              f'{rms_pi.rms_force_error_N * 1e3:.4g} mN: {ratio:.2f}x (target >= {target:g}x)')
    print('ideal sensors (config/sensors/ideal.yaml): paper table against README.md')
    records = run_all(SCENARIOS, PAPER_MODES, 2.0, (ideal_sensors(),))
    rows = table.markdown(records).splitlines()[2:]
    readme = _readme_rows()
    same = rows == readme
    print(f'  {len(rows)} rows, identical to the README table: {same}')
    if not same:
        for got, want in zip(rows, readme):
            if got != want:
                print(f'  got  {got}\n  want {want}')
    if args.out:
        doc_blocks.write(args.out, BLOCKS, doc_blocks.command(
            __file__, sys.argv[1:] if argv is None else argv))


if __name__ == '__main__':
    main()
