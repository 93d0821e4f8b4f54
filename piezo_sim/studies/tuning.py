"""
Reproducible tuning of the PI force-control baseline (``tune_pi`` console script).

So that the comparison with the proposed controller is fair, the PI gains are not picked by
hand. The procedure:

1. Linear margins: the loop ``C(s) G(s) e^{-s dt / 2}`` with ``C = Kp + Ki / s`` and the
   in-contact plant ``G = F_e / T = (c_e s + k_e) / ((m + m_e) s^2 + (c + c_e) s + k + k_e)``
   (nominal values, half a period of zero-order-hold delay) must have a gain margin of at least
   6 dB and a phase margin of at least 45 deg.
2. Among gains that pass, simulate the nominal scenario (offline runner, the same code as every
   other run) for ``horizon`` seconds and keep the gains with the least integrated absolute
   force error (IAE) whose overshoot is at most 5 %.
3. A coarse logarithmic grid over (Kp, Ki) is refined twice around the best point.

The back-calculation gain is set to ``Kb = Ki / Kp`` (tracking time constant = integral time),
capped at half the control rate. The result is written as a ROS params file,
``config/pi_tuned.yaml``, that every run loads.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import functools
import math
from typing import Any, Protocol, TypeVar

import numpy as np

from piezo_force_control import params
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_force_control.evaluation.trace import Trace
from piezo_force_control.resources import config_path
from piezo_sim.offline.runner import (delay_overrides, ideal_sensors, load_system_params,
                                      merge_overrides, rate_overrides, simulate, System)
from piezo_sim.studies import pool


class Scored(Protocol):
    """A candidate of a grid search: its integrated absolute force error (N s)."""

    @property
    def iae(self) -> float:
        """Return the IAE of |F_e - F_d| (N s)."""


C = TypeVar('C', bound=Scored)

SLICES = 20
"""A candidate's run is simulated in this many slices (:func:`scored_run`)."""

MIN_GAIN_MARGIN = 2.0
MIN_PHASE_MARGIN_DEG = 45.0
MAX_OVERSHOOT_PCT = 5.0


class WithinLimits:
    """
    The admissibility of an evaluated candidate (PI here, ADRC in :mod:`.tuning_adrc`).

    For a dataclass with ``gain_margin`` (dB), ``phase_margin_deg``, ``overshoot_pct`` and
    ``iae`` fields.
    """

    gain_margin: float
    phase_margin_deg: float
    iae: float
    overshoot_pct: float

    @property
    def admissible(self) -> bool:
        """Return True when the margins and the overshoot limit hold, IAE finite."""
        return (self.gain_margin >= MIN_GAIN_MARGIN
                and self.phase_margin_deg >= MIN_PHASE_MARGIN_DEG
                and self.overshoot_pct <= MAX_OVERSHOOT_PCT and math.isfinite(self.iae))


@dataclass(frozen=True)
class Candidate(WithinLimits):
    """One evaluated gain pair."""

    proportional_gain: float
    integral_gain: float
    gain_margin: float
    phase_margin_deg: float
    iae: float
    overshoot_pct: float


def contact_plant_response(plant_values: Mapping[str, Any], w: np.ndarray) -> np.ndarray:
    """
    Return ``G(j w) e^{-j w tau}``: the in-contact plant F_e / T at ``w`` (rad/s).

    ``G = (c_e s + k_e) / ((m + m_e) s^2 + (c + c_e) s + k + k_e)`` with the nominal values;
    the loop delay tau is half a period of zero-order hold plus ``transport_delay`` periods.
    """
    m = plant_values['model.mass'] + plant_values['environment.mass']
    c = plant_values['model.damping'] + plant_values['environment.damping']
    k = plant_values['model.stiffness'] + plant_values['environment.stiffness']
    ce, ke = plant_values['environment.damping'], plant_values['environment.stiffness']
    delay = (0.5 + plant_values.get('transport_delay', 0)) / plant_values['control_rate']
    s = 1j * w
    return (ce * s + ke) / (m * s**2 + c * s + k) * np.exp(-s * delay)


def margin_frequencies(plant_values: Mapping[str, Any]) -> np.ndarray:
    """Return the frequency grid (rad/s) of the margin checks: 1 rad/s to Nyquist."""
    return np.logspace(0, math.log10(math.pi * plant_values['control_rate']), 20000)


def stability_margins(loop: np.ndarray) -> tuple[float, float]:
    """Return (gain margin, phase margin in deg) of a loop's response on an increasing grid."""
    magnitude = np.abs(loop)
    phase = np.unwrap(np.angle(loop))
    crossings = np.flatnonzero(np.diff(np.sign(phase + math.pi)))
    gain_margin = (float(1.0 / np.max(magnitude[crossings])) if crossings.size else math.inf)
    unity = np.flatnonzero(np.diff(np.sign(magnitude - 1.0)))
    phase_margin = (float(np.min(180.0 + np.degrees(phase[unity]))) if unity.size else 180.0)
    return gain_margin, phase_margin


def loop_margins(kp: float, ki: float, plant_values: Mapping[str, Any]) -> tuple[float, float]:
    """Return (gain margin, phase margin in deg) of the PI loop on the in-contact plant."""
    w = margin_frequencies(plant_values)
    return stability_margins((kp + ki / (1j * w)) * contact_plant_response(plant_values, w))


def evaluate(kp: float, ki: float, horizon: float, rate: float = 10000.0,
             delay: int = 0, files: Sequence[str] = (), bound: float = math.inf) -> Candidate:
    """
    Score one gain pair on the nominal scenario at ``rate`` (Hz) and ``delay`` (periods).

    The search runs on the paper's ideal sensors (``config/sensors/ideal.yaml``), so that the
    gains do not depend on one noise realisation; the PI law uses only the force anyway.
    ``files`` (params files loaded after those) describe another stage than the
    representative one, e.g. an identified model: plant and controller values; the margins
    are then those of that stage's in-contact plant. IAE and overshoot are inf when the
    margins reject the gains or the run's IAE passed ``bound`` (N s; :func:`scored_run`).
    """
    gains = {params.NODE_CONTROLLER: {'pi.proportional_gain': kp, 'pi.integral_gain': ki,
                                      'pi.antiwindup_gain': antiwindup_gain(kp, ki, rate)}}
    values = load_system_params('nominal', 'pi', files=[ideal_sensors(), *files], overrides=(
        merge_overrides(rate_overrides(rate), delay_overrides(delay), gains)))
    gm, pm = loop_margins(kp, ki, values[params.NODE_PLANT])
    if gm < MIN_GAIN_MARGIN or pm < MIN_PHASE_MARGIN_DEG:
        return Candidate(kp, ki, gm, pm, math.inf, math.inf)
    scored = scored_run(System.from_params(values), horizon, bound)
    if scored is None:
        return Candidate(kp, ki, gm, pm, math.inf, math.inf)
    trace, error = scored
    overshoot = compute_metrics(trace, window=(0.0, horizon)).overshoot_pct
    return Candidate(kp, ki, gm, pm, error, overshoot)


def scored_run(system: System, horizon: float, bound: float = math.inf
               ) -> tuple[Trace, float] | None:
    """
    Simulate ``horizon`` (s); return the trace and its IAE of |F_e - F_d| (N s).

    None once the IAE so far exceeds ``bound``: a search keeps a candidate only if its IAE
    is below the best one's so far, and the IAE only grows with time, so such a run cannot
    win. The run goes in :data:`SLICES` slices (``simulate`` continues a run) and the IAE
    returned is the sum over the whole trace, as if it had run in one piece.
    """
    steps = int(round(horizon / system.period))
    per_slice = max(1, -(-steps // SLICES))
    parts: list[Trace] = []
    so_far = 0.0
    done = 0
    while done < steps:
        part = simulate(system, min(per_slice, steps - done) * system.period)
        parts.append(part)
        done += part.time.size
        so_far += iae(part, system.period)
        if so_far > bound * (1.0 + 1e-9):  # the margin covers the slices' rounding
            return None
    trace = Trace.concatenate(parts)
    return trace, iae(trace, system.period)


def iae(trace: Trace, period: float) -> float:
    """Return the integrated absolute force error sum |F_e - F_d| dt (N s) of ``trace``."""
    return float(np.sum(np.abs(trace.contact_force - trace.setpoint)) * period)


def best_of_level(evaluate_job: Callable[[tuple[Any, ...]], C], jobs: Sequence[tuple[Any, ...]],
                  best: C | None, processes: Any, workers: int | None,
                  admissible: Callable[[C], bool], line: Callable[[C], str] | None = None
                  ) -> C | None:
    """
    Score one level of a grid search; return the admissible candidate of lowest IAE.

    ``best`` (the best of the levels before, or None) stays unless a candidate of this level
    has a lower IAE; its IAE is every job's ``bound`` (the last element appended to each
    job), so that runs that cannot win stop early (:func:`scored_run`). The jobs are scored
    by ``evaluate_job`` in ``processes`` (:func:`pool.executor`); ``line(candidate)`` is
    printed for each when given (``--verbose``).
    """
    bound = math.inf if best is None else best.iae
    for cand in pool.map_jobs(evaluate_job, [(*job, bound) for job in jobs], workers,
                              pool=processes):
        if line is not None:
            print(line(cand))
        if admissible(cand) and (best is None or cand.iae < best.iae):
            best = cand
    return best


def antiwindup_gain(kp: float, ki: float, rate: float = 10000.0) -> float:
    """Return the back-calculation gain ``Ki / Kp`` (1/s), capped at ``rate / 2``."""
    return min(0.5 * rate, ki / kp) if kp > 0.0 else 0.5 * rate


def _evaluate_job(job: tuple[float, float, float, float, int, tuple[str, ...], float]
                  ) -> Candidate:
    return evaluate(*job)  # module level: a pool's worker runs it


def _line(level: int, cand: Candidate) -> str:
    return (f'  level {level}: Kp={cand.proportional_gain:9.4g} Ki={cand.integral_gain:9.4g} '
            f'GM={cand.gain_margin:6.2f} PM={cand.phase_margin_deg:6.1f} IAE={cand.iae:9.4g} '
            f'OS={cand.overshoot_pct:6.2f}%')


def tune(horizon: float = 0.3, points: int = 9, refinements: int = 2,
         verbose: bool = False, rate: float = 10000.0, delay: int = 0,
         files: Sequence[str] = (), workers: int | None = 1) -> Candidate:
    """
    Run the grid search at ``rate`` (Hz) and ``delay`` (periods); return the best gains.

    ``files``: the stage's params files, as :func:`evaluate` (none: the representative one).
    ``workers``: processes that score a level's grid side by side (None: one per CPU; 1: in
    this process); the result does not depend on it.
    """
    kp_range = (1e-2, 1e1)
    ki_range = (1e2, 1e5)
    best: Candidate | None = None
    with pool.executor(workers) as processes:
        for level in range(refinements + 1):
            jobs = [(float(kp), float(ki), horizon, rate, delay, tuple(files))
                    for kp in np.geomspace(*kp_range, points)
                    for ki in np.geomspace(*ki_range, points)]
            best = best_of_level(_evaluate_job, jobs, best, processes, workers,
                                 lambda cand: cand.admissible,
                                 functools.partial(_line, level) if verbose else None)
            if best is None:
                raise RuntimeError('no admissible PI gains in the search range')
            # Next level: a grid of one coarse step either side of the best point.
            kp_step = (kp_range[1] / kp_range[0]) ** (1.0 / (points - 1))
            ki_step = (ki_range[1] / ki_range[0]) ** (1.0 / (points - 1))
            kp_range = (best.proportional_gain / kp_step, best.proportional_gain * kp_step)
            ki_range = (best.integral_gain / ki_step, best.integral_gain * ki_step)
    assert best is not None
    return best


def params_yaml(best: Candidate) -> str:
    """Return the ROS params file text holding the tuned gains."""
    kb = antiwindup_gain(best.proportional_gain, best.integral_gain)
    return (
        '# Written by `tune_pi` (piezo_sim/studies/tuning.py): PI baseline gains from a grid\n'
        '# search on the nominal scenario minimising IAE with overshoot <= 5 %, gain margin\n'
        '# >= 6 dB and phase margin >= 45 deg. Do not edit by hand; re-run `tune_pi` instead.\n'
        f'# gain margin {best.gain_margin:.2f}, phase margin {best.phase_margin_deg:.1f} deg, '
        f'IAE {best.iae:.4g} N s, overshoot {best.overshoot_pct:.2f} %\n'
        'force_controller:\n'
        '  ros__parameters:\n'
        '    pi:\n'
        f'      proportional_gain: {best.proportional_gain!r}\n'
        f'      integral_gain: {best.integral_gain!r}\n'
        f'      antiwindup_gain: {kb!r}\n')


def run_tuner(argv: list[str] | None, description: str, file_name: str,
              tune_gains: Callable[..., Any], to_yaml: Callable[[Any], str],
              gains: Callable[[Any], str]) -> int:
    """
    Run a tuner's command line: search, write the params file, print the result.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (``--out``, ``--horizon`` in s, ``--verbose``).
    description : str
        Help text.
    file_name : str
        Default params file under ``config/`` of the source checkout.
    tune_gains : callable
        ``tune_gains(horizon, verbose=..., workers=...)`` returning the best candidate.
    to_yaml : callable
        The params file text of a candidate.
    gains : callable
        The printed gains of a candidate (the margins, IAE and overshoot follow).

    """
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument('--out', default=None, help='params file to write '
                        f'(default: config/{file_name} of the source checkout)')
    parser.add_argument('--horizon', type=float, default=0.3, help='simulated time per '
                        'candidate (s)')
    parser.add_argument('--verbose', action='store_true', help='print every candidate')
    args = parser.parse_args(argv)
    best = tune_gains(args.horizon, verbose=args.verbose, workers=None)  # every CPU
    out = args.out or str(config_path(file_name))
    with open(out, 'w', encoding='utf-8') as stream:
        stream.write(to_yaml(best))
    print(f'{gains(best)}, GM = {best.gain_margin:.2f}, PM = {best.phase_margin_deg:.1f} deg, '
          f'IAE = {best.iae:.4g} N s, overshoot = {best.overshoot_pct:.2f} % -> {out}')
    return 0


def main(argv: list[str] | None = None) -> int:
    """Tune the PI baseline and write ``config/pi_tuned.yaml`` (or ``--out``)."""
    return run_tuner(argv, __doc__.split('\n\n')[0], 'pi_tuned.yaml', tune, params_yaml,
                     lambda best: f'Kp = {best.proportional_gain:.6g}, '
                                  f'Ki = {best.integral_gain:.6g} 1/s')


if __name__ == '__main__':
    raise SystemExit(main())
