"""Acceleration-free nonlinear disturbance observer (paper eqs. 5, 26 and 33)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any

from piezo_force_control.model import ActuatorModel, Measurement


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
    ``L dt < 2`` (see :func:`~piezo_force_control.laws.stability.observer_stability_limit`).

    Parameters
    ----------
    model : ActuatorModel
        Identified m (kg), c (N s/m), k (N/m).
    gain : float
        Observer gain L (1/s), > 0.

    """

    _gain: float
    _last: Measurement | None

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
        last: Measurement | None = getattr(self, '_last', None)  # None before the first reset
        if last is not None:
            # Keep d_hat continuous across the change: d_hat = z1 + L m x'.
            self._z1 += (self._gain - value) * self.model.mass * last.velocity
        self._gain = value

    def reset(self) -> None:
        """Forget all state; the next sample starts with ``d_hat = 0``."""
        self._z1 = 0.0
        self._last = None
        self.estimate = 0.0

    @property
    def started(self) -> bool:
        """Return True once a sample has been taken since the last :meth:`reset`."""
        return self._last is not None

    def advance(self, measurement: Measurement, effort: float, dt: float) -> EstimateTerms:
        """
        Integrate over one period from sample k and return the terms of ``d_hat`` at k+1.

        Eq. 33 by forward Euler, evaluated at k: ``z1[k+1] = z1[k] + dt L (c x'[k] + k x[k]
        - T[k] + F_e[k] - L m x'[k] - z1[k])``. The first sample after :meth:`reset` starts
        the state so that ``d_hat[k] = 0``. Everything the estimate at k+1 needs but the
        velocity of k+1 is known here, so the observer can answer before sample k+1 exists:
        ``d_hat[k+1] = z1[k+1] + L m x'[k+1]`` (:meth:`EstimateTerms.at`).

        Parameters
        ----------
        measurement : Measurement
            Sensors at sample k.
        effort : float
            Control effort T (N) applied over [k, k+1].
        dt : float
            Period (s) from k to k+1, > 0.

        """
        model = self.model
        gain = self._gain
        if self._last is None:
            self._start(measurement)
        self.estimate = self._z1 + gain * model.mass * measurement.velocity  # eq. 33 at k
        # eq. 33: z1' = -L z1 + L (c x' + k x - T + F_e - L m x'), evaluated at k.
        velocity = measurement.velocity
        drive = model.residual_force(measurement, effort) - gain * model.mass * velocity
        self._z1 += dt * gain * (drive - self._z1)
        self._last = measurement
        return self.terms

    @property
    def terms(self) -> EstimateTerms:
        """Return the estimate at the next sample as ``z1 + (L m) x'`` (see :meth:`advance`)."""
        return EstimateTerms(self._z1, self._gain * self.model.mass)

    def step(self, measurement: Measurement, previous_effort: float, dt: float) -> float:
        """
        Take sample k and return ``d_hat`` (N) at it: :meth:`advance` from k-1, then k.

        The one-call form of the observer for loops that have sample k before they answer
        it (tests, studies). ``previous_effort`` (N) is T over [k-1, k] and ``dt`` (s) the
        period from k-1 to k; both are ignored on the first sample after reset.
        """
        if self._last is None:
            self._start(measurement)
        else:
            self.advance(self._last, previous_effort, dt)
        self._last = measurement
        self.estimate = self.terms.at(measurement.velocity)  # eq. 33, p1 = L m x'
        return self.estimate

    def _start(self, measurement: Measurement) -> None:
        self._z1 = -self._gain * self.model.mass * measurement.velocity  # d_hat = 0 here


@dataclass(frozen=True)
class EstimateTerms:
    """
    The disturbance estimate of a sample as an affine function of its velocity.

    ``d_hat = offset + velocity_gain * x'`` (paper eq. 33 with ``p1 = L m x'``): ``offset`` is
    z1 (N), ``velocity_gain`` is ``L m`` (N s/m). A held estimate has ``velocity_gain = 0``.
    ``weight`` is the ZOH observer's per-step weight ``lambda = 1 - exp(-L dt)``
    (``observer_form zoh``; 0 for a held estimate), with which a receiver can continue the
    estimate over samples whose terms are late (:func:`.observer_zoh.continue_terms`); NaN
    for the continuous form, whose terms cannot be continued that way.
    """

    offset: float
    velocity_gain: float
    weight: float = math.nan

    def at(self, velocity: float) -> float:
        """Return ``d_hat`` (N) at a sample of velocity ``velocity`` (m/s)."""
        return self.offset + self.velocity_gain * velocity
