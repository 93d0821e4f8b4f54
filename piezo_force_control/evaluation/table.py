"""The comparison table of runs, shared by ``paper_scenarios``, ``evaluate`` and the report."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import math
from typing import Any

from piezo_force_control.evaluation.metrics import compute_metrics, Metrics
from piezo_force_control.evaluation.metrics import STEADY_WINDOW, steady_window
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
    """Return the JSON record of one run: scenario, controller, metrics and ``extra``."""
    metrics = metrics or compute_metrics(trace)
    out: dict[str, Any] = {'scenario': trace.meta.get('scenario'),
                           'controller': trace.meta.get('controller')}
    out.update(metrics.as_record())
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


def caption(duration: float | None = None) -> str:
    """Return the sentence that says how the table's figures are measured."""
    start, stop = steady_window(duration) if duration else STEADY_WINDOW
    run = f'{duration:g} s runs; ' if duration else ''
    return (f'{run}errors are F_e - F_d of the true contact force over t in [{start:g}, '
            f'{stop:g}) s (after the transient); settling: last exit from a 2 % band; '
            'RMS d error: d_hat minus the true lumped disturbance over the same window.')
