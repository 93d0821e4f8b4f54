"""
The force controller's loop logic: step matching, safety and the law, fed stamped inputs.

ROS-free. :class:`ControlLoop` takes every input the ``force_controller`` node receives as
(value, stamp, time) and returns the commands to send; the node only converts messages, and the
offline runner and the fault tests drive the very same object with a simulated clock. So what
the node does under a fault is what the offline tests show.

One lockstep step k (stamps in ns, :mod:`piezo_force_control.loop.protocol`):

* the step needs ``force`` and ``joint_states`` stamped t_k, and the observer's
  :class:`~piezo_force_control.estimation.observer.EstimateTerms` stamped t_{k-1} (the step
  answered before; the first step after start-up needs none: ``d_hat = 0`` there);
* a latched controller waits for the same inputs, except a stale one (a dead publisher: no
  new value for longer than the watchdog timeout): the safe voltage never waits for that;
* a re-sent step (force stamped with the step answered last) is answered again with the same
  command, or the safe one if a fault latched since; nothing is integrated twice; a re-sent
  step still waiting for its estimate gets the previous answer again (the observer may have
  missed it, and then cannot send the estimate the step waits for);
* duplicates and late messages are dropped and counted.

Real time: a step runs on every complete sample with the newest estimate terms; until every
input has arrived once the controller answers with the safe voltage.

The parts, one job each: :mod:`.timing` (lockstep and real time as policies), :mod:`.guard`
(the safety layer and when silence is judged), :class:`~.protocol.StepBook` and :mod:`.terms`
(which inputs belong to which step), :mod:`.setpoint` (F_d), :mod:`.control_step` (estimate,
law, command) and :mod:`.diagnostics` (the reporting window). This module wires them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any

from piezo_force_control.estimation.observer import EstimateTerms
from piezo_force_control.laws.chain import Command, ForceController
from piezo_force_control.loop import timing
from piezo_force_control.loop.control_step import ControlStep
from piezo_force_control.loop.diagnostics import LoopReport, Notify, report_values, Window
from piezo_force_control.loop.guard import ESTIMATE, InputGuard, SAMPLE_PARTS
from piezo_force_control.loop.profiles import Profile
from piezo_force_control.loop.protocol import Arrival, StepBook
from piezo_force_control.loop.setpoint import SetpointSource
from piezo_force_control.loop.terms import TermsBook
from piezo_force_control.model import Measurement
from piezo_force_control.supervision.contact import ContactSupervisor
from piezo_force_control.supervision.safety import SafetyConfig, SafetySupervisor, SETPOINT
from piezo_force_control.supervision.status import Status, summarize


@dataclass(frozen=True)
class Answer:
    """
    The controller's answer to one step.

    Attributes
    ----------
    stamp : int
        Stamp (ns) of the step it answers.
    command : Command
        Voltage (V) and applied effort (N).
    estimate : float
        Disturbance estimate d_hat (N) the step used (0 in the safe state).

    """

    stamp: int
    command: Command
    estimate: float


class ControlLoop:
    """
    The ``force_controller``'s step logic (see the module docstring).

    Parameters
    ----------
    values : mapping
        The ``force_controller`` parameter set (:mod:`piezo_force_control.params`).
    notify : callable, optional
        Called with ``(level, text)`` when a fault latches or an input is ignored.

    """

    def __init__(self, values: Mapping[str, Any], notify: Notify | None = None) -> None:
        self._notify = notify or (lambda level, text: None)
        self.timing = timing.from_params(values)
        self.lockstep: bool = self.timing.lockstep
        self.period: float = 1.0 / float(values['control_rate'])  # s
        self.step = ControlStep(values, self.lockstep, self.note, self._trip_now)
        self.guard = InputGuard(values, self.timing)
        self.source = SetpointSource(values)
        self.plan_periods = self.timing.plan_periods(values)
        self.book = StepBook(SAMPLE_PARTS)
        self.terms = TermsBook(self.step.controller.model, self.period)
        self.report = LoopReport(self._notify)
        self.last: Answer | None = None

    # -- the parts, as the node and the tests read them ----------------------------------

    @property
    def safety(self) -> SafetySupervisor:
        """Return the safety layer (force limit, watchdog, latch)."""
        return self.guard.safety

    @property
    def controller(self) -> ForceController:
        """Return the :class:`~piezo_force_control.laws.chain.ForceController`."""
        return self.step.controller

    @property
    def contact(self) -> ContactSupervisor:
        """Return the :class:`~piezo_force_control.supervision.contact.ContactSupervisor`."""
        return self.step.contact

    @property
    def fallback(self) -> str:
        """Return why the model check handed over to the fallback law ('' while the mode leads)."""
        return self.step.fallback

    @fallback.setter
    def fallback(self, reason: str) -> None:
        self.step.fallback = reason

    @property
    def setpoint(self) -> float:
        """Return F_d (N) in use: the parameter's or message's, or the profile's last value."""
        return self.source.setpoint

    @setpoint.setter
    def setpoint(self, value: float) -> None:
        self.source.setpoint = value

    @property
    def profile(self) -> Profile | None:
        """Return the running setpoint profile, or None."""
        return self.source.profile

    @property
    def window(self) -> Window:
        """Return the counts of the current ``/diagnostics`` window."""
        return self.report.window

    @property
    def notes(self) -> list[str]:
        """Return the notes of the current ``/diagnostics`` window."""
        return self.report.notes

    # -- parameters and setpoint ---------------------------------------------------------

    def apply_params(self, values: Mapping[str, Any], changed: set[str]) -> None:
        """Take a validated parameter set; a set that cannot be applied latches the fault."""
        try:
            config = SafetyConfig.from_params(values)
            self.controller.apply_params(values)
        except ValueError as error:
            self.trip(f'parameter set could not be applied: {error}', math.nan)
            return
        self.safety.apply(config)
        self.plan_periods = self.timing.plan_periods(values)
        self.step.apply_params(values, changed)
        self.source.apply(values, changed, config.force_limit, self.note)
        if any(name.startswith('model.') for name in changed):
            self.terms.set_model(self.controller.model)

    def on_setpoint(self, value: float, now: float) -> list[Answer]:
        """
        Take a ``force_setpoint`` message (N) received at ``now`` (s).

        A non-finite value or one not below ``force_limit`` is ignored with a warning (a
        note on ``/diagnostics``): the setpoint in use, or the running profile, holds.
        """
        self.guard.awake(now)
        if self.source.ignore_not_finite(value, self.note):
            return []
        if self.safety.observe(SETPOINT, value, now) is not None:
            return self._tripped(self.safety.reason)
        self.source.take(value, self.safety.config.force_limit, self.note)
        return []

    def profile_setpoint(self, stamp: int) -> float:
        """Return F_d (N) of the step stamped ``stamp`` (ns): the profile's, or the held one."""
        return self.source.at(stamp)

    def note(self, text: str) -> None:
        """Report an ignored input or a changed setting in this diagnostics window."""
        self.report.note(text)

    # -- inputs --------------------------------------------------------------------------

    def end_of_run(self, stamp: int, now: float) -> None:
        """Note that the stage ended the run after its sample stamped ``stamp`` (ns)."""
        self.guard.end_of_run(stamp, now)

    def on_force(self, stamp: int, force: float, now: float) -> list[Answer]:
        """Take the ``force`` (N) of the sample stamped ``stamp`` (ns), received at ``now``."""
        self.guard.awake(now)
        self.guard.sample_came(stamp, now)
        answers = self._observe('force', force, stamp, now)
        arrival = self.book.put('force', stamp, force)
        if arrival is Arrival.ANSWERED and self.last is not None:
            # The plant re-sent the step: the same answer, or the safe one if latched since.
            command = self._hold() if self.safety.latched else self.last.command
            return answers + [self._send(stamp, command, self.last.estimate)]
        if arrival is Arrival.DUPLICATE and self.last is not None:
            # The plant re-sent a step this loop is still waiting on (for the observer's
            # terms): the answer to the step before again, in case the observer never got it
            # (then it cannot send those terms). The plant drops it as already applied.
            return answers + [self.last] + self._try(now)
        return answers + self._try(now)

    def on_state(self, stamp: int, position: float, velocity: float,
                 now: float, applied: float = math.nan) -> list[Answer]:
        """
        Take position (m) and velocity (m/s) of the sample stamped ``stamp`` (ns).

        ``applied`` (N): the effort the stage reports it applies from this sample on (NaN:
        none; :meth:`piezo_force_control.zoh.EffortDelay.applies_next`).
        """
        self.guard.awake(now)
        self.guard.sample_came(stamp, now)
        answers = self._observe('position', position, stamp, now)
        if self.guard.velocity_measured:
            answers += self._observe('velocity', velocity, stamp, now)
        self.book.put('state', stamp, (position, velocity, applied))
        return answers + self._try(now)

    def on_terms(self, stamp: int, terms: EstimateTerms, now: float) -> list[Answer]:
        """Take the observer's terms computed from the step stamped ``stamp`` (ns)."""
        self.guard.awake(now)
        finite = math.isfinite(terms.offset) and math.isfinite(terms.velocity_gain)
        answers = self._observe(ESTIMATE, terms.offset if finite else math.nan, stamp, now)
        self.terms.put(stamp, terms, self.book.answered)
        return answers + self._try(now)

    def judging(self, now: float) -> bool:
        """Return whether the watchdog judges silence at ``now`` (s) (:mod:`.guard`)."""
        return self.guard.judging(now)

    def _observe(self, name: str, value: float, stamp: int, now: float) -> list[Answer]:
        if self.guard.observe(name, value, stamp, now):
            return self._tripped(self.safety.reason)
        return []

    # -- the step ------------------------------------------------------------------------

    def _try(self, now: float) -> list[Answer]:
        """Run the newest complete step if its inputs are there."""
        needs_estimate, parts = self.guard.required(now)
        stamp = self.book.complete(parts)
        if stamp is None:
            return []
        previous = self.book.answered
        terms = self.terms.of(previous)
        if self.lockstep and terms is None and previous is not None and needs_estimate:
            return []  # this step's estimate is still on its way
        inputs = self.book.take(stamp)
        self.terms.drop_before(stamp)
        dt = self.timing.period(stamp, previous, self.period)
        force = inputs['force']
        state = inputs.get('state')
        applied = math.nan
        if state is not None:  # every step the observer's loop takes too: same estimates
            applied = state[2]
            state = self.step.estimate(state[0], state[1], force, dt, applied)
            if not self.lockstep and previous is not None:
                self.terms.sample_after(previous, stamp, Measurement(*state, force, applied))
        if terms is None and not self.lockstep:
            terms = self.terms.held()  # with this sample's estimates known
        answer = self._answer(stamp, force, state, terms, dt, now, applied)
        self.step.sent(answer.command.effort)
        return [answer]

    def _answer(self, stamp: int, force: float, state: tuple[float, float] | None,
                terms: EstimateTerms | None, dt: float, now: float, applied: float) -> Answer:
        safety = self.safety
        if not safety.latched and not self.lockstep and (terms is None or not safety.armed):
            # Real-time start-up: no control before every input has arrived once.
            return self._send(stamp, self._hold(), 0.0)
        if not safety.latched and safety.check_step(now, self.judging(now)) is not None:
            self._notify('error', self.guard.latched_text())
        if safety.latched or state is None:
            return self._send(stamp, self._hold(), 0.0)
        position, velocity = state
        estimate = 0.0 if terms is None else terms.at(velocity)
        self.source.setpoint = self.source.at(stamp)
        command = self.step.control(Measurement(position, velocity, force, applied),
                                    self.source.setpoint, estimate, dt,
                                    self.safety.config.safe_voltage)
        return self._send(stamp, command, estimate)

    def plan(self) -> list[Command]:
        """
        Return the plan of the last answer: the law's commands for the periods after it.

        Real time with ``plan_periods`` > 0, right after the answer was sent (the node sends
        the command first, so the plan costs the answer nothing); empty in lockstep, after a
        safe answer and for a law that does not plan
        (:meth:`~piezo_force_control.laws.chain.ForceController.plan`).
        """
        if not self.plan_periods or self.safety.latched:
            return []
        return self.step.plan(self.plan_periods)

    def retract(self) -> str:
        """Back away to the first position out of contact (:mod:`.contact`); say what happens."""
        return self.contact.retract()

    def approach(self) -> str:
        """Start a new approach after a retract; return what happens."""
        return self.contact.approach()

    def task_state(self) -> dict[str, str]:
        """Return the task state for ``/diagnostics``: contact phase and counts, profile."""
        source = self.source
        profile = 'off' if source.profile is None else (
            'waiting' if source.profile_start is None else 'playing')
        return {**self.step.contact_state(), 'profile': profile, **self.step.law_state()}

    def status(self) -> Status:
        """Return the safety level and message of the current ``/diagnostics`` window."""
        window = self.window
        return summarize(self.safety, window.steps, window.clamped, window.slew_limited,
                         self.notes)

    def diagnostic_values(self, now: float) -> dict[str, str]:
        """Return the key-values of a ``/diagnostics`` report at ``now`` (s)."""
        last = self.last
        return report_values(self.safety, None if last is None else last.command.voltage,
                             self.book.counts, self.report, self.controller.mode,
                             self.setpoint, self.task_state(), now)

    def _hold(self) -> Command:
        """Return the safe command; every integrator is reset (ForceController.hold)."""
        return self.step.hold(self.safety.config.safe_voltage)

    def _send(self, stamp: int, command: Command, estimate: float) -> Answer:
        answer = Answer(stamp, command, estimate)
        self.last = answer
        self.report.count(command)
        return answer

    # -- faults --------------------------------------------------------------------------

    def trip(self, reason: str, now: float) -> list[Answer]:
        """Latch the fault with ``reason`` (unless latched) and return what to send now."""
        if self.safety.trip(reason, now) is None:
            return []
        return self._tripped(reason)

    def _trip_now(self, reason: str) -> None:
        """Latch the fault of a non-finite controller output (:class:`ControlStep`)."""
        self.trip(reason, math.nan)

    def _tripped(self, reason: str) -> list[Answer]:
        self._notify('error', self.guard.latched_text())
        if self.lockstep:
            return []  # the pending step is answered safe once its inputs are in
        return [self._send(self.book.answered or 0, self._hold(), 0.0)]

    def on_tick(self, now: float) -> list[Answer]:
        """Check the watchdog at ``now`` (s); answer a step waiting for a dead input."""
        self.guard.awake(now)
        if self.judging(now) and self.safety.check_watchdog(now) is not None:
            answers = self._tripped(self.safety.reason)
            return answers + (self._try(now) if self.lockstep else [])
        if self.lockstep and self.safety.latched:
            return self._try(now)
        return []

    def keep_safe(self) -> list[Answer]:
        """Real time: the safe command again while latched and no input comes."""
        if self.lockstep or not self.safety.latched:
            return []
        return [self._send(self.book.answered or 0, self._hold(), 0.0)]

    def reset_fault(self, now: float) -> tuple[bool, str]:
        """Clear the latched fault if no unsafe condition holds at ``now`` (s)."""
        return self.safety.reset(now)
