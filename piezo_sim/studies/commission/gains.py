"""
Tune every law for a rate and transport delay on an identified model; the params file.

The tuners are the project's own, run on the identified stage's twin
(:meth:`piezo_sim.studies.commission.model.IdentifiedModel.write_twin`) instead of the
representative stage:

* PI: :func:`piezo_sim.studies.tuning.tune` at the rate and delay (its margins: gain margin
  >= 6 dB, phase margin >= 45 deg on the identified in-contact plant, overshoot <= 5 %);
  PI is the model check's fallback, so no admissible pair stops commissioning;
* the discrete form (the real-time default): the policy of
  :func:`piezo_sim.studies.realtime_config.policy_values` at the rate and delay, with the
  PI pair above;
* ADRC: :func:`piezo_sim.studies.tuning_adrc.tune` at the rate and delay;
* ``proposed_2dof``: :func:`piezo_sim.studies.tune_2dof.tune` on the twin in the real-time
  settings above, objects around the identified k_e, its 20 Hz limit the discrete form's.

A law whose search finds no admissible gains (ADRC, ``proposed_2dof``) is reported and
excluded: the file keeps the policy's (or the base files') gains for it and says so.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import os
from typing import Any

from piezo_force_control import params
from piezo_sim.studies import realtime_config, tune_2dof, tuning, tuning_adrc
from piezo_sim.studies.commission.model import (CommissionError, IdentifiedModel,
                                                write_sections)
from piezo_sim.studies.rate_sweep import mode_overrides, pi_gains

DEFAULT_MODE = realtime_config.MODE
"""The real-time default law, which must pass validation for a file to be written."""

FALLBACK_MODE = 'pi'
"""The model check's fallback law, which must pass too."""

MODES = (DEFAULT_MODE, FALLBACK_MODE, 'adrc', 'proposed_2dof')
"""The laws commissioning tunes and validates."""


@dataclass
class TunedGains:
    """The tuned gains of every law at one rate and delay, and why a law is excluded."""

    rate: float
    delay: int
    pi: tuning.Candidate
    adrc: tuning_adrc.AdrcCandidate | None
    two_dof: tune_2dof.Candidate | None
    two_dof_limit: float
    excluded: dict[str, str] = field(default_factory=dict)
    """``{mode: reason}`` of the laws not commissioned."""

    def lines(self) -> list[str]:
        """Return one line per law: its gains and the figures of its search."""
        pi = self.pi
        out = [f'pi: Kp = {pi.proportional_gain:.6g}, Ki = {pi.integral_gain:.6g} 1/s, GM = '
               f'{pi.gain_margin:.2f}, PM = {pi.phase_margin_deg:.1f} deg, IAE = '
               f'{pi.iae:.4g} N s, overshoot {pi.overshoot_pct:.2f} %',
               f'{DEFAULT_MODE}: the real-time policy at {self.rate:g} Hz, {self.delay} '
               'period(s) of delay']
        if self.adrc is not None:
            a = self.adrc
            out.append(f'adrc: omega_c = {a.controller_bandwidth:.6g} rad/s, omega_o = '
                       f'{a.observer_bandwidth:.6g} rad/s, b0 = {a.input_gain:.6g} 1/s^2, GM = '
                       f'{a.gain_margin:.2f}, PM = {a.phase_margin_deg:.1f} deg')
        if self.two_dof is not None:
            t = self.two_dof
            out.append(f'proposed_2dof: bandwidth {t.bandwidth:.6g} Hz, prefilter '
                       f'{t.prefilter_bandwidth:.6g} Hz, 20 Hz RMS {t.rms_20hz_N * 1e3:.4g} mN '
                       f'(limit {self.two_dof_limit * 1e3:.4g} mN)')
        out += [f'{mode}: EXCLUDED ({why})' for mode, why in self.excluded.items()]
        return out


def tune_all(twin: str | os.PathLike, rate: float, delay: int,
             say: Callable[[str], None] = print) -> TunedGains:
    """Tune every law of :data:`MODES` on the twin file ``twin``; see the module docstring."""
    files = [str(twin)]
    say('      pi (tune_pi\'s search) ...')
    try:
        pi = tuning.tune(rate=rate, delay=delay, files=files, workers=None)
    except RuntimeError as error:
        raise CommissionError(f'PI, the fallback law: {error} on the identified model')
    excluded: dict[str, str] = {}
    say('      adrc (tune_adrc\'s search) ...')
    try:
        adrc: tuning_adrc.AdrcCandidate | None = tuning_adrc.tune(
            rate=rate, delay=delay, files=files, workers=None)
    except RuntimeError as error:
        adrc = None
        excluded['adrc'] = str(error)
    say('      proposed_2dof (tune_2dof\'s search) ...')
    stage = tune_2dof.Stage(files, mode_overrides(
        DEFAULT_MODE, rate, delay, pi_gains(pi.proportional_gain, pi.integral_gain, rate)))
    two_dof: tune_2dof.Candidate | None
    try:
        two_dof, limit = tune_2dof.tune(stage=stage, reference=DEFAULT_MODE, workers=None)
    except RuntimeError as error:
        two_dof, limit = None, float('nan')
        excluded['proposed_2dof'] = str(error)
    return TunedGains(rate, delay, pi, adrc, two_dof, limit, excluded)


def file_sections(model: IdentifiedModel, gains: TunedGains) -> dict[str, dict[str, Any]]:
    """
    Return the commissioned params file's sections.

    The real-time policy at the rate and delay (``/**``: rate, no lockstep, delay; the
    observer; the controller: default mode, its gains, the model check, PI), the identified
    model (controller and observer) and hysteresis (the controller's; ``plant_sim``'s
    ground-truth copy, as ``identify`` writes), the tuned ADRC and ``proposed_2dof`` gains.
    """
    pi = gains.pi
    sections = realtime_config.policy_values(pi.proportional_gain, pi.integral_gain,
                                             gains.rate, gains.delay)
    controller = sections[params.NODE_CONTROLLER]
    controller.update(model.controller_values())
    if gains.adrc is not None:
        controller.update({'adrc.controller_bandwidth': gains.adrc.controller_bandwidth,
                           'adrc.observer_bandwidth': gains.adrc.observer_bandwidth,
                           'adrc.input_gain': gains.adrc.input_gain})
    if gains.two_dof is not None:
        controller.update({'proposed_2dof.bandwidth': gains.two_dof.bandwidth,
                           'proposed_2dof.prefilter_bandwidth':
                               gains.two_dof.prefilter_bandwidth})
    sections[params.NODE_OBSERVER].update(model.model_values())
    twin = model.twin_sections()[params.NODE_PLANT]
    sections[params.NODE_PLANT] = {name: value for name, value in twin.items()
                                   if name.startswith('reference_hysteresis.')}
    return sections


def write_file(path: str | os.PathLike, model: IdentifiedModel, gains: TunedGains,
               summary: str, validation: list[str]) -> None:
    """Write the commissioned params file with its provenance as comments."""
    comment = '\n'.join([
        'Written by `commission` (piezo_sim/studies/commission/): the identified stage, every '
        'law tuned', f'for {gains.rate:g} Hz and {gains.delay} period(s) of transport delay, '
        'and the real-time settings;', 'load it with `bringup --params FILE --realtime` (or '
        '--stage ...) or the launch file\'s params.', '', 'Identification:', summary, '',
        'Tuning:', *gains.lines(), '', 'Validation on the stage:', *validation])
    try:
        write_sections(path, file_sections(model, gains), comment)
    except ValueError as error:  # a node's table refuses a value: say which, write nothing
        raise CommissionError(f'the params file for {gains.rate:g} Hz and {gains.delay} '
                              f'period(s) of delay is refused: {error}')
