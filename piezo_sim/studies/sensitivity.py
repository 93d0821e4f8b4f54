"""
Sensitivity study: where each controller breaks on real sensors.

RMS force error under the 20 Hz disturbance of the proposed controller (paper form and
discrete form) and the PI baseline, across position-sensor noise levels x estimator (kind and
tuning) x control rate, with the default (realistic) sensors otherwise and a transport delay
(default one period, as in real time). The proposed gains follow the rate as in the rate sweep
(:mod:`piezo_sim.studies.rate_sweep`), PI is re-tuned at each rate and delay. PI uses only the
force, so it runs once per noise level and rate. ``reduced`` is the main job's grid, ``full`` the
whole one (``sensitivity --full`` or ``demo --full-sensitivity``).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import math
from typing import Any

from piezo_force_control import params
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_sim.offline.runner import merge_overrides, run_scenario
from piezo_sim.reports.study_output import (add_output_options, new_figure, save_figure,
                                            write_outputs)
from piezo_sim.studies.pool import map_jobs
from piezo_sim.studies.rate_sweep import mode_overrides, pi_overrides, RATES, STABLE_ERROR

ESTIMATORS: dict[str, dict[str, Any]] = {
    'kalman q=1': {'estimator.kind': 'kalman', 'estimator.disturbance_rate': 1.0},
    'kalman q=30': {'estimator.kind': 'kalman', 'estimator.disturbance_rate': 30.0},
    'difference 1 kHz': {'estimator.kind': 'difference', 'estimator.bandwidth': 1000.0},
    'difference 5 kHz': {'estimator.kind': 'difference', 'estimator.bandwidth': 5000.0},
}
"""Estimator variants: label -> shared ``estimator.*`` parameters."""

GRIDS: dict[str, dict[str, tuple]] = {
    'reduced': {'noise': (0.5e-9, 2e-9), 'estimators': ('kalman q=1', 'difference 5 kHz'),
                'rates': RATES},
    'full': {'noise': (0.1e-9, 0.5e-9, 2e-9, 5e-9), 'estimators': tuple(ESTIMATORS),
             'rates': RATES},
}
"""The main job's grid and the whole one: position noise (m rms), estimators, rates (Hz)."""

PROPOSED = ('proposed', 'proposed_discrete')


def _overrides(noise: float, estimator: dict[str, Any]) -> dict[str, dict[str, Any]]:
    shared = dict(estimator, **{'estimator.position_noise': noise})
    return {params.NODE_PLANT: dict(shared, **{'sensor.position_noise': noise}),
            params.NODE_OBSERVER: shared, params.NODE_CONTROLLER: shared}


def _run(mode: str, rate: float, delay: int, pi: dict, extra: dict, duration: float,
         scenario: str) -> dict[str, Any]:
    trace = run_scenario(scenario, mode, duration,
                         overrides=merge_overrides(mode_overrides(mode, rate, delay, pi), extra))
    metrics = compute_metrics(trace)
    rms = metrics.rms_force_error_N
    stable = bool(math.isfinite(rms) and metrics.max_force_error_N
                  < STABLE_ERROR * abs(float(trace.setpoint[-1])))
    return {'rms_force_error_N': rms, 'max_force_error_N': metrics.max_force_error_N,
            'stable': stable}


def study(grid: str = 'reduced', delay: int = 1, duration: float = 2.0,
          scenario: str = 'disturbance_20hz', progress: bool = False,
          workers: int | None = None) -> list[dict[str, Any]]:
    """
    Return one record per (noise, estimator, rate, controller); PI has estimator None.

    PI is tuned at each rate first (``rate_sweep``'s tuning, reused when it has run); the
    runs, independent of each other, go to a process pool of ``workers`` (None: one per CPU;
    1: none). The records come in the order of the grid either way.
    """
    spec = GRIDS[grid]
    pis = {rate: pi_overrides(rate, delay) for rate in spec['rates']}
    labels: list[tuple[dict[str, Any], str, str | None]] = []
    jobs = []
    for rate in spec['rates']:
        for noise in spec['noise']:
            base = {'position_noise_m': noise, 'rate_Hz': rate, 'delay_periods': delay}
            cases = [('pi', None, 'kalman q=1'),
                     *[(mode, label, label) for label in spec['estimators'] for mode in PROPOSED]]
            for mode, label, estimator in cases:
                labels.append((base, mode, label))
                jobs.append((mode, rate, delay, pis[rate],
                             _overrides(noise, ESTIMATORS[estimator]), duration, scenario))
    records = []
    for (base, mode, label), result in zip(labels, map_jobs(_run_job, jobs, workers,
                                                            cost=lambda job: job[1])):
        records.append(dict(base, controller=mode, estimator=label, **result))
        if progress:
            noise = base['position_noise_m']
            print(f'  sensitivity: {base["rate_Hz"]:6.0f} Hz {noise * 1e9:4.1f} nm '
                  f'{label or "":17s} {mode:17s} {result["rms_force_error_N"] * 1e3:.4g} mN',
                  flush=True)
    return records


def _run_job(job: tuple[Any, ...]) -> dict[str, Any]:
    """Return :func:`_run` of one job of :func:`study` (picklable, for the pool)."""
    return _run(*job)


def _cell(record: dict[str, Any] | None) -> str:
    if record is None:
        return '-'
    text = f'{record["rms_force_error_N"] * 1e3:.3g}'
    return text if record['stable'] else f'**{text}** (unstable)'


def markdown(records: Sequence[dict[str, Any]]) -> str:
    """Return the study as a Markdown table: rows noise x controller/estimator, columns rate."""
    rates = sorted({r['rate_Hz'] for r in records})
    by = {(r['position_noise_m'], r['controller'], r['estimator'], r['rate_Hz']): r
          for r in records}
    rows = sorted({(r['position_noise_m'], r['controller'], r['estimator'] or '')
                   for r in records}, key=lambda k: (k[0], k[1] != 'pi', k[2], k[1]))
    lines = ['| position noise (nm) | controller | estimator | '
             + ' | '.join(f'{rate / 1e3:g} kHz (mN)' for rate in rates) + ' |',
             '| --- | --- | --- | ' + ' | '.join('---' for _ in rates) + ' |']
    for noise, mode, label in rows:
        cells = [_cell(by.get((noise, mode, label or None, rate))) for rate in rates]
        lines.append(f'| {noise * 1e9:g} | {mode} | {label or "(force only)"} | '
                     + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def breakdown(records: Sequence[dict[str, Any]]) -> list[str]:
    """Return one plain sentence per controller/estimator: where it breaks (if anywhere)."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault((r['controller'], r['estimator'] or 'force only'), []).append(r)
    lines = []
    for (mode, label), rows in sorted(groups.items()):
        bad = [r for r in rows if not r['stable']]
        if not bad:
            worst = max(rows, key=lambda r: r['rms_force_error_N'])
            lines.append(f'{mode} ({label}): stable everywhere; largest RMS error '
                         f'{worst["rms_force_error_N"] * 1e3:.3g} mN at '
                         f'{worst["rate_Hz"] / 1e3:g} kHz, '
                         f'{worst["position_noise_m"] * 1e9:g} nm.')
            continue
        noises = {r['position_noise_m'] for r in rows}
        parts = []
        for rate in sorted({r['rate_Hz'] for r in bad}):
            broken = sorted(r['position_noise_m'] for r in bad if r['rate_Hz'] == rate)
            levels = ('every noise level' if set(broken) == noises else
                      ', '.join(f'{n * 1e9:g}' for n in broken) + ' nm')
            parts.append(f'{rate / 1e3:g} kHz ({levels})')
        held = sorted({r['rate_Hz'] for r in rows} - {r['rate_Hz'] for r in bad})
        tail = ('; holds at ' + ', '.join(f'{rate / 1e3:g}' for rate in held) + ' kHz'
                if held else '; holds nowhere in the grid')
        lines.append(f'{mode} ({label}): breaks (force error above {STABLE_ERROR:g} F_d) at '
                     + '; '.join(parts) + tail + '.')
    return lines


def plot(records: Sequence[dict[str, Any]], path: str) -> None:
    """Write the study as a PNG: RMS error against position noise, one panel per rate."""
    rates = sorted({r['rate_Hz'] for r in records})
    fig, axes = new_figure(1, len(rates), figsize=(3.2 * len(rates), 3.6), sharey=True,
                           squeeze=False)
    series = sorted({(r['controller'], r['estimator']) for r in records},
                    key=lambda k: (k[0], k[1] or ''))
    for ax, rate in zip(axes[0], rates):
        for mode, label in series:
            rows = sorted((r for r in records if r['rate_Hz'] == rate and r['controller'] == mode
                           and r['estimator'] == label), key=lambda r: r['position_noise_m'])
            if not rows:
                continue
            style = 's--' if mode == 'pi' else ('o-' if mode == 'proposed' else 'd-')
            ax.loglog([r['position_noise_m'] * 1e9 for r in rows],
                      [r['rms_force_error_N'] * 1e3 for r in rows], style, ms=4,
                      label=f'{mode}' + (f', {label}' if label else ''))
        ax.axhline(0.05, color='grey', lw=0.8, ls=':')
        ax.set_title(f'{rate / 1e3:g} kHz')
        ax.set_xlabel('position noise (nm rms)')
        ax.grid(True, which='both', lw=0.3)
    axes[0][0].set_ylabel('RMS force error, 20 Hz (mN)')
    axes[0][-1].legend(fontsize=6)
    save_figure(fig, path, 110)


def main(argv: list[str] | None = None) -> int:
    """Print the study; ``--json PATH`` writes the records, ``--figure PNG`` the figure."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--full', action='store_true', help='the whole grid (default reduced)')
    parser.add_argument('--delay', type=int, default=1, help='transport delay (periods)')
    parser.add_argument('--duration', type=float, default=2.0, help='simulated time (s)')
    add_output_options(parser)
    args = parser.parse_args(argv)
    if args.delay < 0:
        parser.error(f'--delay {args.delay} must be >= 0 periods')
    records = study('full' if args.full else 'reduced', args.delay, args.duration,
                    progress=True)
    print(markdown(records))
    print()
    print('\n'.join(breakdown(records)))
    write_outputs(args, records, plot)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
