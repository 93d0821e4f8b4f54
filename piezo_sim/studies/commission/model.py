"""
The identified model of a stage: what ``identify`` found, whether it is usable, its twin.

:class:`IdentifiedModel` holds m, c, k, the hysteresis and the object (k_e, c_e, x_c) of an
identification (:func:`piezo_force_control.stage_id.stage.identify_stage`).
:func:`usable` stops commissioning with the reason when the identification cannot carry a
tuning (no contact found, k_e not positive, a poor fit). :meth:`IdentifiedModel.twin_sections`
is the simulated stage the tuners run on instead of the representative one: the identified
values as the true stage of ``plant_sim`` and as the model of the controller and observer.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import os
from typing import Any

import numpy as np
from piezo_force_control import params
from piezo_force_control.hysteresis import PARAM_PREFIX, PrandtlIshlinskii, to_params
from piezo_force_control.stage_id.stage import REFERENCE_PREFIX, StageIdentification
import yaml

MAX_HYSTERESIS_RESIDUE_PCT = 2.0
"""Largest RMS residue of the hysteresis fit (% of the stroke) of a usable identification."""

MAX_RELATIVE_STD = 0.05
"""Largest relative standard deviation of m, c, k and k_e of a usable identification."""

MAX_FORCE_RESIDUE = 0.1
"""Largest RMS residue of the contact fit, as a fraction of the largest contact force."""

CONTACT_FORCE_FRACTION = 0.6
"""A repeated contact excitation peaks at about this fraction of ``excite.force_limit``."""


class CommissionError(RuntimeError):
    """A step of commissioning cannot go on: the reason (nothing is written)."""


@dataclass(frozen=True)
class IdentifiedModel:
    """
    A stage's model: actuator, hysteresis, object.

    Parameters
    ----------
    mass, damping, stiffness : float
        m (kg), c (N s/m), k (N/m).
    hysteresis : PrandtlIshlinskii
        The compensated hysteresis H (V -> m), the controller's.
    environment_stiffness, environment_damping, contact_position : float
        k_e (N/m), c_e (N s/m, negative fits are taken as 0), x_c (m) of the object.
    plant_hysteresis : PrandtlIshlinskii or None
        The twin's true hysteresis; None: ``hysteresis`` (an identified stage's best guess).

    """

    mass: float
    damping: float
    stiffness: float
    hysteresis: PrandtlIshlinskii
    environment_stiffness: float
    environment_damping: float
    contact_position: float
    plant_hysteresis: PrandtlIshlinskii | None = None

    @classmethod
    def from_identification(cls, result: StageIdentification) -> IdentifiedModel:
        """Return the model of a usable identification (:func:`usable` first)."""
        fit = result.contact_fit
        if fit is None:
            raise CommissionError('the identification has no contact fit')
        return cls(result.mass, result.damping, result.stiffness, result.hysteresis.model,
                   fit.environment_stiffness, max(fit.environment_damping, 0.0),
                   fit.contact_position)

    def model_values(self) -> dict[str, float]:
        """Return ``model.mass``, ``model.damping``, ``model.stiffness``."""
        return {'model.mass': float(self.mass), 'model.damping': float(self.damping),
                'model.stiffness': float(self.stiffness)}

    def controller_values(self) -> dict[str, Any]:
        """Return the controller's values: the model, its hysteresis, the 2-DOF law's prior."""
        return {**self.model_values(), **to_params(self.hysteresis, PARAM_PREFIX),
                'proposed_2dof.environment_stiffness': float(self.environment_stiffness)}

    def twin_sections(self) -> dict[str, dict[str, Any]]:
        """Return the params of the twin: this model as the true stage and as the model."""
        plant = {**self.model_values(), 'deviation.mass': 0.0, 'deviation.damping': 0.0,
                 'deviation.stiffness': 0.0,
                 'environment.stiffness': float(self.environment_stiffness),
                 'environment.damping': float(self.environment_damping),
                 'environment.contact_position': float(self.contact_position),
                 **to_params(self.plant_hysteresis or self.hysteresis, PARAM_PREFIX),
                 **to_params(self.hysteresis, REFERENCE_PREFIX)}
        return {params.NODE_PLANT: plant, params.NODE_OBSERVER: self.model_values(),
                params.NODE_CONTROLLER: self.controller_values()}

    def write_twin(self, path: str | os.PathLike) -> None:
        """Write the twin's params file (:meth:`twin_sections`), validated by each node."""
        write_sections(path, self.twin_sections(), 'The twin of the identified stage: the '
                       'true stage of the tuning runs and the model of their controller.')


def usable(result: StageIdentification) -> None:
    """
    Return when ``result`` can carry a tuning; else raise :class:`CommissionError`.

    Needed: a contact fit (the contact excitation touched the object), k_e > 0, m, c, k > 0,
    and fits within :data:`MAX_HYSTERESIS_RESIDUE_PCT`, :data:`MAX_RELATIVE_STD` and
    :data:`MAX_FORCE_RESIDUE`.
    """
    fit = result.contact_fit
    if fit is None or result.contact is None:
        raise CommissionError('no contact found: the contact excitation never touched the '
                              'object (is it within the stroke? move it closer)')
    if not fit.environment_stiffness > 0.0:
        raise CommissionError(f'k_e = {fit.environment_stiffness:.4g} N/m: the object fit is '
                              'not a spring (no usable contact)')
    for name, value in (('m', result.mass), ('c', result.damping), ('k', result.stiffness)):
        if not value > 0.0:
            raise CommissionError(f'identified {name} = {value:.4g} is not positive')
    residue = result.hysteresis.report.rms_error_pct_of_stroke
    if residue > MAX_HYSTERESIS_RESIDUE_PCT:
        raise CommissionError(f'the hysteresis fit leaves {residue:.3g} % of the stroke RMS '
                              f'(at most {MAX_HYSTERESIS_RESIDUE_PCT:g} %)')
    stds = {'m': result.std[0] / result.mass, 'c': result.std[1] / result.damping,
            'k': result.std[2] / result.stiffness,
            'k_e': fit.environment_std[0] / fit.environment_stiffness}
    for name, rel in stds.items():
        if not rel <= MAX_RELATIVE_STD:
            raise CommissionError(f'{name} is uncertain: standard deviation {rel:.1%} of its '
                                  f'value (at most {MAX_RELATIVE_STD:.0%})')
    top = float(max(abs(result.contact.force.max()), 1e-12))
    if fit.rms_force_residue > MAX_FORCE_RESIDUE * top:
        raise CommissionError(f'the contact fit leaves {fit.rms_force_residue * 1e3:.3g} mN '
                              f'RMS of {top * 1e3:.3g} mN (at most {MAX_FORCE_RESIDUE:.0%})')


def latched(result: StageIdentification, force_limit: float) -> bool:
    """Return True when the contact excitation reached ``force_limit`` (N) and retracted."""
    return result.contact is not None and float(np.max(result.contact.force)) >= force_limit


def contact_voltage_max(result: StageIdentification, force_limit: float, voltage_min: float,
                        voltage_max: float) -> float:
    """
    Return the top voltage (V) of a contact excitation that stays below ``force_limit`` (N).

    The excitation latches its retract at ``excite.force_limit``; a run that latched holds
    ``voltage_min`` in contact for the rest of it, which biases the blocked-force fit of k.
    Its contact fit (k_e, x_c) is still sound: the top voltage is where the identified
    hysteresis, on its loading curve from ``voltage_min``, reaches x_c plus
    :data:`CONTACT_FORCE_FRACTION` of the limit over k_e (the stage's own compliance only
    lowers that force).
    """
    fit = result.contact_fit
    if fit is None:
        raise CommissionError('no contact fit to size the contact excitation from')
    target = fit.contact_position + CONTACT_FORCE_FRACTION * force_limit / (
        fit.environment_stiffness)
    voltage = np.linspace(voltage_min, voltage_max, 2801)
    reached = np.flatnonzero(result.hysteresis.model(voltage) >= target)
    return float(voltage[reached[0]]) if reached.size else voltage_max


def nested(values: Mapping[str, Any]) -> dict[str, Any]:
    """Return dotted parameter names as a nested mapping (``model.mass`` -> model: mass)."""
    tree: dict[str, Any] = {}
    for name, value in values.items():
        *parents, leaf = name.split('.')
        branch = tree
        for part in parents:
            branch = branch.setdefault(part, {})
        branch[leaf] = list(value) if isinstance(value, tuple) else value
    return tree


def write_sections(path: str | os.PathLike, sections: Mapping[str, Mapping[str, Any]],
                   comment: str = '') -> None:
    """
    Write ``{section: {name: value}}`` as a ROS params file, each node's values validated.

    Raises ``ValueError`` (the parameter and why) before anything is written when a node's
    table refuses a value; ``/**`` values are checked in every node of the file.
    """
    shared = dict(sections.get('/**', {}))
    for node, values in sections.items():
        if node != '/**':
            params.load_params(node, (), {**shared, **values})
    doc = {node: {'ros__parameters': nested(values)} for node, values in sections.items()}
    head = ''.join(f'# {line}'.rstrip() + '\n' for line in comment.splitlines())
    text = head + yaml.safe_dump(doc, default_flow_style=None, sort_keys=False)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(text)
