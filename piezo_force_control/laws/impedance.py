"""
The paper's force laws: desired impedance (eqs. 17-20) and robust impedance (eqs. 34-36).

Both map one sample to a control effort T (N) of the hysteresis-compensated plant
``m x'' + c x' + k x = T - F_e + d`` (paper eq. 32) and implement :class:`~.base.ForceLaw`.
Their parameter rows (:data:`PARAMS`) and the paper form's sliding-rate bound
(:func:`check_sliding_rate`) are declared here; :mod:`.registry` names the laws.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import math
from typing import Any, Protocol

from piezo_force_control.laws import sliding
from piezo_force_control.laws.base import keep, positive
from piezo_force_control.laws.sliding import robust_term, surface_for
from piezo_force_control.laws.stability import sliding_stability_limit
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.params.spec import p as _p, ParamSpec

PARAMS: tuple[ParamSpec, ...] = (
    _p('desired_mass', 0.01, 'kg', 'Desired impedance mass M_c (eq. 19)', low=0.0,
       low_open=True),
    _p('desired_damping', 8.0, 'N s/m', 'Desired impedance damping C_c (eq. 19)', low=0.0,
       low_open=True),
)
"""The desired impedance M_c (kg), C_c (N s/m) of :class:`ImpedanceLaw` (eqs. 19-20)."""


def check_sliding_rate(values: Mapping[str, Any], changed: frozenset[str]) -> None:
    """
    Reject a robust term the paper form's forward Euler makes diverge.

    Inside the boundary layer the sliding loop is linear with rate ``eta1 + eta2 / eps``;
    it must stay below :func:`~.stability.sliding_stability_limit` (``2 * control_rate``).
    """
    limit = sliding_stability_limit(1.0 / values['control_rate'])
    sliding.check_rate(values, changed, limit, f'2 * control_rate = {limit:g} 1/s (rate dt < 2)')


class ImpedanceLaw:
    """
    Desired impedance for an unknown environment (paper eqs. 17-20).

    ``T' = c x' + k x + F_e + m u`` with ``u = (F_d - F_e - C_c x') / M_c`` turns the
    disturbance-free plant into ``M_c x'' + C_c x' = F_d - F_e``, so that
    ``F_e / F_d = Z_e / (Z_r + Z_e)`` with ``Z_r = M_c s + C_c``: zero steady-state error in
    any environment ``Z_e = m_e s + c_e + k_e / s`` (eq. 23).

    Alone (``mode = impedance``) this is the paper's "simple external force control": it has no
    observer and no robust term, so any disturbance or model error shows in F_e. It is
    static: a switch to it is not bumpless (its first effort is T' of that sample).

    Parameters
    ----------
    model : ActuatorModel
        Identified m (kg), c (N s/m), k (N/m).
    desired_mass : float
        M_c (kg), > 0.
    desired_damping : float
        C_c (N s/m), > 0.

    """

    def __init__(self, model: ActuatorModel, desired_mass: float, desired_damping: float) -> None:
        self.model = model
        self.desired_mass = math.nan
        self.desired_damping = math.nan
        self.retune(desired_mass=desired_mass, desired_damping=desired_damping)

    @classmethod
    def from_params(cls, model: ActuatorModel, values: Mapping[str, Any]) -> ImpedanceLaw:
        """Build from the model and the ``force_controller`` values (:data:`PARAMS`)."""
        return cls(model, values['desired_mass'], values['desired_damping'])

    @property
    def gains(self) -> dict[str, Any]:
        """Return ``desired_mass`` (kg) and ``desired_damping`` (N s/m)."""
        return {'desired_mass': self.desired_mass, 'desired_damping': self.desired_damping}

    def retune(self, *, desired_mass: float | None = None,
               desired_damping: float | None = None) -> None:
        """Set M_c (kg) and C_c (N s/m), both > 0; None keeps a value."""
        mass = positive('desired_mass', keep(desired_mass, self.desired_mass))
        damping = positive('desired_damping', keep(desired_damping, self.desired_damping))
        self.desired_mass, self.desired_damping = mass, damping

    def set_model(self, model: ActuatorModel) -> None:
        """Use a new identified model (m, c, k) from the next step on."""
        self.model = model

    def desired_effort(self, measurement: Measurement, setpoint: float) -> float:
        """Return T' (N), paper eq. 34."""
        model = self.model
        u = (setpoint - measurement.force
             - self.desired_damping * measurement.velocity) / self.desired_mass  # eq. 19
        return (model.damping * measurement.velocity + model.stiffness * measurement.position
                + measurement.force + model.mass * u)  # eq. 17

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """Return ``T = T'``; the disturbance estimate is not used."""
        return self.desired_effort(measurement, setpoint)

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """Stateless: nothing to initialise (the switch is not bumpless)."""


class _DesiredEffort(Protocol):
    """The desired-dynamics part T' that the robust term wraps (eq. 17 or its 2-DOF form)."""

    @property
    def model(self) -> ActuatorModel:
        """Return the identified model."""

    @property
    def gains(self) -> dict[str, Any]:
        """Return its gains by their keyword names in :meth:`retune`."""

    @property
    def retune(self) -> Callable[..., None]:
        """Return the setter of its gains (keyword arguments, as :attr:`.base.ForceLaw.retune`)."""

    def set_model(self, model: ActuatorModel) -> None:
        """Use a new identified model."""

    def desired_effort(self, measurement: Measurement, setpoint: float) -> float:
        """Return T' (N)."""


class RobustImpedanceController:
    """
    Observer-based robust impedance force control (paper eqs. 34-36, sat instead of sgn).

    ::

        T   = T' - d_hat - eta1 S - eta2 sat(S / eps)          (eq. 34, Remark 2)
        S   = z2 + m x'                                          (eq. 35 with p2 = -m x')
        z2' = c x' + k x - T' + F_e  (+ T - T_applied, anti-windup)

    With the plant of eq. 32 this gives ``S' = T + d - T'`` and so
    ``S' + eta1 S + eta2 sat(S/eps) = -(d_hat - d)`` (eq. 14): the observer's estimation error
    is rejected by the sliding term, and the plant follows ``M_c x'' + C_c x' = F_d - F_e``
    (eq. 20). Inside the boundary layer the sliding loop is linear with rate
    ``eta1 + eta2 / eps`` (1/s); forward Euler keeps it stable while that rate times the control
    period stays below 2 (:func:`~piezo_force_control.laws.stability.sliding_stability_limit`).

    The term ``T - T_applied`` stops S from winding up while the amplifier saturates: S then
    measures the violation of the desired dynamics that the controller could have avoided.

    A new model mass m keeps S continuous: z2 is shifted by ``(m_old - m_new) x'`` of the
    last sample, so S of that sample is unchanged, as the observer keeps ``d_hat = z1 + L m x'``
    continuous. A hand-over (:meth:`start_from`) presets S so that the first effort equals
    the given one (:func:`~piezo_force_control.laws.sliding.surface_for`); S then decays at the
    sliding rate. Without a robust term (``eta1 = eta2 = 0``) S cannot absorb the difference
    and the first effort is ``T' - d_hat``.

    Parameters
    ----------
    impedance : ImpedanceLaw
        The desired-impedance law that gives T'.
    sliding_gain : float
        eta1 (1/s), >= 0.
    switching_gain : float
        eta2 (N), >= 0.
    boundary_layer : float
        eps (N s), > 0, the width of the saturation's linear zone.

    """

    def __init__(self, impedance: _DesiredEffort, sliding_gain: float, switching_gain: float,
                 boundary_layer: float) -> None:
        self.impedance = impedance
        self.sliding_gain = self.switching_gain = self.boundary_layer = math.nan
        self.retune(sliding_gain=sliding_gain, switching_gain=switching_gain,
                    boundary_layer=boundary_layer)
        self.reset()

    @classmethod
    def from_params(cls, model: ActuatorModel,
                    values: Mapping[str, Any]) -> RobustImpedanceController:
        """Build the paper's law (eq. 34 around :class:`ImpedanceLaw`) from the values."""
        return cls(ImpedanceLaw.from_params(model, values), values['sliding_gain'],
                   values['switching_gain'], values['boundary_layer'])

    @property
    def gains(self) -> dict[str, Any]:
        """
        Return the gains of T' (``impedance.gains``) and of eq. 34 by keyword.

        Eq. 34's are ``sliding_gain`` (1/s), ``switching_gain`` (N), ``boundary_layer`` (N s).
        """
        return {**self.impedance.gains, 'sliding_gain': self.sliding_gain,
                'switching_gain': self.switching_gain, 'boundary_layer': self.boundary_layer}

    def retune(self, *, sliding_gain: float | None = None, switching_gain: float | None = None,
               boundary_layer: float | None = None, **desired: Any) -> None:
        """
        Set eta1 (1/s) >= 0, eta2 (N) >= 0, eps (N s) > 0; None keeps a value.

        ``desired``: the gains of T' by their names in ``impedance.retune``. All are checked
        before any changes.
        """
        eta1 = positive('sliding_gain', keep(sliding_gain, self.sliding_gain), True)
        eta2 = positive('switching_gain', keep(switching_gain, self.switching_gain), True)
        eps = positive('boundary_layer', keep(boundary_layer, self.boundary_layer))
        if desired:
            self.impedance.retune(**desired)  # all or nothing, the last that can raise
        self.sliding_gain, self.switching_gain, self.boundary_layer = eta1, eta2, eps

    def set_model(self, model: ActuatorModel) -> None:
        """Use a new model for T' and S; S stays continuous (the class docstring)."""
        self.impedance.set_model(model)

    def reset(self) -> None:
        """Forget all state; the next step starts with S = 0."""
        self._z2 = 0.0
        self._mass = math.nan  # the m of the last S = z2 + m x'
        self._last: tuple[Measurement, float, float] | None = None  # (sample, T', T)
        self._take_over: float | None = None  # effort to continue from (start_from)
        self.sliding_surface = 0.0

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """Restart with S chosen so that the next effort equals ``effort`` (N)."""
        self.reset()
        self._take_over = effort

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """Return the robust control effort T (N) for this sample."""
        model = self.impedance.model
        mass = model.mass
        last = self._last
        desired = self.impedance.desired_effort(measurement, setpoint)
        gains = (self.sliding_gain, self.switching_gain, self.boundary_layer)
        if last is None:
            surface = 0.0
            if self._take_over is not None:  # bumpless: eq. 34 gives the effort handed over
                surface = surface_for(desired - disturbance_estimate - self._take_over, *gains)
            self._z2 = surface - mass * measurement.velocity
        else:
            sample, last_desired, commanded = last
            if mass != self._mass:
                # A new m: keep S of the last sample, z2 + m x', as it was.
                self._z2 += (self._mass - mass) * sample.velocity
            # eq. 35: z2' = c x' + k x - T' + F_e, plus the anti-windup term T - T_applied.
            self._z2 += dt * (model.residual_force(sample, last_desired)
                              + commanded - previous_effort)
        surface = self._z2 + mass * measurement.velocity  # eq. 35: S = z2 + m x'
        effort = desired - disturbance_estimate - robust_term(surface, *gains)  # eq. 34
        self._last = (measurement, desired, effort)
        self._mass = mass
        self._take_over = None
        self.sliding_surface = surface
        return effort
