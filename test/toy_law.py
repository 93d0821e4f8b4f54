"""
A toy control law, the example of docs/laws.md: proportional force control, one module.

``T = Kp (F_d - F_e)``: no model, no state. Its parameter ``toy.gain`` (Kp, -) is declared
here, next to the law, and its cross-check keeps the effort at zero force, ``Kp F_d``, below
``force_limit`` (a toy bound: the test sees it applied). :data:`ENTRY` is what
:func:`piezo_force_control.laws.registry.register` takes.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

from piezo_force_control.laws.registry import LawEntry
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.params.spec import blame, ParameterError, ParamSpec

NAME = 'toy_proportional'
"""The ``mode`` value of the toy law."""

PARAMS = (ParamSpec('toy.gain', 1.5, '', 'Toy law: effort per force error Kp', low=0.0),)
"""The toy law's own rows of the ``force_controller`` table."""


class ProportionalLaw:
    """``T = Kp (F_d - F_e)`` (N), a :class:`~piezo_force_control.laws.base.ForceLaw`."""

    def __init__(self, gain: float) -> None:
        self.gain = math.nan
        self.retune(gain=gain)

    @classmethod
    def from_params(cls, model: ActuatorModel, values: Mapping[str, Any]) -> ProportionalLaw:
        """Build from the validated ``force_controller`` values (model-free)."""
        return cls(values['toy.gain'])

    @property
    def gains(self) -> dict[str, Any]:
        """Return ``gain`` (Kp, -)."""
        return {'gain': self.gain}

    def retune(self, *, gain: float | None = None) -> None:
        """Set Kp (-), finite and >= 0; None keeps it."""
        gain = self.gain if gain is None else gain
        if not (math.isfinite(gain) and gain >= 0.0):
            raise ValueError(f'toy.gain = {gain!r} must be finite and >= 0')
        self.gain = float(gain)

    def set_model(self, model: ActuatorModel) -> None:
        """Model-free: nothing to change."""

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """Stateless: nothing to initialise."""

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """Return ``Kp (F_d - F_e)`` (N)."""
        return self.gain * (setpoint - measurement.force)


def check(values: Mapping[str, Any], changed: frozenset[str]) -> None:
    """Refuse ``toy.gain * force_setpoint >= force_limit`` (N), naming the one just set."""
    effort = values['toy.gain'] * values['force_setpoint']
    if not effort < values['force_limit']:
        name = blame(changed, 'toy.gain', 'force_setpoint', 'force_limit')
        raise ParameterError(name, values[name], f'toy.gain * force_setpoint = {effort:g} N '
                             f'must stay below force_limit = {values["force_limit"]:g} N')


ENTRY = LawEntry(NAME, 'Toy proportional force law (the test of the registry)',
                 ProportionalLaw.from_params, PARAMS, check)
"""The registry entry of the toy law."""
