"""
The PI baseline: proportional-integral force control with back-calculation anti-windup.

Its gains are tuned by ``tune_pi`` (config/pi_tuned.yaml); :mod:`.registry` names it ``pi``.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

from piezo_force_control.laws.base import keep, positive
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.params.spec import p as _p, ParamSpec

PARAMS: tuple[ParamSpec, ...] = (
    _p('pi.proportional_gain', 1.0, '', 'PI baseline: effort per force error Kp', low=0.0),
    _p('pi.integral_gain', 5000.0, '1/s', 'PI baseline: integral gain Ki', low=0.0),
    _p('pi.antiwindup_gain', 1000.0, '1/s', 'PI baseline: back-calculation gain Kb', low=0.0),
)
"""The gains Kp (-), Ki, Kb (1/s) of :class:`PIForceController`; tuned in config/pi_tuned.yaml."""


class PIForceController:
    """
    Proportional-integral force control with back-calculation anti-windup (the baseline).

    ::

        e = F_d - F_e
        T_cmd = Kp e + I
        I'    = Ki e + Kb (T_applied - T_cmd)

    Kp is dimensionless (N of effort per N of force error), Ki and Kb are in 1/s. The
    integrator is advanced by forward Euler with the previous sample's values. The law has
    no clamp of its own: the limit is the amplifier's, which :class:`ForceController`
    applies, and ``T_applied`` is the effort it really applied (``previous_effort``), so the
    back-calculation sees the amplifier's clamp and the slew limit alike.

    Parameters
    ----------
    proportional_gain, integral_gain, antiwindup_gain : float
        Kp (-), Ki (1/s), Kb (1/s); all >= 0.

    """

    def __init__(self, proportional_gain: float, integral_gain: float,
                 antiwindup_gain: float) -> None:
        self.proportional_gain = self.integral_gain = self.antiwindup_gain = math.nan
        self.retune(proportional_gain=proportional_gain, integral_gain=integral_gain,
                    antiwindup_gain=antiwindup_gain)
        self.reset()

    @classmethod
    def from_params(cls, model: ActuatorModel, values: Mapping[str, Any]) -> PIForceController:
        """Build from the ``force_controller`` values (:data:`PARAMS`; model-free)."""
        return cls(values['pi.proportional_gain'], values['pi.integral_gain'],
                   values['pi.antiwindup_gain'])

    @property
    def gains(self) -> dict[str, Any]:
        """Return ``proportional_gain`` (-), ``integral_gain`` and ``antiwindup_gain`` (1/s)."""
        return {'proportional_gain': self.proportional_gain,
                'integral_gain': self.integral_gain, 'antiwindup_gain': self.antiwindup_gain}

    def retune(self, *, proportional_gain: float | None = None,
               integral_gain: float | None = None,
               antiwindup_gain: float | None = None) -> None:
        """Set Kp (-), Ki (1/s), Kb (1/s), all >= 0; None keeps a value."""
        kp = positive('pi.proportional_gain', keep(proportional_gain, self.proportional_gain),
                      True)
        ki = positive('pi.integral_gain', keep(integral_gain, self.integral_gain), True)
        kb = positive('pi.antiwindup_gain', keep(antiwindup_gain, self.antiwindup_gain), True)
        self.proportional_gain, self.integral_gain, self.antiwindup_gain = kp, ki, kb

    def set_model(self, model: ActuatorModel) -> None:
        """Model-free: nothing to change."""

    def reset(self) -> None:
        """Forget all state; the integrator starts at 0 N."""
        self.integral = 0.0
        self._last: tuple[float, float] | None = None  # (error, T_cmd)

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """Bumpless transfer: preset the integrator so that T equals ``effort`` now."""
        self.integral = effort - self.proportional_gain * (setpoint - measurement.force)
        self._last = None

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """Return the PI effort T (N); the disturbance estimate is not used."""
        error = setpoint - measurement.force
        if self._last is not None:
            last_error, last_command = self._last
            self.integral += dt * (self.integral_gain * last_error
                                   + self.antiwindup_gain * (previous_effort - last_command))
        command = self.proportional_gain * error + self.integral
        self._last = (error, command)
        return command
