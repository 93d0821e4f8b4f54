"""The commissioning report: a Markdown page with the identification and validation figures."""

from __future__ import annotations

from collections.abc import Sequence
import math
from pathlib import Path

from piezo_force_control.stage_id.figures import write_figures
from piezo_force_control.stage_id.stage import StageIdentification
from piezo_sim.studies.commission.gains import TunedGains
from piezo_sim.studies.commission.validate import Run


def _cell(value: float, scale: float = 1.0, fmt: str = '.4g') -> str:
    return format(value * scale, fmt) if math.isfinite(value) else '-'


def validation_table(runs: Sequence[Run], setpoint: float) -> list[str]:
    """Return the Markdown table: scenario, mode, RMS error, overshoot, faults, rate, verdict."""
    lines = ['| scenario | mode | RMS error (mN) | overshoot (%) | faults | achieved rate (Hz) '
             '| attempts | verdict |', '| --- | --- | --- | --- | --- | --- | --- | --- |']
    for run in runs:
        why = run.verdict(setpoint)
        lines.append(f'| {run.scenario} | {run.mode} | {_cell(run.rms_N, 1e3)} | '
                     f'{_cell(run.overshoot_pct, 1.0, ".2f")} | {len(run.faults)} | '
                     f'{_cell(run.rate_Hz, 1.0, ".0f")} | {run.attempts} | '
                     f'{"pass" if not why else why} |')
    return lines


def write_report(folder: Path, stage: str, result: StageIdentification, gains: TunedGains,
                 runs: Sequence[Run], setpoint: float, out_file: str | None,
                 failure: str = '') -> Path:
    """Write ``folder/index.md`` with its figures; return the page's path."""
    folder.mkdir(parents=True, exist_ok=True)
    figures = write_figures(result, folder / 'identification')
    lines = [f'# Commissioning of stage `{stage}`', '',
             (f'Params file: `{out_file}`.' if out_file else
              f'**Nothing was written**: {failure}.'), '',
             '## Identification', '', '```', result.summary(), '```', '']
    lines += [f'![{p.stem}]({p.relative_to(folder).as_posix()})' for p in figures] + ['']
    lines += [f'## Tuning ({gains.rate:g} Hz, {gains.delay} period(s) of transport delay)', '',
              *[f'- {line}' for line in gains.lines()], '',
              '## Validation on the stage', '', *validation_table(runs, setpoint), '']
    from piezo_force_control.evaluation.figures import plot_comparison
    for scenario in dict.fromkeys(run.scenario for run in runs):
        traces = [run.trace for run in runs if run.scenario == scenario and run.trace]
        if traces:
            path = plot_comparison(traces, folder / f'validation_{scenario}.png', scenario)
            lines += [f'![validation {scenario}]({path.relative_to(folder).as_posix()})', '']
    page = folder / 'index.md'
    page.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return page
