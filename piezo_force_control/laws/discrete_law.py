"""
Discrete-time, delay-aware robust impedance law (mode ``proposed_discrete``).

The paper's law (eqs. 17-20, 34-35, ``laws.RobustImpedanceController``) cancels
``c x' + k x`` with the sample x_k held over the period;
with the 356 Hz resonance (omega_n dt = 2.2 at 1 kHz) that sampled cancellation is itself
unstable, and a one-period transport delay makes it worse. This form designs the same
closed loop, ``M_c x'' + C_c x' = F_d - F_e`` and ``S -> 0``, on the exact zero-order-hold
model (:func:`~piezo_force_control.zoh.zoh_model`), one sample at a time::

    1. predict D periods ahead with the efforts already sent (T_{k-D} .. T_{k-1}):
       (x_p, v_p) = ZOH^D (x_k, v_k; T_j - F_k + d_hat_k)
    2. velocity target one period after that, the exact ZOH step of the desired impedance:
       v_t = a_c v_p + (1 - a_c) (F_d - F_k) / C_c,    a_c = exp(-C_c dt / M_c)
    3. the effort that makes the model reach it (discrete counterpart of T', eq. 17):
       T'_k = (v_t - a21 x_p - a22 v_p) / b2 + F_k
    4. robust term (eq. 34) on the discrete sliding surface, the accumulated velocity miss:
       S_k = S_{k-1} + m (v_k - v_t[k]),   T_k = T'_k - d_hat_k - eta1 S_k - eta2 sat(S_k / eps)

v_t[k] is the target set for sample k (D + 1 periods earlier), corrected by
``b2 (T_applied - T_commanded)`` when the amplifier clamped (anti-windup). Inside the boundary
layer the surface obeys ``S[k+1] = S[k] - (eta1 + eta2 / eps) dt S[k-D] + m b2 (d - d_hat)``:
stable for ``g = (eta1 + eta2 / eps) dt < 2`` without delay and ``g < 1`` with D = 1
(:func:`~piezo_force_control.laws.stability.discrete_sliding_limit`). Without a sliding term the
loop is deadbeat on the predicted velocity error and leaves the stage's own resonance alone.

:meth:`DiscreteRobustController.plan` continues steps 2-4 on the model's own prediction for
the periods after ``T_k`` (F_k, d_hat_k and S_k held): what the law would command if no new
sample came. A real-time stage plays it when an answer is late (``plan_periods``,
:mod:`~piezo_force_control.loop.delayed_command`).

The law reads the paper law's rows (:data:`.impedance.PARAMS`, :data:`.sliding.PARAMS`) and
``transport_delay``; :func:`check` is its sliding-rate bound.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping
import math
from typing import Any

from piezo_force_control.laws import sliding
from piezo_force_control.laws.sliding import robust_term, surface_for
from piezo_force_control.laws.stability import discrete_sliding_limit
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.zoh import EffortDelay, ZohDesign

MODE = 'proposed_discrete'
"""The ``mode`` value of this law (:mod:`.registry`)."""


def check(values: Mapping[str, Any], changed: frozenset[str]) -> None:
    """
    Reject, while this law is the active one, a robust term its discrete loop makes diverge.

    ``eta1 + eta2 / eps`` must stay below
    :func:`~piezo_force_control.laws.stability.discrete_sliding_limit` at ``transport_delay``,
    a bound below the paper form's.
    """
    if values['mode'] != MODE:
        return
    delay = values['transport_delay']
    limit = discrete_sliding_limit(1.0 / values['control_rate'], delay)
    sliding.check_rate(values, changed, limit,
                       f'{limit:g} 1/s (discrete form, transport_delay {delay})')


class DiscreteRobustController:
    """
    Robust impedance force control designed on the ZOH model, aware of a transport delay.

    Parameters
    ----------
    model : ActuatorModel
        Identified m (kg), c (N s/m), k (N/m).
    period : float
        Design control period dt (s), > 0.
    desired_mass, desired_damping : float
        M_c (kg) and C_c (N s/m) of the desired impedance, > 0.
    sliding_gain, switching_gain, boundary_layer : float
        eta1 (1/s) >= 0, eta2 (N) >= 0, eps (N s) > 0.
    transport_delay : int
        D (control periods) between the sample of an effort and the period it is applied over.

    """

    def __init__(self, model: ActuatorModel, period: float, desired_mass: float,
                 desired_damping: float, sliding_gain: float, switching_gain: float,
                 boundary_layer: float, transport_delay: int) -> None:
        self.model = model
        self.design = ZohDesign(model, period)
        self.desired_mass = self.desired_damping = math.nan
        self.sliding_gain = self.switching_gain = self.boundary_layer = math.nan
        self.retune(desired_mass=desired_mass, desired_damping=desired_damping,
                    sliding_gain=sliding_gain, switching_gain=switching_gain,
                    boundary_layer=boundary_layer)
        self.delay = EffortDelay(transport_delay)
        self.reset()

    @property
    def gains(self) -> dict[str, Any]:
        """Return M_c (kg), C_c (N s/m), eta1 (1/s), eta2 (N), eps (N s) by keyword."""
        return {'desired_mass': self.desired_mass, 'desired_damping': self.desired_damping,
                'sliding_gain': self.sliding_gain, 'switching_gain': self.switching_gain,
                'boundary_layer': self.boundary_layer}

    def retune(self, *, desired_mass: float | None = None,
               desired_damping: float | None = None, sliding_gain: float | None = None,
               switching_gain: float | None = None, boundary_layer: float | None = None) -> None:
        """Set the gains (None keeps one); all are validated before any is applied."""
        checked = {}
        for name, value, zero in (('desired_mass', desired_mass, False),
                                  ('desired_damping', desired_damping, False),
                                  ('sliding_gain', sliding_gain, True),
                                  ('switching_gain', switching_gain, True),
                                  ('boundary_layer', boundary_layer, False)):
            value = getattr(self, name) if value is None else value
            if not math.isfinite(value) or value < 0.0 or (value == 0.0 and not zero):
                raise ValueError(f'{name} = {value!r} must be finite and '
                                 f'{">=" if zero else ">"} 0')
            checked[name] = float(value)
        for name, value in checked.items():
            setattr(self, name, value)

    def set_model(self, model: ActuatorModel) -> None:
        """
        Use a new identified model (its ZOH design at the same period) from the next step.

        S is a sum of ``m (x' - v_t)``: a new m scales the coming increments, S itself does
        not jump.
        """
        if model != self.model:
            self.design = ZohDesign(model, self.design.period)
            self.model = model

    @classmethod
    def from_params(cls, model: ActuatorModel,
                    values: Mapping[str, Any]) -> DiscreteRobustController:
        """Build from the model and the ``force_controller`` values (module docstring)."""
        return cls(model, 1.0 / float(values['control_rate']), values['desired_mass'],
                   values['desired_damping'], values['sliding_gain'], values['switching_gain'],
                   values['boundary_layer'], int(values['transport_delay']))

    def reset(self) -> None:
        """Forget all state; the next step starts with S = 0."""
        self.delay.reset()
        self._targets: deque[float] = deque()
        self._commanded: float | None = None
        self._started = False
        self.sliding_surface = 0.0
        self._take_over: float | None = None  # effort to continue from (start_from)
        # (design, x_p, v_p, F_k, d_hat_k, F_d) of the last step: what plan() starts from
        self._prediction: tuple | None = None

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """
        Restart with S chosen so that the next effort equals ``effort`` (N).

        The targets restart too; S is :func:`~piezo_force_control.laws.sliding.surface_for` of
        ``T'_k - d_hat_k - effort`` (bumpless while the law has a robust term).
        """
        self.reset()
        self._take_over = effort

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """Return the effort T_k (N) for sample k (see the module docstring)."""
        zoh = self.design.at(dt if self._started else self.design.period)
        x, v, force = measurement.position, measurement.velocity, measurement.force
        d_hat = disturbance_estimate
        if self._started:
            self.delay.push(previous_effort)
            self.delay.applies_next(measurement.applied_effort)  # the stage's report, if any
            if self._commanded is not None and self._targets:
                # Anti-windup: the last target assumed the commanded effort, not the applied.
                self._targets[-1] += zoh.b2 * (previous_effort - self._commanded)
        self._started = True
        if len(self._targets) > self.delay.delay:
            target = self._targets.popleft()
            self.sliding_surface += self.model.mass * (v - target)
        pending = self.delay.pending()
        if len(pending) < self.delay.delay:  # first steps: the stage holds the first effort
            pending = [previous_effort] * (self.delay.delay - len(pending)) + pending
        x_p, v_p = x, v
        for effort in pending:
            x_p, v_p = zoh.predict(x_p, v_p, effort - force + d_hat)
        a_c = math.exp(-self.desired_damping * zoh.period / self.desired_mass)
        target = a_c * v_p + (1.0 - a_c) * (setpoint - force) / self.desired_damping
        desired = (target - zoh.a21 * x_p - zoh.a22 * v_p) / zoh.b2 + force
        gains = (self.sliding_gain, self.switching_gain, self.boundary_layer)
        if self._take_over is not None:  # bumpless: eq. 34 gives the effort handed over
            self.sliding_surface = surface_for(desired - d_hat - self._take_over, *gains)
            self._take_over = None
        surface = self.sliding_surface
        effort = desired - d_hat - robust_term(surface, *gains)  # eq. 34
        self._targets.append(target)
        self._commanded = effort
        self._prediction = (self.design.at(self.design.period), x_p, v_p, force, d_hat,
                            setpoint)
        return effort

    def plan(self, periods: int, applied: float,
             apply: Callable[[float], float] | None = None) -> list[float]:
        """
        Return the efforts T (N) the law plans for the ``periods`` periods after the last one.

        After :meth:`step` returned ``T_k`` (applied as ``applied``, N, after the amplifier
        clamp): steps 2-4 of the module docstring on the model's prediction, period after
        period, each predicted state reached with the effort planned for the period before;
        what only a sample tells is held: F_k, d_hat_k and S_k (S integrates measured
        velocity errors). Without a robust term and with an exact model this is exactly
        what the law commands at the next steps. ``apply`` maps a planned effort to the
        effort really applied (the compensator's clamp, a fork of it); None applies it as
        planned. Empty before the first step.
        """
        prediction = self._prediction
        if prediction is None or periods <= 0:
            return []
        zoh, x_p, v_p, force, d_hat, setpoint = prediction
        a_c = math.exp(-self.desired_damping * zoh.period / self.desired_mass)
        robust = robust_term(self.sliding_surface, self.sliding_gain, self.switching_gain,
                             self.boundary_layer)
        efforts, previous = [], applied
        for _ in range(periods):
            x_p, v_p = zoh.predict(x_p, v_p, previous - force + d_hat)
            target = a_c * v_p + (1.0 - a_c) * (setpoint - force) / self.desired_damping
            effort = (target - zoh.a21 * x_p - zoh.a22 * v_p) / zoh.b2 + force - d_hat - robust
            efforts.append(effort)
            previous = effort if apply is None else apply(effort)
        return efforts
