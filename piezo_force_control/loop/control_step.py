"""
One control step of the force controller: estimate the state, pick the law, compute the command.

:class:`ControlStep` holds what acts on the actuator: the state estimator (the observer's own,
on the same inputs), the contact supervisor (approach, contact, loss, retract), the model
check that hands a failing model-based law over to its fallback, the stall watch (real time)
and the :class:`~piezo_force_control.laws.chain.ForceController` (law, hysteresis
compensation, amplifier and slew limit). It is told F_d and the disturbance estimate; which
step runs when, and what happens under a fault, is the loop's (:mod:`.control_loop`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import math
from typing import Any

from piezo_force_control.estimation.state import StateEstimator
from piezo_force_control.laws.chain import Command, ForceController
from piezo_force_control.loop.stall import StallWatch
from piezo_force_control.model import Measurement
from piezo_force_control.supervision.contact import ContactConfig, ContactSupervisor
from piezo_force_control.supervision.fallback import ModelCheck

Note = Callable[[str], None]
"""``note(text)``: report a changed setting (the model check's hand-over)."""
Trip = Callable[[str], object]
"""``trip(reason)``: latch a fault (a non-finite controller output)."""


class ControlStep:
    """
    The state estimate, the law in charge and the command of one step.

    Parameters
    ----------
    values : mapping
        The ``force_controller`` parameter set.
    lockstep : bool
        True: the plant waits for every command (no stalls to watch).
    note : callable
        Reports the model check's hand-over.
    trip : callable
        Latches a fault (a non-finite controller output).

    """

    def __init__(self, values: Mapping[str, Any], lockstep: bool, note: Note,
                 trip: Trip) -> None:
        self._note = note
        self._trip = trip
        self.controller = ForceController.from_params(values)
        # The same estimator as the observer's loop, on the same inputs (the estimator.*
        # parameters are shared).
        self.estimator = StateEstimator.from_params(values)
        self._last_force = math.nan   # F_{k-1} (N), the estimator's input
        self._last_effort = 0.0       # T_{k-1} (N), the estimator's input
        self.contact = ContactSupervisor(ContactConfig.from_params(values),
                                         self.controller.model,
                                         catch_speed=self.controller.catch_speed)
        self.model_check = ModelCheck.from_params(values)
        self.fallback = ''  # while the fallback law runs: why the model check failed
        self.stall = StallWatch(int(values['transport_delay']), not lockstep)

    def apply_params(self, values: Mapping[str, Any], changed: set[str]) -> None:
        """
        Take the rest of a validated parameter set (the controller's was taken already).

        Setting ``mode`` or a ``fallback.*`` parameter restarts the model check and gives the
        lead back to the mode; other changes keep a running fallback. A ``contact.enabled``
        change starts contact supervision anew (keeping the home position); other
        ``contact.*`` or ``model.*`` changes go on in the current phase.
        """
        if 'mode' in changed or any(name.startswith('fallback.') for name in changed):
            self.model_check = ModelCheck.from_params(values)  # the mode set again: it leads
            self.fallback = ''
        elif self.fallback:
            self.controller.mode = self.model_check.mode  # other parameters keep the fallback
        if any(name.startswith(('contact.', 'model.')) for name in changed):
            contact = ContactConfig.from_params(values)
            if contact.enabled == self.contact.config.enabled:
                self.contact.configure(contact, self.controller.model)  # the phase goes on
            else:
                self.contact = ContactSupervisor(contact, self.controller.model,
                                                 self.contact.home,
                                                 self.controller.catch_speed)

    def estimate(self, position: float, velocity: float, force: float, dt: float,
                 applied: float) -> tuple[float, float]:
        """
        Return the estimated (x, x') (m, m/s) of a sample; ``dt`` (s) since the one before.

        ``position`` and ``velocity`` are the measured ones, ``force`` (N) the sample's,
        ``applied`` (N) the effort the stage reports applying from it on (NaN: none).
        """
        state = self.estimator.step(position, self._last_force, self._last_effort, dt,
                                    velocity, applied)
        self._last_force = force
        return state

    def sent(self, effort: float) -> None:
        """Note the effort (N) of the answer just sent to a step (estimator, stall watch)."""
        self.stall.sent(effort)
        self._last_effort = effort

    def control(self, measurement: Measurement, setpoint: float, estimate: float, dt: float,
                safe_voltage: float) -> Command:
        """
        Return the command for ``measurement`` at F_d = ``setpoint`` (N) and d_hat (N).

        A non-finite controller output latches the fault (``trip``) and gives the safe
        command at ``safe_voltage`` (V).
        """
        contact = self.contact
        if contact.update(measurement, setpoint, dt):
            self.controller.hand_over()  # contact detected: the force law takes over
        if self.stall.stalled(measurement.applied_effort):
            # The law restarts from what the stage applies (bumpless), so it does not wind up.
            self.controller.last_effort = measurement.applied_effort
            self.controller.hand_over()
        law = contact.servo if contact.servo_active else None
        check = self.model_check
        if law is None and check.enabled and not self.fallback:
            reason = check.update(estimate)
            if reason is not None:  # the model failed: the fallback law takes over
                mode = self.controller.mode
                self.controller.mode = check.mode  # bumpless, from this step
                self.fallback = reason
                self._note(f'{reason}: {check.mode} takes over from {mode} until mode is set '
                           'again')
        try:
            command = self.controller.step(measurement, setpoint, estimate, dt, law)
        except ValueError as error:  # the compensator refuses a non-finite effort
            self._trip(f'controller output not finite ({error})')
            return self.hold(safe_voltage)
        if not (math.isfinite(command.voltage) and math.isfinite(command.effort)):
            self._trip(f'controller output not finite (voltage {command.voltage!r} V, '
                       f'effort {command.effort!r} N)')
            return self.hold(safe_voltage)
        return command

    def hold(self, safe_voltage: float) -> Command:
        """Return the safe command at ``safe_voltage`` (V); every integrator is reset."""
        self.contact.restart()
        return self.controller.hold(safe_voltage)

    def plan(self, periods: int) -> list[Command]:
        """Return the law's commands for the ``periods`` after the last step (may be empty)."""
        return self.controller.plan(periods)

    def contact_state(self) -> dict[str, str]:
        """Return the contact phase and counts (``/diagnostics``)."""
        contact = self.contact
        return {
            'contact_phase': (contact.phase or 'starting') if contact.config.enabled else 'off',
            'contacts': str(contact.contacts),
            'contact_losses': str(contact.losses),
        }

    def law_state(self) -> dict[str, str]:
        """Return the law in charge and the model check's state (``/diagnostics``)."""
        return {
            'law': self.controller.mode,
            'fallback': self.fallback or ('watching' if self.model_check.enabled else 'off'),
        }
