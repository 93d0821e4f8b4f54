"""
Reproducible tuning of the ``proposed_2dof`` law (``tune_2dof`` console script).

Like ``tune_pi`` for the baseline, the two bandwidths of the two-degree-of-freedom law are not
picked by hand. The procedure, on runs that are not the report's task scenarios:

1. the tuning runs: nominal scenario, F_d = 50 mN until ``STEP_AT``, then 70 mN, for
   ``horizon`` seconds, on each object stiffness of ``OBJECTS`` (:data:`OBJECT_FACTORS`
   times the law's prior k_e_hat, which stays the nominal 2000 N/m: the object is
   unknown); score = the sum of the integrated
   absolute force errors (IAE) after the step (the prefilter sets the nominal response, the
   feedback bandwidth how much of it survives on the other objects);
2. admissible: on every object the force never exceeds the largest setpoint of the last
   20 ms by more than ``MAX_OVERSHOOT`` of the step
   (:mod:`piezo_force_control.evaluation.task_metrics`), and
   the RMS error under the paper's 20 Hz disturbance (``disturbance_20hz``, second half of a
   ``horizon`` run) is not above the paper's proposed law's on the same run (or that of
   another reference law: ``tune(reference=...)``);
3. a logarithmic grid over (bandwidth, prefilter_bandwidth), refined once around the best.

The damping ratio stays 1 (critical damping, no overshoot on the nominal object) and
k_e_hat's prior is the nominal object's stiffness. The result is written as a ROS params file,
``config/two_dof_tuned.yaml``, that every run loads. :func:`tune` also takes another stage
(params files of its plant and controller values, e.g. an identified model, whose prior
``proposed_2dof.environment_stiffness`` then sets the objects) and other base parameters
(a rate and a transport delay, :mod:`piezo_sim.offline.runner`'s overrides).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import functools
import math
from typing import Any

import numpy as np

from piezo_force_control import params
from piezo_force_control.evaluation.task_metrics import task_metrics
from piezo_force_control.resources import config_path
from piezo_sim.offline.runner import load_system_params, merge_overrides, simulate, System
from piezo_sim.studies import pool
from piezo_sim.studies.tuning import best_of_level

STEP_AT = 0.05
"""Time (s) of the tuning step."""
STEP = (0.05, 0.07)
"""Force before and after the tuning step (N)."""
OBJECT_FACTORS = (0.5, 1.0, 2.0)
"""Object stiffnesses of the tuning runs, as factors of the law's prior k_e_hat."""
OBJECTS = tuple(f * 2000.0 for f in OBJECT_FACTORS)
"""Object stiffnesses (N/m) of the tuning runs on the representative stage (prior 2000 N/m)."""
MAX_OVERSHOOT = 0.02
"""Largest admissible overshoot, as a fraction of the step."""


@dataclass(frozen=True)
class Stage:
    """What the runs are built on: params files after the base ones, and base overrides."""

    files: Sequence[str] = ()
    """Params files of the stage (plant and controller values); none: the representative."""
    overrides: Mapping[str, Mapping[str, Any]] | None = None
    """``{node: {name: value}}`` under the runs' own (e.g. a rate and a transport delay)."""

    def objects(self) -> tuple[float, ...]:
        """Return the object stiffnesses (N/m): :data:`OBJECT_FACTORS` times the prior."""
        prior = load_system_params('nominal', 'proposed_2dof', self.files, self.overrides)[
            params.NODE_CONTROLLER]['proposed_2dof.environment_stiffness']
        return tuple(f * prior for f in OBJECT_FACTORS)


REPRESENTATIVE = Stage()
"""The representative stage at the default rate (``config/two_dof_tuned.yaml``'s runs)."""


@dataclass(frozen=True)
class Candidate:
    """One evaluated pair of bandwidths."""

    bandwidth: float
    prefilter_bandwidth: float
    iae: float
    overshoot_N: float
    rms_20hz_N: float

    def admissible(self, rms_limit: float) -> bool:
        """Return True when the overshoot and the 20 Hz limits hold."""
        return (math.isfinite(self.iae) and self.overshoot_N <= MAX_OVERSHOOT * (STEP[1] - STEP[0])
                and self.rms_20hz_N <= rms_limit)


def _system(scenario: str, mode: str, controller: dict, plant: dict | None = None,
            stage: Stage = REPRESENTATIVE) -> System:
    values = load_system_params(scenario, mode, stage.files, merge_overrides(
        stage.overrides, {params.NODE_CONTROLLER: controller, params.NODE_PLANT: plant or {}}))
    return System.from_params(values)


def _gains(bandwidth: float, prefilter: float) -> dict:
    return {'proposed_2dof.bandwidth': bandwidth, 'proposed_2dof.prefilter_bandwidth': prefilter}


def rms_20hz(mode: str, horizon: float, controller: dict | None = None,
             stage: Stage = REPRESENTATIVE) -> float:
    """Return the RMS force error (N) of ``mode`` under the 20 Hz disturbance (second half)."""
    system = _system('disturbance_20hz', mode, controller or {}, stage=stage)
    return task_metrics(simulate(system, horizon)).rms_force_error_N


def evaluate(bandwidth: float, prefilter: float, horizon: float,
             stage: Stage = REPRESENTATIVE, bound: float = math.inf) -> Candidate:
    """
    Score one pair of bandwidths (Hz) on ``stage``.

    Once the IAE summed over the objects passes ``bound`` (N s, the best IAE of the levels
    before this one) the pair cannot win: the other objects and the 20 Hz run are skipped and every
    figure is inf.
    """
    gains = _gains(bandwidth, prefilter)
    step = dict(gains, **{'profile.times': [0.0, STEP_AT, STEP_AT],
                          'profile.forces': [STEP[0], STEP[0], STEP[1]]})
    iae, overshoot = 0.0, 0.0
    for stiffness in stage.objects():
        system = _system('nominal', 'proposed_2dof', step, {'environment.stiffness': stiffness},
                         stage)
        trace = simulate(system, horizon)
        after = trace.time >= STEP_AT
        error = np.abs(trace.contact_force - trace.setpoint)[after]
        iae += float(np.sum(error) * system.period) if np.all(np.isfinite(error)) else math.inf
        overshoot = max(overshoot, task_metrics(trace, window=(STEP_AT, horizon)).overshoot_N)
        if iae > bound:
            return Candidate(bandwidth, prefilter, math.inf, math.inf, math.inf)
    return Candidate(bandwidth, prefilter, iae, overshoot,
                     rms_20hz('proposed_2dof', horizon, gains, stage))


def _evaluate_job(job: tuple[float, float, float, Stage, float]) -> Candidate:
    return evaluate(*job)  # module level: a pool's worker runs it


def _line(level: int, cand: Candidate) -> str:
    return (f'  level {level}: bandwidth={cand.bandwidth:7.1f} Hz '
            f'prefilter={cand.prefilter_bandwidth:7.1f} Hz IAE={cand.iae:9.4g} N s '
            f'overshoot={cand.overshoot_N * 1e3:7.3f} mN rms20={cand.rms_20hz_N * 1e3:8.4f} mN')


def tune(horizon: float = 0.15, points: int = 5, refinements: int = 1,
         verbose: bool = False, stage: Stage = REPRESENTATIVE,
         reference: str = 'proposed', workers: int | None = 1) -> tuple[Candidate, float]:
    """
    Run the grid search; return the best admissible candidate and the 20 Hz limit (N).

    On ``stage``; the limit is the 20 Hz RMS error of the law ``reference`` on that stage.
    ``workers``: processes that score a level's grid side by side (None: one per CPU; 1: in
    this process); the result does not depend on it.
    """
    limit = rms_20hz(reference, horizon, stage=stage)
    ranges = [(50.0, 1000.0), (50.0, 1000.0)]
    best: Candidate | None = None
    with pool.executor(workers) as processes:
        for level in range(refinements + 1):
            jobs = [(float(bandwidth), float(prefilter), horizon, stage)
                    for bandwidth in np.geomspace(*ranges[0], points)
                    for prefilter in np.geomspace(*ranges[1], points)]
            best = best_of_level(_evaluate_job, jobs, best, processes, workers,
                                 lambda cand: cand.admissible(limit),
                                 functools.partial(_line, level) if verbose else None)
            if best is None:
                raise RuntimeError('no admissible proposed_2dof bandwidths in the search range')
            steps = [(high / low) ** (1.0 / (points - 1)) for low, high in ranges]
            ranges = [(best.bandwidth / steps[0], best.bandwidth * steps[0]),
                      (best.prefilter_bandwidth / steps[1], best.prefilter_bandwidth * steps[1])]
    assert best is not None
    return best, limit


def params_yaml(best: Candidate, limit: float) -> str:
    """Return the ROS params file text holding the tuned bandwidths."""
    return (
        '# Written by `tune_2dof` (piezo_sim/studies/tune_2dof.py): proposed_2dof bandwidths\n'
        '# from a grid search on a 50 -> 70 mN step on objects of 1000, 2000 and 4000 N/m\n'
        '# minimising the summed IAE with overshoot <= 2 % of the step and a 20 Hz disturbance\n'
        '# RMS error not above the paper law\'s. Do not edit by hand; re-run `tune_2dof`\n'
        '# instead.\n'
        f'# IAE {best.iae:.4g} N s, overshoot {best.overshoot_N * 1e3:.4f} mN, 20 Hz RMS '
        f'{best.rms_20hz_N * 1e3:.4g} mN (paper law {limit * 1e3:.4g} mN)\n'
        'force_controller:\n'
        '  ros__parameters:\n'
        '    proposed_2dof:\n'
        f'      bandwidth: {best.bandwidth!r}\n'
        f'      prefilter_bandwidth: {best.prefilter_bandwidth!r}\n')


def main(argv: list[str] | None = None) -> int:
    """Tune proposed_2dof and write ``config/two_dof_tuned.yaml`` (or ``--out``)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', default=None, help='params file to write '
                        '(default: config/two_dof_tuned.yaml of the source checkout)')
    parser.add_argument('--horizon', type=float, default=0.15, help='simulated time per run (s)')
    parser.add_argument('--verbose', action='store_true', help='print every candidate')
    args = parser.parse_args(argv)
    best, limit = tune(args.horizon, verbose=args.verbose, workers=None)  # every CPU
    out = args.out or str(config_path('two_dof_tuned.yaml'))
    with open(out, 'w', encoding='utf-8') as stream:
        stream.write(params_yaml(best, limit))
    print(f'bandwidth = {best.bandwidth:.6g} Hz, prefilter_bandwidth = '
          f'{best.prefilter_bandwidth:.6g} Hz, IAE = {best.iae:.4g} N s, overshoot = '
          f'{best.overshoot_N * 1e3:.4f} mN, 20 Hz RMS = {best.rms_20hz_N * 1e3:.4g} mN '
          f'(paper law {limit * 1e3:.4g} mN) -> {out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
