"""
Validate each law on the stage: a short real-time closed loop, judged from its bag.

Each run is ``bringup --realtime --compose`` on the stage (``--stage sim|emulator|pi_gcs``)
with the candidate params file, ``duration`` s of closed loop, recorded; the observer and the
controller share a process, which gives the loop fewer messages and processes to wait for.
It starts at F_d = 0 and ramps to F_d over :data:`RAMP` s after :data:`HOLD` s (a setpoint
profile): the controller answers from its first sample on, before the stage applies its
commands (the nodes connect, the bridge closes the loop), and a law with an integrator would
wind up on a force error no command can change yet. Scenarios: ``nominal`` and, where the
stage is simulated (``sim``, ``emulator``), ``disturbance_20hz`` (the paper's 20 Hz input
disturbance, added by the simulated stage). From each bag: the force error (the true
contact force on ``sim``, the measured one on a stage) from ``settle`` s after the loop
closed (the first command other than the safe voltage) to the end, the overshoot, the
controller's latched faults, the achieved rate (the bridge's, on a stage; samples per
second of the bag on ``sim``) and whether the model check handed over to its fallback.
On a stage the loop closes when the bridge says so (its ``duration`` counts from then); on
``sim``, whose real-time plant starts before the nodes answer, when the true position first
moves. The error counts from ``settle`` s after the later of the loop's closing and the
first sample whose setpoint is F_d.

A run passes when it completed, latched no fault, did not hand over, and its RMS error is
below :data:`MAX_RMS_FRACTION` of F_d (an unstable loop does not hold the force). A run that
does not pass is run again, up to ``attempts`` runs in all (a real-time loop on shared cores
can miss a stretch of deadlines once); the table names the attempts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any

import numpy as np
from piezo_force_control import params
from piezo_force_control.evaluation import metrics
from piezo_force_control.evaluation.bag import read_trace
from piezo_force_control.evaluation.trace import Trace
from piezo_sim.bringup import cli as bringup
from piezo_sim.reports.stage_figures import closed_loop_figures, diagnostics

MAX_RMS_FRACTION = 0.2
"""Largest RMS force error, as a fraction of F_d, of a run that holds the force."""

MOVED = 1e-9
"""Displacement (m) from the first sample after which the stage has moved (the loop closed)."""

HOLD = 1.0
"""Time (s) at F_d = 0 from the controller's first step."""

RAMP = 0.05
"""Duration (s) of the ramp from 0 to F_d that follows."""

SETTLE = 1.0
"""Time (s) after the loop closed before the error counts (less in a short run: half)."""


@dataclass
class Run:
    """One validation run and its figures (NaN where the bag did not allow one)."""

    mode: str
    scenario: str
    bag: Path
    rms_N: float = math.nan
    overshoot_pct: float = math.nan
    rate_Hz: float = math.nan
    faults: list[str] = field(default_factory=list)
    handed_over: bool = False
    error: str = ''
    attempts: int = 1
    trace: Trace | None = None
    window: tuple[float, float] = (math.nan, math.nan)

    def verdict(self, setpoint: float) -> str:
        """Return '' when the run passes, else why not."""
        if self.error:
            return self.error
        if self.faults:
            return 'fault: ' + '; '.join(self.faults)
        if self.handed_over:
            return 'the model check handed over to the fallback law'
        if not (math.isfinite(self.rms_N) and self.rms_N <= MAX_RMS_FRACTION * abs(setpoint)):
            return (f'RMS error {self.rms_N * 1e3:.3g} mN above {MAX_RMS_FRACTION:.0%} of F_d: '
                    'does not hold the force (unstable?)')
        return ''


def scenarios(stage: str) -> tuple[str, ...]:
    """Return the validation scenarios on ``stage``: the 20 Hz one only where simulated."""
    return ('nominal',) if stage == 'pi_gcs' else ('nominal', 'disturbance_20hz')


def judge(run: Run, files: Sequence[str], on_stage: bool) -> None:
    """Fill ``run``'s figures from its bag; see the module docstring."""
    bridge: dict[str, Any] = dict(params.load_params(params.NODE_BRIDGE, files))
    rate, safe = float(bridge['control_rate']), float(bridge['safe_voltage'])
    trace = read_trace(run.bag)
    run.trace = trace
    end = metrics.duration(trace)
    closed = math.nan
    if on_stage:
        figure = closed_loop_figures(run.bag, rate, safe)
        closed = math.nan if figure['closed_s'] is None else float(figure['closed_s'])
        run.rate_Hz = float(figure['rate_Hz'])
    if not math.isfinite(closed):
        position = trace.position[np.isfinite(trace.position)]
        moved = np.flatnonzero(np.abs(trace.position - (position[0] if position.size else 0.0))
                               > MOVED)
        closed = float(trace.time[moved[0]] - trace.time[0]) if moved.size else 0.0
    reached = np.flatnonzero(trace.setpoint >= trace.setpoint[-1])
    start = max(closed, float(trace.time[reached[0]] - trace.time[0]) if reached.size else 0.0)
    run.window = (start + min(SETTLE, 0.5 * (end - start)), end)
    inside = (trace.time - trace.time[0] >= run.window[0])
    if not on_stage and inside.sum() > 1:
        span = trace.time[inside][-1] - trace.time[inside][0]
        run.rate_Hz = (inside.sum() - 1) / span if span > 0 else math.nan
    result = metrics.compute_metrics(trace, run.window)
    run.rms_N, run.overshoot_pct = result.rms_force_error_N, result.overshoot_pct
    if on_stage:
        modes = {values.get('mode') for _, _, _, values in diagnostics(run.bag, 'mode')}
        run.handed_over = bool(modes - {run.mode, None})


def validate(stage: str, modes: Sequence[str], files: Sequence[str], folder: Path,
             duration: float, say: Callable[[str], None] = print, host: str | None = None,
             port: int | None = None, emulator_args: Sequence[str] = (),
             attempts: int = 2, setpoint: float = 0.05,
             only: Sequence[str] | None = None) -> list[Run]:
    """
    Run every mode of ``modes`` on every scenario of :func:`scenarios`; return the runs.

    ``files``: the params files after the scenario's and ``config/realtime.yaml`` (the
    stage's own, then the candidate file); bags in ``folder/<scenario>_<mode>[_<attempt>]``,
    logs in ``folder/logs/``; ``setpoint`` (N) is F_d, which the verdict needs; ``only``:
    these of the scenarios.
    """
    runs = []
    for scenario in (s for s in scenarios(stage) if only is None or s in only):
        for mode in modes:
            run = Run(mode, scenario, folder / f'{scenario}_{mode}', error='not run')
            for attempt in range(1, attempts + 1):
                name = f'{scenario}_{mode}' + (f'_{attempt}' if attempt > 1 else '')
                run = _one(stage, scenario, mode, files, folder, name, duration, host, port,
                           emulator_args, say, attempt)
                if not run.verdict(setpoint):
                    break
            runs.append(run)
    return runs


def _one(stage: str, scenario: str, mode: str, files: Sequence[str], folder: Path, name: str,
         duration: float, host: str | None, port: int | None, emulator_args: Sequence[str],
         say: Callable[[str], None], attempt: int) -> Run:
    run = Run(mode, scenario, folder / name, attempts=attempt)
    setpoint = params.load_params(params.NODE_CONTROLLER,
                                  bringup_files(scenario, files))['force_setpoint']
    profile = [f'profile.times:=[0.0, {HOLD!r}, {HOLD + RAMP!r}]',
               f'profile.forces:=[0.0, 0.0, {setpoint!r}]']
    result = bringup.run(scenario, mode, duration, extra_files=list(files), bag=str(run.bag),
                         log_dir=str(folder / 'logs' / name), realtime=True, expect_fault=True,
                         stage=stage, host=host, port=port, emulator_args=emulator_args,
                         run_timeout=duration + 120.0, compose=True,
                         overrides={params.NODE_CONTROLLER: profile})
    run.faults = list(result.faults)
    if result.error or result.stopped or not run.bag.exists():
        run.error = f'the run failed: {result.error or result.stopped or "no bag"}'
    else:
        try:
            judge(run, bringup_files(scenario, files), stage != 'sim')
        except (OSError, ValueError, IndexError) as error:
            run.error = f'its bag could not be judged: {error}'
    say(f'      {scenario:17s} {mode:18s} RMS {run.rms_N * 1e3:9.4f} mN  overshoot '
        f'{run.overshoot_pct:6.2f} %  {run.rate_Hz:6.0f} Hz  faults {len(run.faults)}  '
        f'{result.wall_time:5.1f} s wall' + (f'  (attempt {attempt})' if attempt > 1 else ''))
    return run


def bringup_files(scenario: str, files: Sequence[str]) -> list[str]:
    """Return the params files of a real-time run of ``scenario`` with ``files`` after."""
    from piezo_force_control.resources import config_path
    from piezo_sim.offline.runner import params_files
    return params_files(scenario, [str(config_path('realtime.yaml')), *files])
