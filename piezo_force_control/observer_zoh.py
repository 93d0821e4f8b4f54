"""
Discrete, delay-aware form of the disturbance observer on the ZOH model (``observer_form zoh``).

The paper's observer (eq. 33, :class:`~piezo_force_control.observer.DisturbanceObserver`) is a
continuous design run by forward Euler; its model terms ``c x' + k x`` assume that the state
barely moves over a period, which fails when the 356 Hz resonance is sampled at 1-2 kHz. This
form asks the exact zero-order-hold model instead what velocity the applied effort should have
produced, and attributes the difference to d, held over the period::

    v_pred = a21 x[k-1] + a22 v[k-1] + b2 (T_{k-1-D} - F_{k-1})
    d_meas = (v[k] - v_pred) / b2
    d_hat[k] = d_hat[k-1] + lambda (d_meas - d_hat[k-1]),   lambda = 1 - exp(-L dt)

``d_hat`` is again a first-order low-pass of bandwidth L (rad/s) on the disturbance, now with
its exact discrete pole (stable for every L > 0), and T_{k-1-D} is the effort applied over the
last period under a transport delay of D periods (:class:`~piezo_force_control.zoh.EffortDelay`).
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any, Union

from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.observer import DisturbanceObserver
from piezo_force_control.zoh import EffortDelay, ZohDesign

FORMS = ('continuous', 'zoh')
"""Names of the observer forms, as the parameter ``observer_form`` spells them."""


class ZohDisturbanceObserver:
    """
    Estimate d of ``m x'' + c x' + k x = T - F_e + d`` on the ZOH model (module docstring).

    Parameters
    ----------
    model : ActuatorModel
        Identified m (kg), c (N s/m), k (N/m).
    gain : float
        Bandwidth L (1/s), > 0.
    period : float
        Design control period (s), > 0.
    transport_delay : int
        D (control periods), >= 0.

    """

    def __init__(self, model: ActuatorModel, gain: float, period: float,
                 transport_delay: int = 0) -> None:
        if not (math.isfinite(gain) and gain > 0.0):
            raise ValueError(f'observer_gain = {gain!r} must be finite and > 0 (1/s)')
        self.model = model
        self.gain = float(gain)
        self.design = ZohDesign(model, period)
        self.delay = EffortDelay(transport_delay)
        self.reset()

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> ZohDisturbanceObserver:
        """Build from the ``disturbance_observer`` parameter set (see :mod:`.params`)."""
        return cls(ActuatorModel.from_params(values), float(values['observer_gain']),
                   1.0 / float(values['control_rate']), int(values.get('transport_delay', 0)))

    def apply_params(self, values: Mapping[str, Any]) -> None:
        """Take a new parameter set at run time; the estimate stays where it is."""
        fresh = ZohDisturbanceObserver.from_params(values)  # validates before any change
        self.model, self.gain, self.design = fresh.model, fresh.gain, fresh.design
        if fresh.delay.delay != self.delay.delay:
            self.delay = fresh.delay

    def reset(self) -> None:
        """Forget all state; the next step starts with ``d_hat = 0``."""
        self.delay.reset()
        self._last: Measurement | None = None
        self.estimate = 0.0

    def step(self, measurement: Measurement, previous_effort: float, dt: float) -> float:
        """
        Advance one control period and return ``d_hat`` (N) at this sample.

        Parameters
        ----------
        measurement : Measurement
            Position and velocity (estimated) and measured force at sample k.
        previous_effort : float
            Effort T_{k-1} (N) computed at the previous sample (ignored on the first step).
        dt : float
            Time since the previous sample (s), > 0 (ignored on the first step).

        A non-finite input changes nothing and returns the held estimate.

        """
        last = self._last
        if not measurement.is_finite():
            return self.estimate
        if last is None:
            self._last = measurement
            return self.estimate
        if not (math.isfinite(previous_effort) and math.isfinite(dt) and dt > 0.0):
            return self.estimate
        zoh = self.design.at(dt)
        applied = self.delay.push(previous_effort)
        _, v_pred = zoh.predict(last.position, last.velocity, applied - last.force)
        measured = (measurement.velocity - v_pred) / zoh.b2
        weight = 1.0 - math.exp(-self.gain * dt)
        self.estimate += weight * (measured - self.estimate)
        self._last = measurement
        return self.estimate


Observer = Union[DisturbanceObserver, ZohDisturbanceObserver]


def observer_from_params(values: Mapping[str, Any]) -> Observer:
    """Return the observer that ``observer_form`` selects, built from a parameter set."""
    form = values.get('observer_form', 'continuous')
    if form == 'continuous':
        return DisturbanceObserver.from_params(values)
    if form == 'zoh':
        return ZohDisturbanceObserver.from_params(values)
    raise ValueError(f'observer_form = {form!r} must be one of {", ".join(FORMS)}')
