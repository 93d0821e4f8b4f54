"""
Force control laws: robust impedance (paper eqs. 34-36), impedance only, and a PI baseline.

Every law maps one sample to a control effort T (N) of the hysteresis-compensated plant
``m x'' + c x' + k x = T - F_e + d`` (paper eq. 32). :class:`ForceController` chains the
selected law with the hysteresis compensator ``v = H^-1(T / k)`` (paper eq. 31) and feeds the
effort that was really applied (after the amplifier clamp) back for anti-windup.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any, Protocol

from piezo_force_control.adrc import ActiveDisturbanceRejectionController
from piezo_force_control.discrete_law import DiscreteRobustController
from piezo_force_control.hysteresis import from_params as hysteresis_from_params
from piezo_force_control.hysteresis import HysteresisCompensator
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.modes import MODES  # noqa: F401 (re-exported: the one list of modes)
from piezo_force_control.safety import SlewLimiter


def sat(value: float) -> float:
    """Return the unit saturation ``min(1, max(-1, value))`` (paper Remark 2)."""
    return 1.0 if value > 1.0 else (-1.0 if value < -1.0 else value)


def _positive(name: str, value: float, allow_zero: bool = False) -> float:
    if not math.isfinite(value) or value < 0.0 or (value == 0.0 and not allow_zero):
        raise ValueError(f'{name} = {value!r} must be finite and {">=" if allow_zero else ">"} 0')
    return float(value)


class ForceLaw(Protocol):
    """What :class:`ForceController` needs of a control law."""

    def reset(self) -> None:
        """Forget all state."""

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """
        Return the commanded effort T (N) for this sample.

        ``previous_effort`` is the effort really applied over the last period (after any
        clamp) and ``dt`` the time since the last sample (s); both are ignored on the first
        step after :meth:`reset`.
        """

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """Initialise the state so that the law takes over from ``effort`` (N) smoothly."""


class ImpedanceLaw:
    """
    Desired impedance for an unknown environment (paper eqs. 17-20).

    ``T' = c x' + k x + F_e + m u`` with ``u = (F_d - F_e - C_c x') / M_c`` turns the
    disturbance-free plant into ``M_c x'' + C_c x' = F_d - F_e``, so that
    ``F_e / F_d = Z_e / (Z_r + Z_e)`` with ``Z_r = M_c s + C_c``: zero steady-state error in
    any environment ``Z_e = m_e s + c_e + k_e / s`` (eq. 23).

    Alone (``mode = impedance``) this is the paper's "simple external force control": it has no
    observer and no robust term, so any disturbance or model error shows in F_e.

    Parameters
    ----------
    model : ActuatorModel
        Identified m (kg), c (N s/m), k (N/m).
    desired_mass : float
        M_c (kg), > 0.
    desired_damping : float
        C_c (N s/m), > 0.

    """

    GAINS = ('desired_mass', 'desired_damping')
    """Attributes that :meth:`ForceController.apply_params` may change at run time."""

    def __init__(self, model: ActuatorModel, desired_mass: float, desired_damping: float) -> None:
        self.model = model
        self.desired_mass = _positive('desired_mass', desired_mass)
        self.desired_damping = _positive('desired_damping', desired_damping)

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
        """Stateless: nothing to initialise."""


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
    period stays below 2 (:func:`sliding_stability_limit`).

    The term ``T - T_applied`` stops S from winding up while the amplifier saturates: S then
    measures the violation of the desired dynamics that the controller could have avoided.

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

    GAINS = ('sliding_gain', 'switching_gain', 'boundary_layer')
    """Attributes that :meth:`ForceController.apply_params` may change at run time."""

    def __init__(self, impedance: ImpedanceLaw, sliding_gain: float, switching_gain: float,
                 boundary_layer: float) -> None:
        self.impedance = impedance
        self.sliding_gain = _positive('sliding_gain', sliding_gain, allow_zero=True)
        self.switching_gain = _positive('switching_gain', switching_gain, allow_zero=True)
        self.boundary_layer = _positive('boundary_layer', boundary_layer)
        self.reset()

    def reset(self) -> None:
        """Forget all state; the next step starts with S = 0."""
        self._z2 = 0.0
        self._last: tuple[Measurement, float, float] | None = None  # (sample, T', T)
        self.sliding_surface = 0.0

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """Restart with S = 0 (the law is static apart from S)."""
        self.reset()

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """Return the robust control effort T (N) for this sample."""
        model = self.impedance.model
        last = self._last
        if last is None:
            self._z2 = -model.mass * measurement.velocity  # S = 0 at the start
        else:
            sample, desired, commanded = last
            # eq. 35: z2' = c x' + k x - T' + F_e, plus the anti-windup term T - T_applied.
            self._z2 += dt * (model.residual_force(sample, desired)
                              + commanded - previous_effort)
        surface = self._z2 + model.mass * measurement.velocity  # eq. 35: S = z2 + m x'
        desired = self.impedance.desired_effort(measurement, setpoint)
        effort = (desired - disturbance_estimate - self.sliding_gain * surface
                  - self.switching_gain * sat(surface / self.boundary_layer))  # eq. 34
        self._last = (measurement, desired, effort)
        self.sliding_surface = surface
        return effort


def sliding_stability_limit(period: float) -> float:
    """Return the largest linear sliding rate ``eta1 + eta2 / eps`` (1/s) for a period (s)."""
    return 2.0 / period


class PIForceController:
    """
    Proportional-integral force control with back-calculation anti-windup (the baseline).

    ::

        e = F_d - F_e
        T_cmd = Kp e + I,       T = clip(T_cmd, T_min, T_max)
        I'    = Ki e + Kb (T_applied - T_cmd)

    Kp is dimensionless (N of effort per N of force error), Ki and Kb are in 1/s. The
    integrator is advanced by forward Euler with the previous sample's values.

    Parameters
    ----------
    proportional_gain, integral_gain, antiwindup_gain : float
        Kp (-), Ki (1/s), Kb (1/s); all >= 0.
    output_min, output_max : float
        Output clamp on T (N).

    """

    GAINS = ('proportional_gain', 'integral_gain', 'antiwindup_gain', 'output_min', 'output_max')
    """Attributes that :meth:`ForceController.apply_params` may change at run time."""

    def __init__(self, proportional_gain: float, integral_gain: float,
                 antiwindup_gain: float, output_min: float = -math.inf,
                 output_max: float = math.inf) -> None:
        self.proportional_gain = _positive('pi.proportional_gain', proportional_gain, True)
        self.integral_gain = _positive('pi.integral_gain', integral_gain, True)
        self.antiwindup_gain = _positive('pi.antiwindup_gain', antiwindup_gain, True)
        if not output_min < output_max:
            raise ValueError(f'PI output clamp [{output_min}, {output_max}] N is empty')
        self.output_min = output_min
        self.output_max = output_max
        self.reset()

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
        """Return the clamped PI effort T (N); the disturbance estimate is not used."""
        error = setpoint - measurement.force
        if self._last is not None:
            last_error, last_command = self._last
            self.integral += dt * (self.integral_gain * last_error
                                   + self.antiwindup_gain * (previous_effort - last_command))
        command = self.proportional_gain * error + self.integral
        self._last = (error, command)
        return min(self.output_max, max(self.output_min, command))


@dataclass(frozen=True)
class Command:
    """
    What the controller sends to the amplifier for one period.

    Attributes
    ----------
    effort : float
        Control effort T (N) really applied: ``k H(v)`` of the identified model, after clamp.
    voltage : float
        Amplifier voltage v (V).
    clamped : bool
        True when the voltage hit an amplifier limit.
    slew_limited : bool
        True when the slew-rate limit held the voltage back.

    """

    effort: float
    voltage: float
    clamped: bool
    slew_limited: bool = False


class ForceController:
    """
    The selected force law followed by hysteresis compensation ``v = H^-1(T / k)``.

    Parameters
    ----------
    model : ActuatorModel
        Identified m, c, k.
    laws : dict[str, ForceLaw]
        One law per mode name in :data:`MODES`.
    compensator : HysteresisCompensator
        Inverse hysteresis with the amplifier's voltage limits.
    mode : str
        Initial mode.
    slew_rate : float
        Largest voltage slope (V/s) of the command; 0 (default) switches the limit off.

    Notes
    -----
    Every integrator sees the effort really applied, ``k H(v)`` of the voltage after the
    amplifier clamp and the slew limit: the sliding surface and the PI integrator through
    ``previous_effort``, the observer through :attr:`Command.effort`. None of them winds up
    while the command is limited.

    """

    def __init__(self, model: ActuatorModel, laws: dict[str, ForceLaw],
                 compensator: HysteresisCompensator, mode: str = 'proposed',
                 slew_rate: float = 0.0) -> None:
        missing = set(MODES) - set(laws)
        if missing:
            raise ValueError(f'ForceController needs a law for every mode; missing {missing}')
        self.model = model
        self.laws = laws
        self.compensator = compensator
        self.slew = SlewLimiter(slew_rate)
        self._mode = self._check_mode(mode)
        self.reset()

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> ForceController:
        """Build from the ``force_controller`` parameter set (see :mod:`.params`)."""
        model = ActuatorModel.from_params(values)
        impedance = ImpedanceLaw(model, values['desired_mass'], values['desired_damping'])
        compensator = HysteresisCompensator(hysteresis_from_params(values),
                                            values['voltage_min'], values['voltage_max'])
        laws: dict[str, ForceLaw] = {
            'proposed': RobustImpedanceController(impedance, values['sliding_gain'],
                                                  values['switching_gain'],
                                                  values['boundary_layer']),
            'impedance': impedance,
            'pi': PIForceController(values['pi.proportional_gain'], values['pi.integral_gain'],
                                    values['pi.antiwindup_gain']),
            'adrc': ActiveDisturbanceRejectionController(values['adrc.controller_bandwidth'],
                                                         values['adrc.observer_bandwidth'],
                                                         values['adrc.input_gain']),
            'proposed_discrete': DiscreteRobustController.from_params(values),
        }
        from piezo_force_control.two_dof import TwoDofController  # it builds on this module
        laws['proposed_2dof'] = TwoDofController.from_params(model, values)
        return cls(model, laws, compensator, values['mode'], values.get('slew_rate', 0.0))

    def apply_params(self, values: Mapping[str, Any]) -> None:
        """
        Take a new (validated) parameter set at run time, keeping the loop's state.

        Gains, the model and the slew rate change in place and act from the next step; a new
        hysteresis model replaces the compensator, restarted (demagnetised) at the voltage last
        sent; a new voltage range alone keeps the hysteresis state if that voltage lies inside
        it. All or nothing: everything is built (and so validated) first, and the
        changes that follow cannot fail, so an exception leaves the controller as it was.
        """
        impedance = self.laws['impedance']
        robust = self.laws['proposed']
        pi = self.laws['pi']
        assert isinstance(impedance, ImpedanceLaw)
        assert isinstance(robust, RobustImpedanceController)
        assert isinstance(pi, PIForceController)
        fresh = ForceController.from_params(values)  # validates everything before any change
        old = self.compensator
        new_compensator = fresh.compensator
        replace = (new_compensator.model != old.model
                   or new_compensator.voltage_min != old.voltage_min
                   or new_compensator.voltage_max != old.voltage_max)
        if replace:
            if (new_compensator.model == old.model
                    and new_compensator.voltage_min <= old.voltage <= new_compensator.voltage_max):
                # Only the range changed: keep the hysteresis memory of the stage.
                new_compensator.set_state(old.state)
            else:
                new_compensator.reset(old.voltage)  # clamps the voltage into the new range
        # From here on nothing can raise: plain assignments of values built above.
        self.model = impedance.model = fresh.model
        for law, new in ((impedance, fresh.laws['impedance']), (robust, fresh.laws['proposed']),
                         (pi, fresh.laws['pi']),
                         (self.laws['proposed_discrete'], fresh.laws['proposed_discrete'])):
            law.__dict__.update({key: value for key, value in vars(new).items()
                                 if key in law.GAINS})
        adrc = self.laws['adrc']
        adrc.__dict__.update({key: value for key, value in vars(fresh.laws['adrc']).items()
                              if key in ActiveDisturbanceRejectionController.GAINS})
        robust.impedance = impedance
        two_dof, fresh_two_dof = self.laws['proposed_2dof'], fresh.laws['proposed_2dof']
        for (part, names), (new_part, _) in zip(two_dof.gain_parts(),  # type: ignore[attr-defined]
                                                fresh_two_dof.gain_parts()):  # type: ignore
            part.__dict__.update({key: vars(new_part)[key] for key in names})
        two_dof.reference.model = fresh.model  # type: ignore[attr-defined]
        if replace:
            self.compensator = new_compensator
        self.slew = fresh.slew
        if fresh.mode != self._mode:
            self._mode = fresh.mode
            self._handover = True

    @staticmethod
    def _check_mode(mode: str) -> str:
        if mode not in MODES:
            raise ValueError(f'mode = {mode!r} must be one of {", ".join(MODES)}')
        return mode

    @property
    def mode(self) -> str:
        """Name of the active law; setting it hands over bumplessly at the next step."""
        return self._mode

    @mode.setter
    def mode(self, value: str) -> None:
        value = self._check_mode(value)
        if value != self._mode:
            self._mode = value
            self._handover = True

    @property
    def law(self) -> ForceLaw:
        """Return the active control law."""
        return self.laws[self._mode]

    def reset(self) -> None:
        """Forget all state (laws and hysteresis)."""
        for law in self.laws.values():
            law.reset()
        self.compensator.reset()
        self.last_effort: float | None = None
        self._handover = False

    def hand_over(self) -> None:
        """Let the active law take over bumplessly from the last effort at the next step."""
        self._handover = True

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             dt: float, law: ForceLaw | None = None) -> Command:
        """Return the amplifier command for this sample (``law``: instead of the mode's)."""
        if law is None:
            law = self.laws[self._mode]
        else:
            self._handover = False  # the mode's law takes over only when handed over again
        previous = self.last_effort
        if self._handover and previous is not None:
            law.start_from(previous, measurement, setpoint)
        self._handover = False
        effort = law.step(measurement, setpoint, disturbance_estimate,
                          0.0 if previous is None else previous, dt)
        stiffness = self.model.stiffness
        compensator = self.compensator
        limited = False
        if self.slew.enabled:
            # The limit acts on the clamped voltage; the forward state then advances with what
            # is really sent, so that the applied effort below is k H(v) of that voltage.
            wanted = compensator.peek_detailed(effort / stiffness)
            voltage, limited = self.slew.limit(compensator.voltage, wanted.voltage, dt)
            if limited:
                compensator.advance(voltage)
                compensator.clamped = wanted.clamped
        if not limited:
            voltage = compensator.command(effort / stiffness)  # eq. 31: v = H^-1(T / k)
        applied = stiffness * compensator.applied_displacement
        self.last_effort = applied
        return Command(applied, voltage, compensator.clamped, limited)

    def hold(self, voltage: float) -> Command:
        """
        Send a fixed voltage (the safe state): reset every law, keep the hysteresis state true.

        Every integrator of the laws (sliding surface, PI) is reset, so that control restarts
        from scratch at the next :meth:`step`; the compensator's forward state advances with
        ``voltage`` (clamped to the amplifier range), as the stage does, and the returned
        effort is the one this voltage applies. Not slew-limited.

        Parameters
        ----------
        voltage : float
            Voltage to send (V), finite.

        Returns
        -------
        Command
            The applied effort (N) and the voltage (V).

        """
        for law in self.laws.values():
            law.reset()
        self._handover = False
        compensator = self.compensator
        compensator.advance(voltage)
        applied = self.model.stiffness * compensator.applied_displacement
        self.last_effort = applied
        return Command(applied, compensator.voltage, compensator.clamped)
