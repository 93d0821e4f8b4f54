"""
Linear active disturbance rejection control (LADRC) of the contact force: the ADRC baseline.

Gao's bandwidth parameterisation (Z. Gao, "Scaling and bandwidth-parameterization based
controller tuning", ACC 2003) on the measured force ``y = F_e``. In contact,
``F_e = c_e x' + k_e (x - x_c)`` and the actuator obeys ``m x'' + c x' + k x = T - F_e + d``
(paper eq. 32), so the force is, to first order, a second-order system in the effort T::

    y'' = b0 T + f,        b0 ~ k_e / (m + m_e)  (1/s^2)

where the "total disturbance" f lumps everything else: stiffness and damping forces, the
environment's dynamics, input disturbances, model and hysteresis-compensation errors. Only the
gain b0 is a model parameter; a linear extended state observer (ESO) estimates
``z = (y, y', f)`` and the control cancels f and places the loop at ``-omega_c`` (double)::

    u0 = omega_c^2 (F_d - z1) - 2 omega_c z2,      T = (u0 - z3) / b0

The ESO runs as the current discrete ESO of Miklosovic, Radke and Gao (2006): a zero-order-hold
prediction of the integrator chain, then the correction by the sample of this step::

    zbar_k = Phi z_{k-1} + Gamma b0 T_applied_{k-1}
    z_k    = zbar_k + L (y_k - zbar_k,1)

    Phi = [[1, h, h^2/2], [0, 1, h], [0, 0, 1]],   Gamma = [h^2/2, h, 0]
    L   = [1 - beta^3, 3 (1 - beta)^2 (1 + beta) / (2 h), (1 - beta)^3 / h^2],
    beta = exp(-omega_o h)

which places the three estimation-error poles at ``beta``, the image of the continuous ESO's
triple pole ``-omega_o``, so the ESO is stable for every omega_o > 0. The ESO is fed the effort
really applied (after the amplifier clamp): that is ADRC's anti-windup, f then absorbs nothing
that the amplifier refused. The double integrator closed by the PD law on the current estimate
with ZOH is stable for ``omega_c h < 1``
(:func:`~piezo_force_control.laws.stability.adrc_controller_limit`); the bandwidths must be
separated, ``omega_c < omega_o``. The setpoint is treated as piecewise
constant (no setpoint profile or derivative feed-forward). Both bounds are :func:`check`, the
law's parameter rows :data:`PARAMS`.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

from piezo_force_control.laws.stability import adrc_controller_limit
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.params.spec import below, p as _p, ParameterError, ParamSpec

PARAMS: tuple[ParamSpec, ...] = (
    # Tuned values in config/adrc_tuned.yaml.
    _p('adrc.controller_bandwidth', 2000.0, 'rad/s', 'ADRC baseline: force-loop bandwidth '
       'omega_c; below adrc.observer_bandwidth and 1 / control period', low=0.0, low_open=True),
    _p('adrc.observer_bandwidth', 10000.0, 'rad/s', 'ADRC baseline: extended-state-observer '
       'bandwidth omega_o (discrete poles exp(-omega_o / control_rate))', low=0.0,
       low_open=True, high=1.0e6),
    _p('adrc.input_gain', 1.0e5, '1/s^2', 'ADRC baseline: input gain b0 of F_e\'\' = b0 T + f, '
       'about k_e / (m + m_e)', low=0.0, low_open=True),
)
"""omega_c, omega_o (rad/s) and b0 (1/s^2) of :class:`ActiveDisturbanceRejectionController`."""


def check(values: Mapping[str, Any], changed: frozenset[str]) -> None:
    """Bandwidth separation and the discrete loop's bound ``omega_c / control_rate < 1``."""
    rate = values['control_rate']
    wc = values['adrc.controller_bandwidth']
    limit = adrc_controller_limit(1.0 / rate)
    below(values, changed, 'adrc.controller_bandwidth', 'adrc.observer_bandwidth', 'rad/s')
    if not wc < limit:
        raise ParameterError('adrc.controller_bandwidth', wc,
                             f'the discrete ADRC loop diverges for omega_c * period >= 1, '
                             f'omega_c >= {limit:g} rad/s at control_rate = {rate:g} Hz')


def _positive(name: str, value: object) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} = {value!r} must be finite and > 0')
    return float(value)


def observer_gains(observer_bandwidth: float, period: float) -> tuple[float, float, float]:
    """
    Return the current discrete ESO's correction gains (L1 (-), L2 (1/s), L3 (1/s^2)).

    ``beta = exp(-omega_o h)``; ``(I - L C) Phi`` then has the triple eigenvalue beta
    (Miklosovic, Radke and Gao 2006, the discrete image of the bandwidth parameterisation).
    """
    beta = math.exp(-observer_bandwidth * period)
    one = 1.0 - beta
    return (1.0 - beta ** 3, 1.5 * one * one * (1.0 + beta) / period, one ** 3 / period ** 2)


class ActiveDisturbanceRejectionController:
    """
    Second-order LADRC on the measured contact force (see the module docstring).

    Parameters
    ----------
    controller_bandwidth : float
        omega_c (rad/s), > 0: double closed-loop pole of the force loop.
    observer_bandwidth : float
        omega_o (rad/s), > omega_c: triple pole of the extended state observer.
    input_gain : float
        b0 (1/s^2), > 0: the force's acceleration per newton of effort, about
        ``k_e / (m + m_e)``.

    Attributes
    ----------
    state : tuple[float, float, float]
        The ESO's estimate ``(F_e (N), F_e' (N/s), f (N/s^2))`` after the last step.

    """

    def __init__(self, controller_bandwidth: float, observer_bandwidth: float,
                 input_gain: float) -> None:
        self.controller_bandwidth = self.observer_bandwidth = self.input_gain = math.nan
        self.retune(controller_bandwidth=controller_bandwidth,
                    observer_bandwidth=observer_bandwidth, input_gain=input_gain)
        self._gains_key: tuple[float, float] | None = None
        self._gains = (0.0, 0.0, 0.0)
        self.reset()

    @classmethod
    def from_params(cls, model: ActuatorModel,
                    values: Mapping[str, Any]) -> ActiveDisturbanceRejectionController:
        """Build from the ``force_controller`` values (:data:`PARAMS`; model-free)."""
        return cls(values['adrc.controller_bandwidth'], values['adrc.observer_bandwidth'],
                   values['adrc.input_gain'])

    @property
    def gains(self) -> dict[str, Any]:
        """Return omega_c, omega_o (rad/s) and b0 (1/s^2) by their :meth:`retune` names."""
        return {'controller_bandwidth': self.controller_bandwidth,
                'observer_bandwidth': self.observer_bandwidth, 'input_gain': self.input_gain}

    def retune(self, *, controller_bandwidth: float | None = None,
               observer_bandwidth: float | None = None,
               input_gain: float | None = None) -> None:
        """
        Set omega_c (rad/s), omega_o (rad/s), b0 (1/s^2), all > 0, ``omega_c < omega_o``.

        None keeps a value; the set is validated as a whole before any value is applied. The
        ESO state is kept (the gains act from the next step).
        """
        wc = _positive('adrc.controller_bandwidth',
                       self.controller_bandwidth if controller_bandwidth is None
                       else controller_bandwidth)
        wo = _positive('adrc.observer_bandwidth',
                       self.observer_bandwidth if observer_bandwidth is None
                       else observer_bandwidth)
        b0 = _positive('adrc.input_gain', self.input_gain if input_gain is None else input_gain)
        if not wc < wo:
            raise ValueError(f'adrc.controller_bandwidth = {wc!r} rad/s must '
                             f'stay below adrc.observer_bandwidth = {wo!r} rad/s')
        self.controller_bandwidth, self.observer_bandwidth, self.input_gain = wc, wo, b0

    def set_model(self, model: ActuatorModel) -> None:
        """Model-free (only b0): nothing to change."""

    def reset(self) -> None:
        """Forget all state; the next step starts the ESO at the measured force, f = 0."""
        self._z: tuple[float, float, float] | None = None
        self._fresh = False  # True: start_from set the state for the coming sample

    @property
    def state(self) -> tuple[float, float, float]:
        """Return the ESO estimate (N, N/s, N/s^2); zeros before the first step."""
        return self._z or (0.0, 0.0, 0.0)

    def _pd(self, setpoint: float, z1: float, z2: float) -> float:
        wc = self.controller_bandwidth
        return wc * wc * (setpoint - z1) - 2.0 * wc * z2  # u0 = wc^2 (r - z1) - 2 wc z2

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """Bumpless transfer: z = (F_e, 0, f) with f chosen so that T equals ``effort`` now."""
        y = measurement.force
        self._z = (y, 0.0, self._pd(setpoint, y, 0.0) - self.input_gain * effort)
        self._fresh = True

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """Return the LADRC effort T (N); the package's disturbance observer is not used."""
        y = measurement.force
        z = self._z
        if z is None:
            z1, z2, z3 = y, 0.0, 0.0
        elif self._fresh:
            z1, z2, z3 = z  # start_from set the state for this very sample
        else:
            key = (self.observer_bandwidth, dt)
            if key != self._gains_key:
                self._gains = observer_gains(self.observer_bandwidth, dt)
                self._gains_key = key
            l1, l2, l3 = self._gains
            b0u = self.input_gain * previous_effort
            # Prediction zbar = Phi z + Gamma b0 T_applied (ZOH of the integrator chain).
            p1 = z[0] + dt * z[1] + 0.5 * dt * dt * (z[2] + b0u)
            p2 = z[1] + dt * (z[2] + b0u)
            p3 = z[2]
            innovation = y - p1  # correction by this step's sample (current ESO)
            z1, z2, z3 = p1 + l1 * innovation, p2 + l2 * innovation, p3 + l3 * innovation
        self._fresh = False
        self._z = (z1, z2, z3)
        return (self._pd(setpoint, z1, z2) - z3) / self.input_gain  # T = (u0 - z3) / b0
