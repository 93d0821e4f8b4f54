"""
Reproducible tuning of the LADRC baseline (``tune_adrc`` console script).

The same criteria as ``tune_pi`` (:mod:`piezo_sim.studies.tuning`), so that neither baseline is
tuned more carefully than the other:

1. Linear margins: the ADRC's feedback part is a linear discrete controller ``T = -C(z) F_e``
   (the current discrete ESO and the PD law on its estimate, :func:`feedback_response`); the
   loop ``C(e^{j w h}) G(j w) e^{-j w h / 2}`` on the nominal in-contact plant must have a gain
   margin of at least 6 dB and a phase margin of at least 45 deg.
2. Among gains that pass, simulate the nominal scenario for ``horizon`` seconds and keep the
   gains with the least IAE whose overshoot is at most 5 %.
3. A coarse logarithmic grid over (omega_c, b0), for each bandwidth ratio
   ``omega_o / omega_c`` in :data:`RATIOS`, is refined twice around the best point (at the
   best ratio).

The result is written as a ROS params file, ``config/adrc_tuned.yaml``, that every run loads
(:data:`piezo_sim.offline.runner.BASE_FILES`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import functools
import math
from typing import Any

import numpy as np
from piezo_force_control import params
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_force_control.laws.adrc import observer_gains
from piezo_sim.offline.runner import (delay_overrides, ideal_sensors, load_system_params,
                                      merge_overrides, rate_overrides, System)
from piezo_sim.studies import pool
from piezo_sim.studies.tuning import (best_of_level, contact_plant_response, margin_frequencies,
                                      MIN_GAIN_MARGIN, MIN_PHASE_MARGIN_DEG, run_tuner,
                                      scored_run, stability_margins, WithinLimits)

RATIOS = (3.0, 5.0, 10.0)
"""Bandwidth ratios omega_o / omega_c searched (the observer several times faster)."""

BANDWIDTH_RANGE = (100.0, 1.0e4)
"""Initial search range of omega_c (rad/s); capped below the control rate."""

GAIN_RANGE = (1.0e4, 1.0e7)
"""Initial search range of b0 (1/s^2); k_e / (m + m_e) is 1e5 for the nominal stage."""


@dataclass(frozen=True)
class AdrcCandidate(WithinLimits):
    """One evaluated gain set."""

    controller_bandwidth: float
    observer_bandwidth: float
    input_gain: float
    gain_margin: float
    phase_margin_deg: float
    iae: float
    overshoot_pct: float


def feedback_response(wc: float, wo: float, b0: float, period: float,
                      w: np.ndarray) -> np.ndarray:
    """
    Return ``C(e^{j w h})`` with ``T = -C F_e`` the ADRC's feedback part (setpoint 0).

    With ``T_k = -K z_k``, ``K = [wc^2, 2 wc, 1] / b0`` and the current ESO
    ``z_k = (I - L c) (Phi z_{k-1} + Gamma b0 T_{k-1}) + L y_k`` (see :mod:`.adrc`),
    ``z_k = A z_{k-1} + L y_k`` with ``A = (I - L c)(Phi - Gamma b0 K)``, so
    ``C(z) = K (I - A z^-1)^-1 L``.
    """
    h = period
    phi = np.array([[1.0, h, 0.5 * h * h], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
    gamma = np.array([[0.5 * h * h], [h], [0.0]])
    gains = np.array([[wc * wc, 2.0 * wc, 1.0]]) / b0
    correction = np.array(observer_gains(wo, h)).reshape(3, 1)
    a = (np.eye(3) - correction @ np.array([[1.0, 0.0, 0.0]])) @ (phi - gamma * b0 @ gains)
    zinv = np.exp(-1j * w * h)
    # Solve (I - A z^-1) x = L for every frequency at once.
    system = np.eye(3)[None, :, :] - a[None, :, :] * zinv[:, None, None]
    x = np.linalg.solve(system, np.broadcast_to(correction, (w.size, 3, 1)))
    return (gains @ x)[:, 0, 0]


def adrc_margins(wc: float, wo: float, b0: float,
                 plant_values: Mapping[str, Any]) -> tuple[float, float]:
    """Return (gain margin, phase margin in deg) of the ADRC loop on the in-contact plant."""
    w = margin_frequencies(plant_values)
    loop = feedback_response(wc, wo, b0, 1.0 / plant_values['control_rate'], w)
    return stability_margins(loop * contact_plant_response(plant_values, w))


def gains_overrides(wc: float, wo: float, b0: float) -> dict[str, dict[str, float]]:
    """Return the ``force_controller`` overrides of one gain set."""
    return {params.NODE_CONTROLLER: {'adrc.controller_bandwidth': wc,
                                     'adrc.observer_bandwidth': wo, 'adrc.input_gain': b0}}


def evaluate(wc: float, wo: float, b0: float, horizon: float, rate: float = 10000.0,
             delay: int = 0, files: Sequence[str] = (), bound: float = math.inf
             ) -> AdrcCandidate:
    """
    Score one gain set on the nominal scenario at ``rate`` (Hz) and ``delay`` (periods).

    On the paper's ideal sensors, like ``tune_pi``: the gains do not depend on one noise
    realisation (the ADRC law uses only the force anyway). ``files``: another stage's params
    files (plant and controller values), as :func:`piezo_sim.studies.tuning.evaluate`. IAE
    and overshoot are inf when the ranges or the margins reject the gains or the run's IAE
    passed ``bound`` (N s; :func:`piezo_sim.studies.tuning.scored_run`).
    """
    rejected = AdrcCandidate(wc, wo, b0, 0.0, 0.0, math.inf, math.inf)
    try:
        values = load_system_params(
            'nominal', 'adrc', files=[ideal_sensors(), *files],
            overrides=merge_overrides(rate_overrides(rate), delay_overrides(delay),
                                      gains_overrides(wc, wo, b0)))
    except ValueError:  # outside the parameter ranges or cross-checks
        return rejected
    gm, pm = adrc_margins(wc, wo, b0, values[params.NODE_PLANT])
    if gm < MIN_GAIN_MARGIN or pm < MIN_PHASE_MARGIN_DEG:
        return AdrcCandidate(wc, wo, b0, gm, pm, math.inf, math.inf)
    scored = scored_run(System.from_params(values), horizon, bound)
    if scored is None:
        return AdrcCandidate(wc, wo, b0, gm, pm, math.inf, math.inf)
    trace, iae = scored
    return AdrcCandidate(wc, wo, b0, gm, pm, iae,
                         compute_metrics(trace, window=(0.0, horizon)).overshoot_pct)


def _evaluate_job(job: tuple[float, float, float, float, float, int, tuple[str, ...], float]
                  ) -> AdrcCandidate:
    return evaluate(*job)  # module level: a pool's worker runs it


def _line(level: int, cand: AdrcCandidate) -> str:
    return (f'  level {level}: wc={cand.controller_bandwidth:9.4g} '
            f'wo={cand.observer_bandwidth:9.4g} b0={cand.input_gain:9.4g} '
            f'GM={cand.gain_margin:6.2f} PM={cand.phase_margin_deg:6.1f} '
            f'IAE={cand.iae:9.4g} OS={cand.overshoot_pct:6.2f}%')


def tune(horizon: float = 0.3, points: int = 7, refinements: int = 2, verbose: bool = False,
         rate: float = 10000.0, delay: int = 0, files: Sequence[str] = (),
         workers: int | None = 1) -> AdrcCandidate:
    """
    Run the grid search at ``rate`` (Hz) and ``delay`` (periods); return the best gains.

    ``files``: the stage's params files, as :func:`evaluate` (none: the representative one).
    ``workers``: processes that score a level's grid side by side (None: one per CPU; 1: in
    this process); the result does not depend on it.
    """
    wc_range = (BANDWIDTH_RANGE[0], min(BANDWIDTH_RANGE[1], 0.9 * rate))
    b0_range = GAIN_RANGE
    ratios: tuple[float, ...] = RATIOS
    best: AdrcCandidate | None = None
    with pool.executor(workers) as processes:
        for level in range(refinements + 1):
            jobs = [(float(wc), float(wc * ratio), float(b0), horizon, rate, delay, tuple(files))
                    for ratio in ratios
                    for wc in np.geomspace(*wc_range, points)
                    for b0 in np.geomspace(*b0_range, points)]
            best = best_of_level(_evaluate_job, jobs, best, processes, workers,
                                 lambda cand: cand.admissible,
                                 functools.partial(_line, level) if verbose else None)
            if best is None:
                raise RuntimeError('no admissible ADRC gains in the search range')
            # Next level: one coarse step either side of the best point, at the best ratio.
            wc_step = (wc_range[1] / wc_range[0]) ** (1.0 / (points - 1))
            b0_step = (b0_range[1] / b0_range[0]) ** (1.0 / (points - 1))
            wc_range = (best.controller_bandwidth / wc_step,
                        min(best.controller_bandwidth * wc_step, 0.9 * rate))
            b0_range = (best.input_gain / b0_step, best.input_gain * b0_step)
            ratios = (best.observer_bandwidth / best.controller_bandwidth,)
    assert best is not None
    return best


def params_yaml(best: AdrcCandidate) -> str:
    """Return the ROS params file text holding the tuned gains."""
    return (
        '# Written by `tune_adrc` (piezo_sim/studies/tuning_adrc.py): LADRC baseline gains\n'
        '# from a grid search on the nominal scenario minimising IAE with overshoot <= 5 %,\n'
        '# gain margin >= 6 dB and phase margin >= 45 deg (the criteria of tune_pi). Do not\n'
        '# edit by hand; re-run `tune_adrc` instead.\n'
        f'# gain margin {best.gain_margin:.2f}, phase margin {best.phase_margin_deg:.1f} deg, '
        f'IAE {best.iae:.4g} N s, overshoot {best.overshoot_pct:.2f} %\n'
        'force_controller:\n'
        '  ros__parameters:\n'
        '    adrc:\n'
        f'      controller_bandwidth: {best.controller_bandwidth!r}\n'
        f'      observer_bandwidth: {best.observer_bandwidth!r}\n'
        f'      input_gain: {best.input_gain!r}\n')


def main(argv: list[str] | None = None) -> int:
    """Tune the ADRC baseline and write ``config/adrc_tuned.yaml`` (or ``--out``)."""
    return run_tuner(argv, __doc__.split('\n\n')[0], 'adrc_tuned.yaml', tune, params_yaml,
                     lambda best: f'omega_c = {best.controller_bandwidth:.6g} rad/s, omega_o = '
                                  f'{best.observer_bandwidth:.6g} rad/s, '
                                  f'b0 = {best.input_gain:.6g} 1/s^2')


if __name__ == '__main__':
    raise SystemExit(main())
