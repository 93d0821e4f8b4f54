"""
The force controller: the selected law, then hysteresis compensation, amplifier and slew limit.

Every law (:mod:`.impedance`, :mod:`.adrc`, :mod:`.discrete_law`, :mod:`.two_dof`; one per
name of :data:`~piezo_force_control.laws.registry.MODES`, built by its registry entry) maps one
sample to a control effort T (N) of the hysteresis-compensated plant
``m x'' + c x' + k x = T - F_e + d`` (paper eq. 32).
:class:`ForceController` chains the selected law with the hysteresis compensator
``v = H^-1(T / k)`` (paper eq. 31) and feeds the effort that was really applied (after the
amplifier clamp) back for anti-windup. The law classes are re-exported here.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
import math
from typing import Any, cast, Protocol

from piezo_force_control.hysteresis import from_params as hysteresis_from_params
from piezo_force_control.hysteresis import HysteresisCompensator
from piezo_force_control.laws import registry
from piezo_force_control.laws.adrc import ActiveDisturbanceRejectionController  # noqa: F401
from piezo_force_control.laws.base import CatchesContact, ForceLaw, StepLaw
from piezo_force_control.laws.impedance import (ImpedanceLaw,  # noqa: F401 (re-exported)
                                                RobustImpedanceController)
from piezo_force_control.laws.pi import PIForceController  # noqa: F401 (re-exported)
from piezo_force_control.laws.registry import MODES  # noqa: F401 (re-exported)
from piezo_force_control.laws.slew import SlewLimiter
from piezo_force_control.laws.sliding import sat  # noqa: F401 (re-exported for callers)
from piezo_force_control.laws.two_dof import TwoDofController  # noqa: F401 (re-exported)
from piezo_force_control.model import ActuatorModel, Measurement


class Planner(Protocol):
    """A law that plans its commands for the periods after a step (mode ``proposed_discrete``)."""

    def plan(self, periods: int, applied: float,
             apply: Callable[[float], float] | None = None) -> list[float]:
        """Return the efforts (N) it plans (``DiscreteRobustController.plan``)."""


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
        Largest voltage slope (V/s) of the command; 0 switches the limit off.

    Notes
    -----
    Every integrator sees the effort really applied, ``k H(v)`` of the voltage after the
    amplifier clamp and the slew limit: the sliding surface and the PI integrator through
    ``previous_effort``, the observer through :attr:`Command.effort`. None of them winds up
    while the command is limited.

    """

    def __init__(self, model: ActuatorModel, laws: dict[str, ForceLaw],
                 compensator: HysteresisCompensator, mode: str, slew_rate: float) -> None:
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
        """
        Build from the validated ``force_controller`` parameter set (see :mod:`.params`).

        Every registered law (:mod:`.registry`) is built by its entry from the same model, so
        a mode switch finds its law ready.
        """
        model = ActuatorModel.from_params(values)
        compensator = HysteresisCompensator(hysteresis_from_params(values),
                                            values['voltage_min'], values['voltage_max'])
        laws = {law.name: law.build(model, values) for law in registry.entries()}
        return cls(model, laws, compensator, values['mode'], values['slew_rate'])

    def apply_params(self, values: Mapping[str, Any]) -> None:
        """
        Take a new (validated) parameter set at run time, keeping the loop's state.

        Gains, the model and the slew rate change in place and act from the next step; a new
        hysteresis model replaces the compensator, restarted (demagnetised) at the voltage last
        sent; a new voltage range alone keeps the hysteresis state if that voltage lies inside
        it. All or nothing: everything is built (and so validated) first, and the
        changes that follow cannot fail, so an exception leaves the controller as it was.
        """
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
        # From here on nothing can raise: each setter validates the values validated above.
        self.model = fresh.model
        for name, law in self.laws.items():
            law.set_model(fresh.model)
            law.retune(**fresh.laws[name].gains)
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
        """Name of the active law; setting it hands over at the next step (:meth:`hand_over`)."""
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
        self._planner: Planner | None = None  # the law of the last step
        self._period = 0.0

    def hand_over(self) -> None:
        """
        Let the active law take over from the last applied effort at the next step.

        Bumpless (the first effort equals the last applied one) for ``pi`` (integrator
        preset), ``adrc`` (f preset), and the robust laws ``proposed``, ``proposed_discrete``,
        ``proposed_2dof`` (S preset, :func:`~piezo_force_control.laws.sliding.surface_for`) while
        they have a robust term; ``impedance`` is static and starts at its own T'.
        """
        self._handover = True

    def catch_speed(self, margin: float, latency: float) -> float | None:
        """
        Return the active law's re-contact speed (m/s), or None if it has no object model.

        :meth:`~.base.CatchesContact.catch_speed` of the mode's law, with ``margin`` (N) and
        ``latency`` (s).
        """
        law = self.laws[self._mode]
        if not hasattr(law, 'catch_speed'):
            return None
        return cast(CatchesContact, law).catch_speed(margin, latency)

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             dt: float, law: StepLaw | None = None) -> Command:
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
        command = self._compensate(self.compensator, effort, dt)
        self.last_effort = command.effort
        self._planner = cast(Planner, law) if hasattr(law, 'plan') else None
        self._period = dt
        return command

    def _compensate(self, compensator: HysteresisCompensator, effort: float,
                    dt: float) -> Command:
        """Return the command for ``effort`` (N) through ``compensator``, slew-limited."""
        stiffness = self.model.stiffness
        limited = False
        voltage = math.nan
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
        return Command(applied, voltage, compensator.clamped, limited)

    def plan(self, periods: int) -> list[Command]:
        """
        Return the commands the law plans for the ``periods`` periods after the last step.

        Each is the law's planned effort (``plan`` of :mod:`.discrete_law`) through a fork
        of the compensator (clamp, slew limit, hysteresis state after the last command), so
        the voltages are the ones the amplifier would get in turn and this controller's
        state is unchanged. Empty when the law that ran has no plan (every law but
        ``proposed_discrete``), after :meth:`hold` or before the first step.
        """
        law = self._planner
        if law is None or periods <= 0 or self.last_effort is None:
            return []
        fork = self.compensator.fork()
        commands: list[Command] = []

        def apply(effort: float) -> float:
            commands.append(self._compensate(fork, effort, self._period))
            return commands[-1].effort

        law.plan(periods, self.last_effort, apply)
        return commands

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
        self._planner = None  # the safe state plans nothing
        compensator = self.compensator
        compensator.advance(voltage)
        applied = self.model.stiffness * compensator.applied_displacement
        self.last_effort = applied
        return Command(applied, compensator.voltage, compensator.clamped)
