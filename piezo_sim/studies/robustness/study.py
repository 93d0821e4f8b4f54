"""
A robustness study: which plant parameters vary, how they are sampled, and what a case is.

A study maps parameter names to distributions. Names are ``plant_sim`` parameters
(:mod:`piezo_force_control.params`), e.g. ``deviation.mass`` or ``environment.stiffness``, or
one of :data:`PSEUDO` (an identification error that changes the controller's side). Case ``i``
of a study with seed ``S`` draws every value from ``numpy.random.default_rng([S, i])``, so a
case is the same whatever the order, the scheduler or the worker that runs it, and every
controller runs on the same cases (common random numbers) with the same sensor-noise seed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import functools
import hashlib
import json
import math
from typing import Any

import numpy as np
from piezo_force_control import params
from piezo_force_control.hysteresis import from_params as hysteresis_from_params
import yaml

DISTRIBUTIONS = ('uniform', 'loguniform')
"""Sampling laws of a study parameter: uniform in [low, high] or in [log low, log high]."""

HYSTERESIS_ERROR = 'identification.hysteresis_gain_error'
"""
Pseudo-parameter: the controller's identified hysteresis weights are ``(1 + this)`` times the
shipped identification (and so is the plant's reference for its ground-truth disturbance):
a hysteresis-identification residue that scales the compensated input gain."""

PSEUDO = {HYSTERESIS_ERROR: (-0.5, 0.5)}
"""Pseudo-parameters and the range they accept (fractions)."""

DEFAULT_STUDY: dict[str, Any] = {
    'parameters': {
        'deviation.mass': {'distribution': 'uniform', 'low': -0.2, 'high': 0.2},
        'deviation.damping': {'distribution': 'uniform', 'low': -0.2, 'high': 0.2},
        'deviation.stiffness': {'distribution': 'uniform', 'low': -0.2, 'high': 0.2},
        'environment.stiffness': {'distribution': 'loguniform', 'low': 1000.0, 'high': 20000.0},
        HYSTERESIS_ERROR: {'distribution': 'uniform', 'low': -0.05, 'high': 0.05},
        'sensor.force_noise': {'distribution': 'uniform', 'low': 0.0, 'high': 2e-4},
        'disturbance.frequency': {'distribution': 'loguniform', 'low': 0.5, 'high': 50.0},
    },
    'fixed': {'disturbance.relative_amplitude': 0.05},
}
"""
The default study: m, c, k within +-20 %, k_e over more than a decade (log-uniform), a
hysteresis gain residue of +-5 %, force-sensor noise up to 0.2 mN (0.4 % of F_d) and a 5 %
harmonic input disturbance between 0.5 and 50 Hz."""


class StudyError(ValueError):
    """A study definition was rejected (before any run); the message names the entry."""


@dataclass(frozen=True)
class Dimension:
    """One sampled parameter: name, law and inclusive range."""

    name: str
    distribution: str
    low: float
    high: float

    def sample(self, unit: float) -> float:
        """Map a uniform number in [0, 1) to this dimension's value."""
        if self.distribution == 'loguniform':
            return float(math.exp(math.log(self.low)
                                  + unit * (math.log(self.high) - math.log(self.low))))
        return float(self.low + unit * (self.high - self.low))


def _plant_specs() -> dict[str, params.ParamSpec]:
    return params.specs(params.NODE_PLANT)


def _check_value(name: str, value: Any, where: str) -> float:
    if name in PSEUDO:
        low, high = PSEUDO[name]
        if not (isinstance(value, (int, float)) and low <= value <= high):
            raise StudyError(f'{where} {name} = {value!r} must lie in [{low:g}, {high:g}]')
        return float(value)
    try:
        return _plant_specs()[name].check(value)
    except params.ParameterError as error:
        raise StudyError(f'{where}: {error}') from None


def _check_name(name: str, where: str) -> None:
    table = _plant_specs()
    if name in PSEUDO:
        return
    if name not in table:
        raise StudyError(f'{where}: unknown parameter {name!r}; a study varies plant_sim '
                         f'parameters or {", ".join(PSEUDO)}')
    if table[name].read_only or table[name].kind is not float:
        raise StudyError(f'{where}: {name!r} is not a double parameter a study can vary')


@dataclass(frozen=True)
class Study:
    """
    A validated study definition.

    Parameters
    ----------
    dimensions : tuple[Dimension, ...]
        The sampled parameters.
    fixed : dict[str, float]
        Parameters set to one value in every case.
    seed : int
        Seed of the case generator (>= 0).

    """

    dimensions: tuple[Dimension, ...]
    fixed: dict[str, float] = field(default_factory=dict)
    seed: int = 0

    @classmethod
    def from_mapping(cls, definition: Mapping[str, Any], seed: int = 0) -> Study:
        """Validate a definition ``{parameters: {name: {distribution, low, high}}, fixed}``."""
        if not isinstance(definition, Mapping):
            raise StudyError('a study definition maps "parameters" (and "fixed") to entries')
        unknown = set(definition) - {'parameters', 'fixed'}
        if unknown:
            raise StudyError(f'unknown study key(s) {sorted(unknown)}; use parameters, fixed')
        if not (isinstance(seed, int) and seed >= 0):
            raise StudyError(f'seed = {seed!r} must be an integer >= 0')
        dimensions = []
        for name, entry in (definition.get('parameters') or {}).items():
            where = f'parameters.{name}'
            _check_name(name, where)
            if not isinstance(entry, Mapping) or set(entry) != {'distribution', 'low', 'high'}:
                raise StudyError(f'{where} must have exactly distribution, low and high')
            law = entry['distribution']
            if law not in DISTRIBUTIONS:
                raise StudyError(f'{where}.distribution = {law!r} must be one of '
                                 f'{", ".join(DISTRIBUTIONS)}')
            low = _check_value(name, entry['low'], where + '.low')
            high = _check_value(name, entry['high'], where + '.high')
            if not low < high:
                raise StudyError(f'{where}: low = {low!r} must be below high = {high!r}')
            if law == 'loguniform' and not low > 0.0:
                raise StudyError(f'{where}: loguniform needs low > 0, got {low!r}')
            dimensions.append(Dimension(name, law, low, high))
        fixed = {}
        for name, value in (definition.get('fixed') or {}).items():
            _check_name(name, f'fixed.{name}')
            fixed[name] = _check_value(name, value, f'fixed.{name}')
        overlap = set(fixed) & {d.name for d in dimensions}
        if overlap:
            raise StudyError(f'{sorted(overlap)} both fixed and sampled')
        study = cls(tuple(dimensions), fixed, seed)
        # Both corners must build valid parameter sets (the cross-checks), before any run.
        for corner in (0.0, 1.0 - 1e-12):
            values = {d.name: d.sample(corner) for d in dimensions}
            values.update(fixed)
            try:
                from piezo_sim.offline.runner import load_system_params
                load_system_params('nominal', None, overrides=study.overrides(values, 0))
            except ValueError as error:
                raise StudyError(f'the study corner {values} is not a valid stage: {error}')
        return study

    @classmethod
    def from_file(cls, path: str, seed: int = 0) -> Study:
        """Read a YAML (or JSON) study definition."""
        with open(path, encoding='utf-8') as stream:
            return cls.from_mapping(yaml.safe_load(stream) or {}, seed)

    def definition(self) -> dict[str, Any]:
        """Return the definition as plain data (what :meth:`from_mapping` accepts)."""
        return {'parameters': {d.name: {'distribution': d.distribution, 'low': d.low,
                                        'high': d.high} for d in self.dimensions},
                'fixed': dict(self.fixed)}

    def fingerprint(self, **extra: Any) -> str:
        """Return a short hash of the definition, the seed and ``extra`` (e.g. duration)."""
        text = json.dumps({'study': self.definition(), 'seed': self.seed, **extra},
                          sort_keys=True)
        return hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]

    def case(self, index: int) -> dict[str, float]:
        """Return the parameter values of case ``index`` (common to every controller)."""
        rng = np.random.default_rng([self.seed, index])
        units = rng.random(len(self.dimensions))
        values = {d.name: d.sample(float(u)) for d, u in zip(self.dimensions, units)}
        values.update(self.fixed)
        return values

    def noise_seed(self, index: int) -> int:
        """Return the plant's sensor-noise seed of case ``index``."""
        return int(np.random.default_rng([self.seed, index, 1]).integers(0, 2**31 - 1))

    def overrides(self, values: Mapping[str, float],
                  index: int) -> dict[str, dict[str, Any]]:
        """Return the per-node parameter overrides that realise a case."""
        plant: dict[str, Any] = {'seed': self.noise_seed(index)}
        controller: dict[str, Any] = {}
        for name, value in values.items():
            if name == HYSTERESIS_ERROR:
                controller.update(_scaled_hysteresis(value))
            else:
                plant[name] = value
        if controller:
            plant.update({'reference_' + key: value for key, value in controller.items()})
        return {params.NODE_PLANT: plant, params.NODE_CONTROLLER: controller}


@functools.lru_cache(maxsize=1)
def _shipped_hysteresis() -> dict[str, Any]:
    from piezo_sim.offline.runner import load_system_params
    base = load_system_params('nominal', None)[params.NODE_CONTROLLER]
    hysteresis_from_params(base)  # the shipped identification must be valid
    return base


def _scaled_hysteresis(error: float) -> dict[str, Any]:
    """Return the controller's hysteresis parameters with the weights scaled by 1 + error."""
    base = _shipped_hysteresis()
    return {'hysteresis.weights': [w * (1.0 + error) for w in base['hysteresis.weights']],
            'hysteresis.thresholds': list(base['hysteresis.thresholds']),
            'hysteresis.offset': base['hysteresis.offset'],
            'hysteresis.envelope_rate': base['hysteresis.envelope_rate'],
            'hysteresis.envelope_center': base['hysteresis.envelope_center']}


def _nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    tree: dict[str, Any] = {}
    for name, value in flat.items():
        node = tree
        *parents, leaf = name.split('.')
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tree


def scenario_yaml(study: Study, index: int, note: str = '') -> str:
    """
    Return case ``index`` as a params file in the form of ``config/scenarios/*.yaml``.

    Run it on top of the nominal scenario, e.g.
    ``paper_scenarios --scenario nominal --params FILE``.
    """
    overrides = study.overrides(study.case(index), index)
    body = {node: {'ros__parameters': _nest(values)}
            for node, values in overrides.items() if values}
    header = (f'# Robustness study case {index} (seed {study.seed}, study '
              f'{study.fingerprint()}){": " + note if note else ""}.\n'
              '# Re-run: paper_scenarios --scenario nominal --params <this file>\n')
    return header + yaml.dump(body, Dumper=_NoAliasDumper, sort_keys=True,
                              default_flow_style=None, width=95)


class _NoAliasDumper(yaml.SafeDumper):
    """A safe dumper that writes repeated lists out (no YAML anchors in scenario files)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True
