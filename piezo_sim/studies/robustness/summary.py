"""Distributions, best shares, worst cases and the box plot of a robustness study's records."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import math
import os
from typing import Any

import numpy as np
from piezo_sim.studies.robustness.study import scenario_yaml, Study


def _by_controller(records: Sequence[Mapping[str, Any]],
                   controllers: Sequence[str]) -> dict[str, list[Mapping[str, Any]]]:
    return {name: [r for r in records if r['controller'] == name] for name in controllers}


def best_shares(records: Sequence[Mapping[str, Any]],
                controllers: Sequence[str]) -> dict[str, float]:
    """
    Return, per controller, the share of cases on which it has the least RMS force error.

    Only cases that every controller ran count; an unstable run never wins; a case on which
    no controller is stable counts for nobody (the shares then sum to less than 1).
    """
    cases: dict[int, dict[str, Mapping[str, Any]]] = {}
    for record in records:
        cases.setdefault(record['case'], {})[record['controller']] = record
    complete = [runs for runs in cases.values() if all(name in runs for name in controllers)]
    wins = dict.fromkeys(controllers, 0)
    for runs in complete:
        stable = [(runs[name]['rms_force_error_N'], name) for name in controllers
                  if runs[name]['stable'] and runs[name]['rms_force_error_N'] is not None]
        if stable:
            wins[min(stable)[1]] += 1
    return {name: (wins[name] / len(complete) if complete else math.nan)
            for name in controllers}


def _quantile(values: list[float], q: float) -> float:
    return float(np.quantile(values, q)) if values else math.nan


def summary_rows(records: Sequence[Mapping[str, Any]],
                 controllers: Sequence[str]) -> list[dict[str, Any]]:
    """Return one row per controller: runs, instability rate, RMS and overshoot quantiles."""
    shares = best_shares(records, controllers)
    rows = []
    for name, runs in _by_controller(records, controllers).items():
        stable = [r for r in runs if r['stable']]
        rms = [r['rms_force_error_N'] for r in stable if r['rms_force_error_N'] is not None]
        over = [r['overshoot_pct'] for r in stable if r['overshoot_pct'] is not None]
        rows.append({'controller': name, 'runs': len(runs),
                     'unstable': len(runs) - len(stable),
                     'instability_rate': (len(runs) - len(stable)) / len(runs) if runs else
                     math.nan,
                     'rms_median_N': _quantile(rms, 0.5), 'rms_p90_N': _quantile(rms, 0.9),
                     'rms_max_N': max(rms) if rms else math.nan,
                     'overshoot_median_pct': _quantile(over, 0.5),
                     'overshoot_max_pct': max(over) if over else math.nan,
                     'best_share': shares[name]})
    return rows


def _fmt(value: float, scale: float, spec: str) -> str:
    return '-' if not math.isfinite(value) else format(value * scale, spec)


def markdown(records: Sequence[Mapping[str, Any]], controllers: Sequence[str]) -> str:
    """Return the per-controller summary as a Markdown table (forces in mN)."""
    lines = ['| controller | runs | unstable (%) | RMS median (mN) | RMS p90 (mN) | '
             'RMS max (mN) | overshoot median (%) | overshoot max (%) | best on (% of cases) |',
             '| --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for row in summary_rows(records, controllers):
        cells = [_fmt(row['instability_rate'], 100.0, '.1f'),
                 _fmt(row['rms_median_N'], 1e3, '.4g'), _fmt(row['rms_p90_N'], 1e3, '.4g'),
                 _fmt(row['rms_max_N'], 1e3, '.4g'),
                 _fmt(row['overshoot_median_pct'], 1.0, '.2f'),
                 _fmt(row['overshoot_max_pct'], 1.0, '.2f'),
                 _fmt(row['best_share'], 100.0, '.1f')]
        lines.append(f'| {row["controller"]} | {row["runs"]} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def worst_cases(records: Sequence[Mapping[str, Any]], controller: str,
                count: int) -> list[Mapping[str, Any]]:
    """Return the ``count`` worst runs of a controller: failures first, then by RMS error."""
    runs = [r for r in records if r['controller'] == controller]
    return sorted(runs, key=lambda r: (r['stable'], -(r['rms_force_error_N'] or math.inf)
                                       if r['stable'] else 0.0, r['case']))[:count]


def save_worst_cases(records: Sequence[Mapping[str, Any]], controllers: Sequence[str],
                     study: Study, folder: str, count: int = 3) -> list[str]:
    """Write the worst cases of every controller as scenario params files; return the paths."""
    os.makedirs(folder, exist_ok=True)
    paths = []
    for name in controllers:
        for rank, record in enumerate(worst_cases(records, name, count), 1):
            note = (f'worst {rank} of {name}: '
                    + (f'RMS error {record["rms_force_error_N"]:.4g} N' if record['stable']
                       else f'failed ({record["failure"]})'))
            path = os.path.join(folder, f'{name}_worst{rank}_case{record["case"]}.yaml')
            with open(path, 'w', encoding='utf-8') as stream:
                stream.write(scenario_yaml(study, record['case'], note))
            paths.append(path)
    return paths


def plot(records: Sequence[Mapping[str, Any]], controllers: Sequence[str], path: str,
         title: str = '') -> None:
    """Write box plots of the RMS force error and the overshoot per controller (PNG)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    groups = _by_controller(records, controllers)
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.2))
    for ax, key, scale, label in ((axes[0], 'rms_force_error_N', 1e3, 'RMS force error (mN)'),
                                  (axes[1], 'overshoot_pct', 1.0, 'overshoot (%)')):
        data = [[r[key] * scale for r in groups[name] if r['stable'] and r[key] is not None]
                or [math.nan] for name in controllers]
        ax.boxplot(data, showfliers=True)
        ax.set_xticks(range(1, len(controllers) + 1), [
            f'{name}\n{sum(not r["stable"] for r in groups[name])} unstable'
            for name in controllers])
        ax.set_ylabel(label)
        if key == 'rms_force_error_N':
            ax.set_yscale('log')
        ax.grid(True, axis='y', which='both', lw=0.3)
    fig.suptitle(title or 'Robustness study (stable runs)')
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
