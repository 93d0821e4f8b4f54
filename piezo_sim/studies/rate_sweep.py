"""
How fast must the loop run for the method to pay? RMS error under the 20 Hz disturbance.

For each control rate the proposed controller runs with its gains scaled to the rate
(:func:`piezo_sim.offline.runner.rate_overrides`), its discrete form with the gains of
:func:`piezo_sim.offline.runner.discrete_overrides`, and the PI baseline with gains re-tuned at
that rate and transport delay by the same procedure as ``tune_pi``
(:func:`piezo_sim.studies.tuning.tune`), and the ADRC baseline re-tuned at that rate by
``tune_adrc``'s procedure (:func:`piezo_sim.studies.tuning_adrc.tune`), so no controller is
handicapped by gains chosen for another rate. Offline runner with the
default (realistic) sensors unless params files say otherwise, a transport delay of
``--delay`` periods (default 1, as in real time), 2 s runs, the steady window of the table.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import math
from typing import Any

from piezo_force_control import params
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_sim.offline.runner import (delay_overrides, discrete_overrides, merge_overrides,
                                      rate_overrides, run_scenario)
from piezo_sim.reports.study_output import (add_output_options, new_figure, save_figure,
                                            write_outputs)
from piezo_sim.studies.pool import map_jobs
from piezo_sim.studies.tuning import antiwindup_gain, tune
from piezo_sim.studies.tuning_adrc import gains_overrides, tune as tune_adrc

RATES = (1000.0, 2000.0, 5000.0, 10000.0)
"""Control rates (Hz) of the sweep."""

CONTROLLERS = ('proposed', 'proposed_discrete', 'pi', 'adrc')
"""Modes the sweep compares."""

STABLE_ERROR = 0.5
"""A run counts as stable when its largest force error in the window is below this F_d and
the controller's safety layer never latched (an unstable loop trips the force limit)."""


_PI_TUNED: dict[tuple[float, int], tuple[float, float]] = {}
"""(rate Hz, delay periods) -> (Kp, Ki) of ``tune``: deterministic, so tuned once per process
(:func:`sweep` also files here what its pool's processes tuned, for the studies after it)."""


def _tuned_pi(rate: float, delay: int) -> tuple[float, float]:
    """Return (Kp, Ki) of ``tune`` at ``rate`` and ``delay`` (:data:`_PI_TUNED`)."""
    key = (float(rate), int(delay))
    if key not in _PI_TUNED:
        best = tune(rate=rate, delay=delay)
        _PI_TUNED[key] = best.proportional_gain, best.integral_gain
    return _PI_TUNED[key]


def pi_gains(kp: float, ki: float, rate: float) -> dict[str, dict[str, Any]]:
    """Return the overrides of the PI gains ``kp``, ``ki`` (1/s) at ``rate`` (Hz), with Kb."""
    return {params.NODE_CONTROLLER: {
        'pi.proportional_gain': kp, 'pi.integral_gain': ki,
        'pi.antiwindup_gain': antiwindup_gain(kp, ki, rate)}}


def pi_overrides(rate: float, delay: int = 0) -> dict[str, dict[str, Any]]:
    """Return the PI gains that ``tune`` finds at ``rate`` (Hz) and ``delay`` (periods)."""
    kp, ki = _tuned_pi(float(rate), int(delay))
    return pi_gains(kp, ki, rate)


def adrc_overrides(rate: float) -> dict[str, dict[str, Any]]:
    """Return the ADRC gains that ``tune_adrc``'s procedure finds at ``rate`` (Hz)."""
    best = tune_adrc(rate=rate)
    return gains_overrides(best.controller_bandwidth, best.observer_bandwidth, best.input_gain)


def mode_overrides(mode: str, rate: float, delay: int,
                   pi: dict[str, dict[str, Any]],
                   adrc: dict[str, dict[str, Any]] | None = None) -> dict[str, dict[str, Any]]:
    """Return the overrides of one mode at ``rate`` (Hz) with ``delay`` (periods)."""
    parts = [rate_overrides(rate), delay_overrides(delay), pi, adrc]
    if mode == 'proposed_discrete':
        parts.append(discrete_overrides(rate))
    return merge_overrides(*parts)


def sweep(rates: Sequence[float] = RATES, duration: float = 2.0,
          scenario: str = 'disturbance_20hz', progress: bool = False, delay: int = 1,
          controllers: Sequence[str] = CONTROLLERS,
          files: Sequence[str] = (), workers: int | None = None) -> list[dict[str, Any]]:
    """
    Return ``[{rate_Hz, controller, rms_force_error_N, ...}]`` for each rate and mode.

    First PI and ADRC are tuned at each rate, then each mode runs at each rate with them.
    Every tuning and every run is independent of the others: with ``workers`` other than 1
    they run in a process pool of that many processes (None: one per CPU), the longest
    first; the records come in the order of ``rates`` and ``controllers`` either way.
    """
    tunings = [(kind, float(rate), delay) for rate in rates
               for kind in ('pi', *(('adrc',) if 'adrc' in controllers else ()))]
    runs = [(float(rate), mode) for rate in rates for mode in controllers]
    # The fastest rate costs most (more steps per run): submitted first.
    tuned = dict(zip(tunings, map_jobs(_tune, tunings, workers, cost=lambda job: job[1])))
    for (kind, rate, _), gains in tuned.items():  # the pool's tunings, for later callers here
        if kind == 'pi':
            controller = gains[params.NODE_CONTROLLER]
            _PI_TUNED.setdefault((rate, delay), (controller['pi.proportional_gain'],
                                                 controller['pi.integral_gain']))
    jobs = [(rate, mode, delay, scenario, duration, tuple(files), tuned['pi', rate, delay],
             tuned.get(('adrc', rate, delay))) for rate, mode in runs]
    records = map_jobs(_run, jobs, workers, cost=lambda job: job[0])
    if progress:
        for record in records:
            print(f'  rate sweep: {record["rate_Hz"]:7.0f} Hz {record["controller"]:17s} RMS '
                  f'{record["rms_force_error_N"] * 1e3:.4g} mN', flush=True)
    return records


def _tune(job: tuple[str, float, int]) -> dict[str, dict[str, Any]]:
    """Return the overrides of one tuning: ``('pi' or 'adrc', rate Hz, delay periods)``."""
    kind, rate, delay = job
    return pi_overrides(rate, delay) if kind == 'pi' else adrc_overrides(rate)


def _run(job: tuple[Any, ...]) -> dict[str, Any]:
    """Return the record of one mode at one rate with the tuned PI and ADRC gains."""
    rate, mode, delay, scenario, duration, files, pi, adrc = job
    trace = run_scenario(scenario, mode, duration, files,
                         overrides=mode_overrides(mode, rate, delay, pi, adrc))
    metrics = compute_metrics(trace)
    setpoint = float(trace.setpoint[-1])
    controller = pi[params.NODE_CONTROLLER]
    return dict(rate_Hz=rate, controller=mode, delay_periods=delay,
                rms_force_error_N=metrics.rms_force_error_N,
                max_force_error_N=metrics.max_force_error_N,
                stable=bool(metrics.max_force_error_N < STABLE_ERROR * abs(setpoint)
                            and not trace.meta.get('faults')),
                pi_gains=(controller['pi.proportional_gain'], controller['pi.integral_gain']))


def plot(records: Sequence[dict[str, Any]], path: str, setpoint: float = 0.05) -> None:
    """Write the sweep as a log-log PNG figure: RMS force error (mN) against rate (kHz)."""
    fig, ax = new_figure(figsize=(6.4, 4.2))
    labels = {'proposed': 'proposed (paper form)', 'proposed_discrete': 'proposed (discrete)',
              'pi': 'PI (re-tuned)', 'adrc': 'ADRC (re-tuned)'}
    for mode, style in zip(labels, ('o-', 'd-', 's--', '^-.')):
        rows = [r for r in records if r['controller'] == mode]
        if rows:
            ax.loglog([r['rate_Hz'] / 1e3 for r in rows],
                      [r['rms_force_error_N'] * 1e3 for r in rows], style, label=labels[mode])
    ax.axhline(setpoint * 1e-3 * 1e3, color='grey', lw=0.8, ls=':')
    ax.text(1.0, setpoint * 1e-3 * 1e3 * 1.15, '0.1 % of F_d', color='grey', fontsize=8)
    ax.set_xlabel('control rate (kHz)')
    ax.set_ylabel('RMS force error, 20 Hz disturbance (mN)')
    delay = records[0].get('delay_periods', 0) if records else 0
    ax.set_title(f'Control-rate sweep (offline, {delay} period(s) delay)')
    ax.grid(True, which='both', lw=0.3)
    ax.legend()
    save_figure(fig, path, 120)


def _cell(record: dict[str, Any] | None) -> str:
    if record is None:
        return '-'
    text = f'{record["rms_force_error_N"] * 1e3:.4g}'
    return text if record.get('stable', True) else f'{text} (unstable)'


def markdown(records: Sequence[dict[str, Any]]) -> str:
    """Return the sweep as a Markdown table."""
    rates = sorted({r['rate_Hz'] for r in records})
    by = {(r['rate_Hz'], r['controller']): r for r in records}
    lines = ['| rate (kHz) | proposed RMS (mN) | proposed_discrete RMS (mN) | PI RMS (mN) | '
             'PI / best proposed | PI Kp, Ki (1/s) | ADRC RMS (mN) |',
             '| --- | --- | --- | --- | --- | --- | --- |']
    for rate in rates:
        q = by[rate, 'pi']
        best = min((by[rate, m]['rms_force_error_N'] for m in ('proposed', 'proposed_discrete')
                    if (rate, m) in by and by[rate, m].get('stable', True)), default=math.inf)
        ratio = q['rms_force_error_N'] / best if best else math.inf
        kp, ki = q['pi_gains']
        lines.append(f'| {rate / 1e3:g} | {_cell(by.get((rate, "proposed")))} | '
                     f'{_cell(by.get((rate, "proposed_discrete")))} | {_cell(q)} | '
                     f'{ratio:.1f} | {kp:.3g}, {ki:.3g} | {_cell(by.get((rate, "adrc")))} |')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print the sweep; ``--json PATH`` also writes the records."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--delay', type=int, default=1, help='transport delay (periods)')
    parser.add_argument('--rate', type=float, action='append', help='control rate (Hz; '
                        'repeatable; default 1, 2, 5, 10 kHz)')
    parser.add_argument('--duration', type=float, default=2.0, help='simulated time (s)')
    parser.add_argument('--params', action='append', default=[], metavar='FILE',
                        help='extra ROS params file (repeatable), loaded last')
    add_output_options(parser)
    args = parser.parse_args(argv)
    if args.delay < 0:
        parser.error(f'--delay {args.delay} must be >= 0 periods')
    records = sweep(tuple(args.rate or RATES), args.duration, progress=True, delay=args.delay,
                    files=tuple(args.params))
    print(markdown(records))
    write_outputs(args, records, plot)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
