"""The comparison table of runs, shared by ``paper_scenarios``, ``evaluate`` and the report."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import math
from typing import Any

from piezo_force_control.evaluation.metrics import compute_metrics, force_source, Metrics
from piezo_force_control.evaluation.metrics import STEADY_WINDOW, steady_window, window_of
from piezo_force_control.evaluation.trace import Trace

COLUMNS = (
    ('scenario', 'scenario', '{}'),
    ('controller', 'controller', '{}'),
    ('rms_force_error_N', 'RMS error (mN)', 'mN'),
    ('max_force_error_N', 'max error (mN)', 'mN'),
    ('mean_force_error_N', 'mean error (mN)', 'mN'),
    ('settling_time_s', 'settling (ms)', 'ms'),
    ('overshoot_pct', 'overshoot (%)', '{:.2f}'),
    ('rms_disturbance_error_N', 'RMS d error (mN)', 'mN'),
    ('peak_voltage_V', 'peak V', '{:.2f}'),
)
"""Record key, column heading and format of each table column."""


def record(trace: Trace, metrics: Metrics | None = None, **extra: Any) -> dict[str, Any]:
    """
    Return the JSON record of one run: scenario, controller, metrics and ``extra``.

    Besides the :class:`Metrics` fields: ``force_source`` (``ground_truth`` or ``measured``:
    which force the errors are of), ``steady_window_s`` ([start, stop) in s from the run's
    first sample, the default window of :func:`~.metrics.window_of`), and where the trace
    has them, ``clock`` (``sim`` or ``system``) and ``controller_source`` (where the
    controller's name comes from, :func:`piezo_force_control.evaluation.bag.read_trace`).
    """
    metrics = metrics or compute_metrics(trace)
    out: dict[str, Any] = {'scenario': trace.meta.get('scenario'),
                           'controller': trace.meta.get('controller')}
    out.update(metrics.as_record())
    out['force_source'] = force_source(trace)
    out['steady_window_s'] = list(window_of(trace))
    out.update({key: trace.meta[key] for key in ('clock', 'controller_source')
                if key in trace.meta})
    out.update(extra)
    return out


def _cell(value: Any, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '-'
    if fmt == 'mN':
        return f'{value * 1e3:.4g}'
    if fmt == 'ms':
        return f'{value * 1e3:.1f}'
    return fmt.format(value)


def markdown(records: Sequence[Mapping[str, Any]]) -> str:
    """Return the records as a Markdown table (forces in mN, times in ms)."""
    head = '| ' + ' | '.join(title for _, title, _ in COLUMNS) + ' |'
    rule = '|' + '|'.join(' --- ' for _ in COLUMNS) + '|'
    rows = ['| ' + ' | '.join(_cell(rec.get(key), fmt) for key, _, fmt in COLUMNS) + ' |'
            for rec in records]
    return '\n'.join([head, rule, *rows])


def caption(duration: float | None = None,
            records: Sequence[Mapping[str, Any]] = ()) -> str:
    """
    Return the sentence that says how the table's figures are measured.

    ``records`` (optional) name the force each run is judged on and, for wall-clock runs,
    their window (``force_source``, ``clock``, ``steady_window_s`` of :func:`record`).
    """
    sources = {rec['force_source'] for rec in records if rec.get('force_source') is not None}
    force = {frozenset({'measured'}): 'the measured force',
             frozenset(): 'the true contact force',
             frozenset({'ground_truth'}): 'the true contact force'}.get(
                 frozenset(sources), 'the true contact force where it was recorded, else the '
                 'measured force (column force_source of metrics.json)')
    if any(rec.get('clock') == 'system' for rec in records):
        stops = {round(rec['steady_window_s'][1], 3) for rec in records
                 if rec.get('steady_window_s')}
        start = min(rec['steady_window_s'][0] for rec in records if rec.get('steady_window_s'))
        window = (f'[{start:g}, {stops.pop():g}) s' if len(stops) == 1
                  else f'[{start:g} s, the end of each run)')
        run = 'wall-clock runs, t from the first sample; '
    else:
        start, stop = steady_window(duration) if duration else STEADY_WINDOW
        window = f'[{start:g}, {stop:g}) s'
        run = f'{duration:g} s runs; ' if duration else ''
    return (f'{run}errors are F_e - F_d of {force} over t in {window} (after the '
            'transient); settling: last exit from a 2 % band; RMS d error: d_hat minus the '
            'true lumped disturbance over the same window.')
