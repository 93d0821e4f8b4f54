"""
The main job's force-task section: every task scenario offline, a few through the nodes.

Every scenario of :data:`~piezo_sim.offline.runner.TASK_SCENARIOS` with the controllers of
:data:`~piezo_sim.offline.runner.TASK_CONTROLLERS` through the offline runner on the default
(realistic) sensors, :data:`~piezo_sim.offline.runner.TASK_DURATION` of sim time each; the runs of
:data:`NODE_RUNS` also through ``plant_sim``, ``disturbance_observer``, ``force_controller``
and ``bag_recorder`` in lockstep, read back from their bags and compared with the offline
figures; one figure of the force in every task scenario.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import functools
import math
from pathlib import Path
from typing import Any

from piezo_force_control.evaluation.bag import read_trace
from piezo_force_control.evaluation.task_metrics import task_metrics, TaskMetrics
from piezo_force_control.evaluation.trace import Trace
from piezo_sim.bringup import cli as bringup
from piezo_sim.bringup.lanes import run_in_lanes
from piezo_sim.bringup.run_result import Result
from piezo_sim.offline.runner import run_scenario, TASK_CONTROLLERS, TASK_DURATION, TASK_SCENARIOS
from piezo_sim.studies.pool import map_jobs

NODE_RUNS = (('approach', 'proposed_2dof'), ('setpoint_step', 'proposed_2dof'))
"""(scenario, controller) runs the main job also makes through the nodes."""


def _row(scenario: str, controller: str, m: TaskMetrics) -> str:
    return (f'| {scenario} | {controller} | {m.rms_force_error_N * 1e3:.4g} | '
            f'{m.overshoot_N * 1e3:.4g} | {m.peak_force_N * 1e3:.4g} |')


def figure_grid(count: int, columns: int, row_height: float) -> tuple[Any, Any]:
    """Return (figure, axes array) of ``count`` panels, ``columns`` wide; extra ones hidden."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    rows = -(-count // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(12, row_height * rows), sharex=True,
                             squeeze=False)
    for axis in axes.flat[count:]:
        axis.set_visible(False)
    return fig, axes


def _plot(traces: dict[tuple[str, str], Trace], scenarios: Sequence[str], path: Path) -> None:
    import matplotlib.pyplot as plt
    fig, axes = figure_grid(len(scenarios), 3, 2.4)
    for axis, scenario in zip(axes.flat, scenarios):
        first = traces[scenario, TASK_CONTROLLERS[0]]
        axis.plot(first.time, first.setpoint * 1e3, 'k--', lw=1, label='F_d')
        for controller in TASK_CONTROLLERS:
            trace = traces[scenario, controller]
            axis.plot(trace.time, trace.contact_force * 1e3, lw=1, label=controller)
        axis.set_xlim(0.0 if scenario == 'approach' else TASK_DURATION / 2, TASK_DURATION)
        axis.set_title(scenario, fontsize=9)
        axis.grid(True, alpha=0.3)
    for axis in axes[:, 0]:
        axis.set_ylabel('F_e (mN)')
    for axis in axes[-1]:
        axis.set_xlabel('time (s)')
    axes.flat[0].legend(loc='upper right', fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _offline(job: tuple[str, str]) -> Trace:
    """Return the offline trace of one (scenario, controller) of the task runs."""
    return run_scenario(*job, TASK_DURATION)


def section(out: Path, say: Callable[[str], None] = print,
            scenarios: Sequence[str] = TASK_SCENARIOS,
            node_runs: Sequence[tuple[str, str]] = NODE_RUNS, compose: bool = False,
            lanes: int = 1) -> tuple[list[str], bool]:
    """
    Run, compare, draw; return the report's Markdown lines and whether all went.

    ``compose``: the node runs compose the observer and the controller (``bringup --compose``);
    ``lanes``: node runs at a time (:mod:`piezo_sim.bringup.lanes`).
    """
    folder = out / 'tasks'
    keys = [(s, c) for s in scenarios for c in TASK_CONTROLLERS]
    traces = dict(zip(keys, map_jobs(_offline, keys)))  # side by side on the cores
    offline = {key: task_metrics(trace) for key, trace in traces.items()}
    ok, worst, rows = True, 0.0, []

    def job(scenario: str, controller: str, domain: int | None) -> Result:
        name = f'{scenario}_{controller}'
        result = bringup.run(scenario, controller, TASK_DURATION, bag=str(folder / 'bags' / name),
                             log_dir=str(folder / 'logs' / name), compose=compose,
                             domain_id=domain)
        say(f'      {scenario:17s} {controller:13s} {result.wall_time:6.1f} s wall  '
            + ('ok' if result.ok else f'FAILED: {result.error or result.returncodes}'))
        return result

    results = run_in_lanes([functools.partial(job, *run) for run in node_runs], lanes)
    for (scenario, controller), result in zip(node_runs, results):
        name = f'{scenario}_{controller}'
        if not result.ok:
            ok = False
            rows.append(f'| {scenario} | {controller} | run failed: '
                        f'{result.error or result.returncodes} | | |')
            continue
        ros = task_metrics(read_trace(folder / 'bags' / name))
        ref = offline[scenario, controller]
        for a, b in zip(ros.__dict__.values(), ref.__dict__.values()):
            worst = max(worst, abs(a - b) / max(abs(b), 1e-12) if abs(a - b) > 1e-12 else 0.0)
        rows.append(_row(scenario, controller, ros))
    _plot(traces, scenarios, folder / 'tasks.png')
    agree = worst < 1e-6
    lines = ['## Force tasks (docs/force_tasks.md)', '',
             f'Every task scenario (`config/scenarios/`) offline on the default realistic '
             f'sensors, {TASK_DURATION:g} s of sim time at 10 kHz, figures over '
             f'[{TASK_DURATION / 2:g}, {TASK_DURATION:g}) s where the events are; overshoot: '
             'the contact force above the largest setpoint of the last 20 ms; peak: over the '
             'whole run (mN).', '',
             '| scenario | controller | RMS error (mN) | overshoot (mN) | peak force (mN) |',
             '| --- | --- | --- | --- | --- |',
             *[_row(s, c, offline[s, c]) for s, c in offline], '',
             'Through the nodes (lockstep, `bag_recorder`, read back from `tasks/bags/`):', '',
             '| scenario | controller | RMS error (mN) | overshoot (mN) | peak force (mN) |',
             '| --- | --- | --- | --- | --- |', *rows, '',
             ('The bags give the offline figures: largest relative difference '
              f'{worst:.1e}.' if agree else f'**The bags and the offline runner disagree** '
              f'(largest relative difference {worst:.3g}).'), '',
             '![force tasks](tasks/tasks.png)', '']
    return lines, ok and agree and all(math.isfinite(m.rms_force_error_N)
                                       for m in offline.values())
