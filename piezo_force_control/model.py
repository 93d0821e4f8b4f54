"""The identified linear actuator model shared by the observer and the controllers."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any, NamedTuple


class Measurement(NamedTuple):
    """
    One sample of the actuator's sensors.

    Attributes
    ----------
    position : float
        Actuator displacement x (m).
    velocity : float
        Actuator velocity x' (m/s).
    force : float
        Measured contact force F_e (N), positive when the tip pushes on the object.
    applied_effort : float
        Effort T (N) the stage reports it applies over the period starting at this sample
        (real time with a command gate delay, ``joint_states`` effort); NaN: not reported.

    """

    position: float
    velocity: float
    force: float
    applied_effort: float = math.nan

    def is_finite(self) -> bool:
        """Return True when every field is a finite number."""
        return (math.isfinite(self.position) and math.isfinite(self.velocity)
                and math.isfinite(self.force))


@dataclass(frozen=True)
class ActuatorModel:
    """
    Second-order actuator model ``m x'' + c x' + k x = T - F_e + d`` (paper eq. 32).

    Parameters
    ----------
    mass : float
        Effective moving mass m (kg), > 0.
    damping : float
        Viscous damping c (N s/m), >= 0.
    stiffness : float
        Stiffness k (N/m), > 0. It also converts the control effort T (N) into the
        hysteresis-compensated displacement request T / k (m), paper eq. 31.

    """

    mass: float
    damping: float
    stiffness: float

    def __post_init__(self) -> None:
        for name, value, positive in (('mass', self.mass, True),
                                      ('damping', self.damping, False),
                                      ('stiffness', self.stiffness, True)):
            if not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
                bound = '> 0' if positive else '>= 0'
                raise ValueError(f'model.{name} = {value!r} must be finite and {bound}')

    @classmethod
    def from_params(cls, values: Mapping[str, Any], prefix: str = 'model.') -> ActuatorModel:
        """Build from flat parameter names ``<prefix>mass``, ``damping``, ``stiffness``."""
        return cls(float(values[prefix + 'mass']), float(values[prefix + 'damping']),
                   float(values[prefix + 'stiffness']))

    def scaled(self, mass: float = 0.0, damping: float = 0.0,
               stiffness: float = 0.0) -> ActuatorModel:
        """Return a copy with each parameter multiplied by ``1 + deviation`` (fractions)."""
        return ActuatorModel(self.mass * (1.0 + mass), self.damping * (1.0 + damping),
                             self.stiffness * (1.0 + stiffness))

    @property
    def natural_frequency(self) -> float:
        """Undamped natural frequency sqrt(k/m) (rad/s)."""
        return math.sqrt(self.stiffness / self.mass)

    @property
    def damping_ratio(self) -> float:
        """Damping ratio c / (2 sqrt(k m)) (dimensionless)."""
        return self.damping / (2.0 * math.sqrt(self.stiffness * self.mass))

    def residual_force(self, measurement: Measurement, control_effort: float) -> float:
        """Return ``c x' + k x - T + F_e`` (N): the model's force balance without m x''."""
        return (self.damping * measurement.velocity + self.stiffness * measurement.position
                - control_effort + measurement.force)
