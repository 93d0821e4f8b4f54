"""
A stage that differs from the representative one: the ``plant_sim`` parameters that say how.

``plant_sim`` and ``stage_emulator`` simulate the representative stage (the defaults of
:mod:`piezo_sim.plant.params`) unless told otherwise. A :class:`StageVariant` is the one
mapping from "this stage is 30 % heavier, its object twice as stiff" to those parameters:

* ``mass``, ``damping``, ``stiffness``: the true m, c, k are m_0 (1 + value), ... (values
  above -0.9, -1 and -0.9): ``deviation.mass``, ``deviation.damping``,
  ``deviation.stiffness``;
* ``hysteresis``: the true play-operator weights are p_i times the value (> 0):
  ``hysteresis.weights``;
* ``object_stiffness``: k_e = k_e0 times the value (> 0): ``environment.stiffness``;
* ``object_position``: the tip touches the object at x_c = value (m):
  ``environment.contact_position``.

m_0, c_0, k_0, k_e0 and p_i are the representative values (the defaults). ``hysteresis``
scales every weight, so the voltage-to-displacement curve ``H(v) - q`` and with it the
stroke and the loop's width scale by the value (the width stays the same fraction of the
stroke); the offset q and the thresholds stay. A variant is written as a params file
(:meth:`StageVariant.write`) that ``bringup --params`` and ``stage_emulator --params``
take, or given as ``stage_emulator --variant mass=+0.3,object_stiffness=2``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
import math
import os
from typing import Any

from piezo_force_control import params

KEYS = ('mass', 'damping', 'stiffness', 'hysteresis', 'object_stiffness', 'object_position')
"""The keys of a variant, in the order of :class:`StageVariant`'s fields."""

_LOWER = {'mass': -0.9, 'damping': -1.0, 'stiffness': -0.9, 'hysteresis': 0.0,
          'object_stiffness': 0.0}
"""Each relative key's exclusive lower bound (``object_position`` is any finite length)."""


class VariantError(ValueError):
    """A variant with an unknown key or a value out of its range: the reason."""


@dataclass(frozen=True)
class StageVariant:
    """
    How a stage differs from the representative one; see the module docstring.

    Parameters
    ----------
    mass, damping, stiffness : float
        Fractional deviation of the true m, c, k from the representative values.
    hysteresis : float
        Factor on the true play-operator weights (1: the representative hysteresis).
    object_stiffness : float
        Factor on the representative object stiffness k_e.
    object_position : float or None
        Contact position x_c (m) of the object; None: the representative one.

    """

    mass: float = 0.0
    damping: float = 0.0
    stiffness: float = 0.0
    hysteresis: float = 1.0
    object_stiffness: float = 1.0
    object_position: float | None = None

    def __post_init__(self) -> None:
        for name in KEYS:
            value = getattr(self, name)
            if name == 'object_position' and value is None:
                continue
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value)):
                raise VariantError(f'{name} = {value!r} must be a finite number')
            if name in _LOWER and value <= _LOWER[name]:
                raise VariantError(f'{name} = {value!r} must be > {_LOWER[name]:g}')

    @classmethod
    def parse(cls, text: str) -> StageVariant:
        """
        Return the variant of ``key=value,key=value`` (keys of :data:`KEYS`; empty: none).

        Raises
        ------
        VariantError
            An item without ``=``, an unknown or repeated key, a value that is no number or
            is out of its range.

        """
        values: dict[str, float] = {}
        for item in (part.strip() for part in text.split(',')):
            if not item:
                continue
            key, sep, raw = item.partition('=')
            key = key.strip()
            if not sep:
                raise VariantError(f'{item!r}: expected KEY=VALUE with KEY one of '
                                   + ', '.join(KEYS))
            if key not in KEYS:
                raise VariantError(f'{key!r} is no variant key; the keys: ' + ', '.join(KEYS))
            if key in values:
                raise VariantError(f'{key!r} is given twice')
            try:
                values[key] = float(raw)
            except ValueError:
                raise VariantError(f'{key} = {raw.strip()!r} is no number') from None
        return cls(**values)

    def spec(self) -> str:
        """Return the ``key=value`` text of the keys that differ from the representative."""
        default = StageVariant()
        return ','.join(f'{f.name}={getattr(self, f.name)!r}' for f in fields(self)
                        if getattr(self, f.name) != getattr(default, f.name))

    def plant_overrides(self) -> dict[str, Any]:
        """Return the ``plant_sim`` parameters of this stage (only those that differ)."""
        base: dict[str, Any] = dict(params.defaults(params.NODE_PLANT))
        out: dict[str, Any] = {}
        for name in ('mass', 'damping', 'stiffness'):
            if getattr(self, name) != 0.0:
                out[f'deviation.{name}'] = float(getattr(self, name))
        if self.hysteresis != 1.0:
            out['hysteresis.weights'] = [w * self.hysteresis for w in base['hysteresis.weights']]
        if self.object_stiffness != 1.0:
            out['environment.stiffness'] = base['environment.stiffness'] * self.object_stiffness
        if self.object_position is not None:
            out['environment.contact_position'] = float(self.object_position)
        params.load_params(params.NODE_PLANT, (), out)  # the plant's own table accepts them
        return out

    def true_values(self) -> dict[str, float]:
        """Return the true m (kg), c (N s/m), k (N/m) and k_e (N/m) of this stage."""
        base = params.defaults(params.NODE_PLANT)
        values = {**base, **self.plant_overrides()}
        return {'mass': values['model.mass'] * (1.0 + values['deviation.mass']),
                'damping': values['model.damping'] * (1.0 + values['deviation.damping']),
                'stiffness': values['model.stiffness'] * (1.0 + values['deviation.stiffness']),
                'environment_stiffness': values['environment.stiffness']}

    def write(self, path: str | os.PathLike) -> None:
        """Write the ``plant_sim`` params file of this stage (``bringup``/``stage_emulator``)."""
        import yaml
        tree: dict[str, Any] = {}
        for name, value in self.plant_overrides().items():
            *parents, leaf = name.split('.')
            branch = tree
            for part in parents:
                branch = branch.setdefault(part, {})
            branch[leaf] = value
        text = (f'# Stage variant {self.spec() or "(representative)"} '
                '(piezo_sim/emulator/variant.py): the true stage of plant_sim and '
                'stage_emulator.\n'
                + yaml.safe_dump({params.NODE_PLANT: {'ros__parameters': tree}},
                                 default_flow_style=None, sort_keys=False))
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(text)


def merged(values: Mapping[str, Any], variant: StageVariant) -> dict[str, Any]:
    """Return ``plant_sim`` parameters ``values`` with the variant's on top."""
    return {**values, **variant.plant_overrides()}
