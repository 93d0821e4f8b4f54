"""
Discrete, delay-aware form of the disturbance observer on the ZOH model (``observer_form zoh``).

The paper's observer (eq. 33,
:class:`~piezo_force_control.estimation.observer.DisturbanceObserver`) is a continuous design run
by forward Euler; its model terms ``c x' + k x`` assume that the state barely moves over a period,
which fails when the 356 Hz resonance is sampled at 1-2 kHz. This form asks the exact
zero-order-hold model instead what velocity the applied effort should have produced, and attributes
the difference to d, held over the period::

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

from piezo_force_control.estimation.observer import DisturbanceObserver, EstimateTerms
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.params.spec import p as _p, ParamSpec
from piezo_force_control.zoh import EffortDelay, ZohDesign, ZohModel


PARAMS: tuple[ParamSpec, ...] = (
    _p('observer_gain', 8000.0, '1/s', 'Disturbance-observer bandwidth L (eq. 33)',
       low=0.0, low_open=True),
    _p('observer_form', 'continuous', '', 'continuous: the paper\'s eq. 33 (forward Euler); '
       'zoh: its discrete form on the zero-order-hold model, aware of transport_delay',
       choices=('continuous', 'zoh')),
)
"""The observer's rows: bandwidth L (1/s) and form (:func:`observer_from_params`)."""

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
        """Forget all state; the next sample starts with ``d_hat = 0``."""
        self.delay.reset()
        self._last: Measurement | None = None
        self._terms = EstimateTerms(0.0, 0.0)  # d_hat at the next sample, as terms
        self.estimate = 0.0

    @property
    def started(self) -> bool:
        """Return True once a sample has been taken since the last :meth:`reset`."""
        return self._last is not None

    @property
    def terms(self) -> EstimateTerms:
        """Return the estimate at the next sample as ``offset + gain x'`` (:meth:`advance`)."""
        return self._terms

    def advance(self, measurement: Measurement, effort: float, dt: float) -> EstimateTerms:
        """
        Take sample k and the effort T_k (N) that answers it; return the terms of d_hat[k+1].

        ``d_hat[k] = terms.at(v[k])`` of the previous call (0 on the first sample after a
        reset), then with ``v_pred`` the ZOH prediction of v[k+1] from sample k and the
        effort applied over [k, k+1] (``T_{k-D}``, the delay line)::

            d_hat[k+1] = d_hat[k] + lambda ((v[k+1] - v_pred) / b2 - d_hat[k])
                       = (1 - lambda) d_hat[k] - lambda v_pred / b2 + (lambda / b2) v[k+1]

        affine in v[k+1], so the observer can answer before sample k+1 exists.
        """
        if self._last is not None:
            self.estimate = self._terms.at(measurement.velocity)
        zoh = self.design.at(dt)
        self.delay.applies_next(measurement.applied_effort)  # the stage's report, if any
        applied = self.delay.push(effort)
        weight = 1.0 - math.exp(-self.gain * dt)
        self._terms = continue_terms(self.estimate, weight, zoh, measurement, applied)
        self._last = measurement
        return self._terms

    def step(self, measurement: Measurement, previous_effort: float, dt: float) -> float:
        """
        Take sample k and return ``d_hat`` (N) at it: :meth:`advance` from k-1, then k.

        ``previous_effort`` (N) is T_{k-1} computed at the previous sample and ``dt`` (s) the
        period from k-1 to k; both are ignored on the first sample after reset. A non-finite
        input changes nothing and returns the held estimate.
        """
        if not (measurement.is_finite() and math.isfinite(previous_effort)
                and math.isfinite(dt) and dt > 0.0):
            return self.estimate
        if self._last is not None:
            self.advance(self._last, previous_effort, dt)
            self.estimate = self._terms.at(measurement.velocity)
        self._last = measurement
        return self.estimate


def continue_terms(estimate: float, weight: float, zoh: ZohModel, measurement: Measurement,
                   applied: float) -> EstimateTerms:
    """
    Return the terms of ``d_hat[k+1]`` from ``d_hat[k]`` (N), sample k and its applied effort.

    The recursion of :meth:`ZohDisturbanceObserver.advance`, in one place: with ``v_pred`` the
    ZOH prediction of v[k+1] from sample k (x in m, x' in m/s, F in N) and the effort
    ``applied`` (N) held over [k, k+1], and ``weight`` = ``lambda = 1 - exp(-L dt)``::

        d_hat[k+1] = (1 - lambda) d_hat[k] - lambda v_pred / b2 + (lambda / b2) v[k+1]

    The observer calls it with its own state; the controller's loop calls it with the last
    terms it has, to continue the estimate over samples whose terms are late
    (:class:`~piezo_force_control.loop.control_loop.ControlLoop`): the same inputs give the same
    terms as the observer's.
    """
    _, v_pred = zoh.predict(measurement.position, measurement.velocity,
                            applied - measurement.force)
    return EstimateTerms((1.0 - weight) * estimate - weight * v_pred / zoh.b2,
                         weight / zoh.b2, weight)


Observer = Union[DisturbanceObserver, ZohDisturbanceObserver]


def observer_from_params(values: Mapping[str, Any]) -> Observer:
    """Return the observer that ``observer_form`` selects, built from a parameter set."""
    form = values.get('observer_form', 'continuous')
    if form == 'continuous':
        return DisturbanceObserver.from_params(values)
    if form == 'zoh':
        return ZohDisturbanceObserver.from_params(values)
    raise ValueError(f'observer_form = {form!r} must be one of {", ".join(FORMS)}')
