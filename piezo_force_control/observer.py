"""Acceleration-free nonlinear disturbance observer (paper eqs. 5, 26 and 33)."""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

from piezo_force_control.model import ActuatorModel, Measurement


def observer_stability_limit(period: float) -> float:
    """
    Return the largest observer gain L (1/s) the discrete observer tolerates.

    The forward-Euler observer below gives ``d_hat[k+1] = (1 - L dt) d_hat[k] + L dt d[k]``,
    stable for ``0 < L dt < 2`` and free of sign-alternating ringing for ``L dt <= 1``.
    """
    return 2.0 / period


class DisturbanceObserver:
    """
    Estimate the lumped disturbance d of ``m x'' + c x' + k x = T - F_e + d``.

    Paper eq. 33 with ``p1 = L m x'`` (no acceleration measurement)::

        d_hat = z1 + L m x'
        z1'   = -L z1 + L (c x' + k x - T + F_e - L m x')

    so that ``d_hat' = L (d - d_hat)``: a first-order low-pass of bandwidth L (rad/s) on the
    true disturbance. A constant d is recovered with time constant 1/L.

    Discretisation: forward Euler over the control period, which keeps the identity exact for
    the discrete filter ``d_hat[k+1] = (1 - L dt) d_hat[k] + L dt d``; stable for
    ``L dt < 2`` (see :func:`observer_stability_limit`).

    Parameters
    ----------
    model : ActuatorModel
        Identified m (kg), c (N s/m), k (N/m).
    gain : float
        Observer gain L (1/s), > 0.

    """

    def __init__(self, model: ActuatorModel, gain: float) -> None:
        self.model = model
        self.gain = gain
        self.reset()

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> DisturbanceObserver:
        """Build from the ``disturbance_observer`` parameter set (see :mod:`.params`)."""
        return cls(ActuatorModel.from_params(values), float(values['observer_gain']))

    def apply_params(self, values: Mapping[str, Any]) -> None:
        """Take a new parameter set at run time; the estimate stays continuous."""
        fresh = DisturbanceObserver.from_params(values)  # validates before any change
        if self._last is not None:
            # Keep d_hat = z1 + L m x' continuous when the mass changes.
            self._z1 += self._gain * (self.model.mass - fresh.model.mass) * self._last.velocity
        self.model = fresh.model
        self.gain = fresh.gain

    @property
    def gain(self) -> float:
        """Observer gain L (1/s); a change takes effect on the next step."""
        return self._gain

    @gain.setter
    def gain(self, value: float) -> None:
        if not math.isfinite(value) or value <= 0.0:
            raise ValueError(f'observer_gain = {value!r} must be finite and > 0 (1/s)')
        if getattr(self, '_last', None) is not None:
            # Keep d_hat continuous across the change: d_hat = z1 + L m x'.
            self._z1 += (self._gain - value) * self.model.mass * self._last.velocity
        self._gain = value

    def reset(self) -> None:
        """Forget all state; the next step starts with ``d_hat = 0``."""
        self._z1 = 0.0
        self._last: Measurement | None = None
        self.estimate = 0.0

    def step(self, measurement: Measurement, previous_effort: float, dt: float) -> float:
        """
        Advance one control period and return ``d_hat`` (N) at this sample.

        Parameters
        ----------
        measurement : Measurement
            Sensors at this sample k.
        previous_effort : float
            Control effort T (N) that was applied over the previous period [k-1, k]
            (ignored on the first step after reset).
        dt : float
            Time since the previous sample (s), > 0 (ignored on the first step).

        """
        model = self.model
        gain = self._gain
        last = self._last
        if last is None:
            self._z1 = -gain * model.mass * measurement.velocity  # start at d_hat = 0
        else:
            # eq. 33: z1' = -L z1 + L (c x' + k x - T + F_e - L m x'), evaluated at k-1.
            drive = model.residual_force(last, previous_effort) - gain * model.mass * last.velocity
            self._z1 += dt * gain * (drive - self._z1)
        self._last = measurement
        self.estimate = self._z1 + gain * model.mass * measurement.velocity  # eq. 33, p1 = L m x'
        return self.estimate
