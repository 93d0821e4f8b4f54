"""
Identify a stage from recordings and write the params file the nodes load.

Procedure (each step in :mod:`piezo_force_control.stage_id.fit`):

1. a free-space recording (no force above ``contact_force``): the generalized PI model on its
   quasi-static samples (operator count by the stated criterion of ``fit_hysteresis``), then
   w_n and zeta by output-error LS on its dynamic samples with the drive ``H(v)``;
2. k from a contact recording (``H(v) - x = F_e / k``) or given (a data sheet), and from it
   ``m = k / w_n^2``, ``c = 2 zeta sqrt(k m)``;
3. the contact recording also gives k_e, c_e and the suggested M_c, C_c.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
import os
from typing import Any

import numpy as np
from piezo_force_control import params
from piezo_force_control.hysteresis import PARAM_PREFIX, write_params_file
from piezo_force_control.stage_id.fit import (
    ContactFit, DynamicsFit, fit_contact, fit_dynamics, fit_hysteresis, HysteresisFit,
    IdentificationError, quasi_static, suggest_impedance)
from piezo_force_control.stage_id.recording import RECORD_HINT, Recording

REFERENCE_PREFIX = 'reference_hysteresis'
"""plant_sim's prefix of the controller's hysteresis (its ground-truth disturbance only)."""


@dataclass(frozen=True)
class StageIdentification:
    """Everything identified, with uncertainties (standard deviations) and fit residues."""

    free: Recording
    contact: Recording | None
    hysteresis: HysteresisFit
    dynamics: DynamicsFit
    quasi: np.ndarray
    mass: float
    damping: float
    stiffness: float
    std: tuple[float, float, float]
    contact_fit: ContactFit | None
    impedance: tuple[float, float] | None
    settling_time: float

    def summary(self) -> str:
        """Return the text printed after a fit, in SI units."""
        h, d = self.hysteresis, self.dynamics
        lines = [
            f'free space: {self.free.name} ({self.free.time.size} samples)',
            f'hysteresis: {h.model.n_operators} operators (RMS residue per count: '
            + ', '.join(f'{n}: {r * 1e9:.1f} nm' for n, r in h.tried.items())
            + f'), RMS {h.report.rms_error_m * 1e9:.1f} nm = '
            f'{h.report.rms_error_pct_of_stroke:.3f} % of the '
            f'{h.report.stroke_m * 1e6:.1f} um stroke',
            f'dynamics: w_n = {d.natural_frequency:.6g} +- {d.std[0]:.2g} rad/s '
            f'({d.natural_frequency / (2 * math.pi):.5g} Hz), zeta = {d.damping_ratio:.5g} '
            f'+- {d.std[1]:.2g}, gain {d.gain:.5g}; RMS residue {d.rms_residue * 1e9:.2f} nm',
            f'model.mass = {self.mass:.6g} +- {self.std[0]:.2g} kg',
            f'model.damping = {self.damping:.6g} +- {self.std[1]:.2g} N s/m',
            f'model.stiffness = {self.stiffness:.6g} +- {self.std[2]:.2g} N/m'
            + ('' if self.contact_fit else ' (given, not identified)'),
        ]
        c, crec = self.contact_fit, self.contact
        if c is not None and crec is not None:  # a contact fit has its recording
            lines += [f'contact: {crec.name}: k_e = {c.environment_stiffness:.5g} +- '
                      f'{c.environment_std[0]:.2g} N/m, c_e = {c.environment_damping:.4g} +- '
                      f'{c.environment_std[1]:.2g} N s/m, x_c = {c.contact_position * 1e6:.4g} '
                      f'um; force residue RMS {c.rms_force_residue * 1e3:.3g} mN']
        if self.impedance is not None:
            lines += [f'suggested for a {self.settling_time * 1e3:g} ms settling without '
                      f'overshoot (eq. 20 closed loop, zeta = 1): desired_mass = '
                      f'{self.impedance[0]:.4g} kg, desired_damping = {self.impedance[1]:.4g} '
                      'N s/m']
        return '\n'.join(lines)


def identify_stage(recordings: Sequence[Recording], stiffness: float | None = None,
                   contact_force: float = 1e-3, settling_time: float = 0.015,
                   quasi_static_rate: float = 500.0, decimate: int = 20) -> StageIdentification:
    """
    Identify the stage from recordings; see the module docstring.

    Parameters
    ----------
    recordings : sequence of Recording
        Sorted into free space and contact (more than 0.5 % of the samples above
        ``contact_force`` and six force-noise deviations); the first of each is used.
    stiffness : float, optional
        k (N/m) from a data sheet; needed when no contact recording is given.
    contact_force : float
        Force (N) above which a sample is in contact.
    settling_time : float
        Desired force settling time (s) for the M_c, C_c suggestion.
    quasi_static_rate : float
        Largest voltage rate (V/s) of a quasi-static sample.
    decimate : int
        Hysteresis fit on every ``decimate``-th quasi-static sample (rate independent).

    Raises
    ------
    IdentificationError
        No free-space recording, k neither identifiable nor given, or a fit refused.

    """
    free = [r for r in recordings if not r.touches(contact_force)]
    contact = [r for r in recordings if r.touches(contact_force)]
    if not free:
        raise IdentificationError(
            'every recording shows contact (force > ' f'{contact_force:g} N): the hysteresis '
            'and the dynamics need free space; move the object away and ' + RECORD_HINT)
    if not contact and stiffness is None:
        raise IdentificationError(
            'k is not identifiable from free space alone (m, c and k scale together): give '
            'a contact recording (`bringup --excite --contact --bag PATH`) or --stiffness '
            'from the data sheet')
    rec = free[0]
    quasi = quasi_static(rec, quasi_static_rate)
    if quasi.sum() < 20 * decimate:
        raise IdentificationError(f'{rec.name}: {int(quasi.sum())} quasi-static samples, at '
                                  f'least {20 * decimate} needed: record a slow decaying sine '
                                  '(excite.sine_duration)')
    hyst = fit_hysteresis(rec.voltage[quasi][::decimate], rec.position[quasi][::decimate])
    drive = hyst.model(rec.voltage)
    dyn = fit_dynamics(rec, drive, ~quasi)
    wn, zeta = dyn.natural_frequency, dyn.damping_ratio
    contact_fit = impedance = None
    if contact:
        crec = contact[0]
        contact_fit = fit_contact(crec, hyst.model(crec.voltage), contact_force,
                                  quasi_static(crec, quasi_static_rate))
        stiffness, k_rel = contact_fit.stiffness, contact_fit.stiffness_std / contact_fit.stiffness
        impedance = suggest_impedance(contact_fit.environment_stiffness,
                                      max(contact_fit.environment_damping, 0.0), settling_time)
    else:
        assert stiffness is not None  # no contact recording: given (checked above)
        k_rel = 0.0
    # m = k / w_n^2, c = 2 zeta sqrt(k m) = 2 zeta k / w_n (first-order error propagation).
    mass = stiffness / wn ** 2
    damping = 2.0 * zeta * stiffness / wn
    w_rel, z_rel = dyn.std[0] / wn, dyn.std[1] / zeta
    std = (mass * math.hypot(k_rel, 2 * w_rel), damping * math.sqrt(k_rel ** 2 + w_rel ** 2
                                                                    + z_rel ** 2),
           stiffness * k_rel)
    return StageIdentification(rec, contact[0] if contact else None, hyst, dyn, quasi, mass,
                               damping, float(stiffness), std, contact_fit, impedance,
                               settling_time)


def write(result: StageIdentification, path: str | os.PathLike) -> None:
    """
    Write the params file: m, c, k and the hysteresis under the nodes that read them.

    ``force_controller``: ``model.*`` and ``hysteresis.*``; ``disturbance_observer``:
    ``model.*``; ``plant_sim``: ``reference_hysteresis.*`` (only its ground-truth
    disturbance; a plant's own ``model.*`` and ``hysteresis.*`` are the true stage).
    Every value is validated by the node's table before anything is written.
    """
    model = {'model.mass': result.mass, 'model.damping': result.damping,
             'model.stiffness': result.stiffness}
    sections: dict[str, Mapping[str, Any]] = {
        params.NODE_CONTROLLER: {**model, PARAM_PREFIX: result.hysteresis.model},
        params.NODE_OBSERVER: dict(model),
        params.NODE_PLANT: {REFERENCE_PREFIX: result.hysteresis.model}}
    for node in (params.NODE_CONTROLLER, params.NODE_OBSERVER):
        try:
            params.load_params(node, (), model)
        except ValueError as error:
            raise IdentificationError(f'identified values rejected by {node}: {error}')
    comment = ('Written by `identify` (piezo_force_control/stage_id) from recordings;\n'
               + result.summary())
    write_params_file(path, sections, comment)
