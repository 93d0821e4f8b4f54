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

The watchdog (:class:`~piezo_force_control.supervision.safety.Watchdog`, the rule) judges whether
each input keeps arriving: ``now``, in both modes, is the receipt time on the caller's monotonic
wall clock (simulated time stops with a lockstep loop), and an input is stale when no value
with a newer stamp has been received for longer than the timeout; how old a stamp is when it
arrives does not count. In real time the loop also notes its own gaps: when two of its
calls are more than two watchdog ticks apart (this process did not run), no input is found
stale for half a tick after it resumes, so that the messages queued meanwhile are taken
before their silence is judged (:meth:`ControlLoop.judging`). When the stage ends the run
(:meth:`ControlLoop.end_of_run`, topic ``end_of_run``) its silence is no fault: the watchdog
rests until a sample newer than the run's last one comes, or samples keep coming for longer
than the watchdog timeout after the notice (a new run restarted from t = 0 in lockstep).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
import math
from typing import Any

from piezo_force_control.estimation.observer import EstimateTerms
from piezo_force_control.estimation.observer_zoh import continue_terms
from piezo_force_control.estimation.state import StateEstimator
from piezo_force_control.laws.chain import Command, ForceController
from piezo_force_control.loop.profiles import from_params as profile_from_params
from piezo_force_control.loop.profiles import Profile
from piezo_force_control.loop.protocol import Arrival, StepBook
from piezo_force_control.model import Measurement
from piezo_force_control.supervision.contact import ContactConfig, ContactSupervisor
from piezo_force_control.supervision.fallback import ModelCheck
from piezo_force_control.supervision.safety import (SafetyConfig, SafetySupervisor, SETPOINT,
                                                    watchdog_tick, WATCHED)
from piezo_force_control.zoh import ZohDesign

SAMPLE = ('force', 'state')
"""The two messages of a sample (``force`` and ``joint_states``), in the step book."""
STALL_PERIODS = 10
"""Real time: periods in a row the stage holds an older command before the law is restarted
from the effort it applies (a stall, not misses: 40 % random misses give 10 in a row once in
10^4 periods)."""
HELD_VELOCITIES = 1000
"""Real time: how many recent samples' velocity estimates are kept for late terms."""
_SAMPLE = frozenset(SAMPLE)
_FORCE = frozenset(('force',))
ESTIMATE = 'disturbance'
"""The observer's input as the safety layer names it."""
FAULT_MARK = 'fault latched: '
"""Start of the log line of a latching fault (``bringup`` reads it from the log)."""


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


@dataclass
class Window:
    """Counts of one reporting window of ``/diagnostics``."""

    steps: int = 0
    clamped: int = 0
    slew_limited: int = 0


Notify = Callable[[str, str], None]
"""``notify(level, text)``: level ``'error'`` (a fault latched) or ``'warning'``."""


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
        self.lockstep: bool = bool(values['lockstep'])
        self.period: float = 1.0 / float(values['control_rate'])  # s
        self.controller = ForceController.from_params(values)
        # The same estimator as the observer's loop, on the same inputs (the estimator.*
        # parameters are shared); a velocity is watched only where the stage measures one.
        self.estimator = StateEstimator.from_params(values)
        self.velocity_measured = values['estimator.kind'] == 'measured'
        watched = WATCHED if self.velocity_measured else tuple(
            name for name in WATCHED if name != 'velocity')
        self.safety = SafetySupervisor(SafetyConfig.from_params(values), watched)
        self._last_force = math.nan   # F_{k-1} (N), the estimator's input
        self._last_effort = 0.0       # T_{k-1} (N), the estimator's input
        self.setpoint: float = float(values['force_setpoint'])
        self.profile: Profile | None = profile_from_params(values)
        self.profile_start: int | None = None  # stamp (ns) of the profile's t = 0
        self.contact = ContactSupervisor(ContactConfig.from_params(values),
                                         self.controller.model)
        self.model_check = ModelCheck.from_params(values)
        # Real time: efforts of the last transport_delay answers, and held periods in a row.
        self._efforts: deque[float] = deque(maxlen=max(1, int(values['transport_delay'])))
        self._holds = 0
        self.plan_periods = 0 if self.lockstep else int(values['plan_periods'])
        self.fallback = ''  # while the fallback law runs: why the model check failed
        self.book = StepBook(SAMPLE)
        self.window = Window()
        self.notes: list[str] = []
        self.last: Answer | None = None
        self._terms: dict[int, EstimateTerms] = {}
        self._newest_terms: EstimateTerms | None = None
        self._newest_stamp = -1  # ns: the step the newest terms integrated
        # real time: answered stamp -> (stamp, estimates) of the sample after it
        self._after: dict[int, tuple[int, Measurement]] = {}
        self._zoh = ZohDesign(self.controller.model, self.period)  # to continue late terms
        self._continued: tuple[int, EstimateTerms] | None = None  # (step stamp, its terms)
        self._notify = notify or (lambda level, text: None)
        self._called: float | None = None  # real time: wall time (s) of the latest call
        self._woke = -math.inf  # real time: when this loop last resumed after its own gap
        self._ended: tuple[int, float] | None = None  # the run's last stamp, notice time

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
        self.plan_periods = 0 if self.lockstep else int(values['plan_periods'])
        if 'mode' in changed or any(name.startswith('fallback.') for name in changed):
            self.model_check = ModelCheck.from_params(values)  # the mode set again: it leads
            self.fallback = ''
        elif self.fallback:
            self.controller.mode = self.model_check.mode  # other parameters keep the fallback
        profile = profile_from_params(values)  # validated: params.cross_check
        if profile != self.profile:  # a new profile restarts at the next step (the same,
            self.profile = profile   # set again as a load of a dump does, plays on)
            self.profile_start = None
        if any(name.startswith('model.') for name in changed):
            self._zoh = ZohDesign(self.controller.model, self.period)
        if any(name.startswith(('contact.', 'model.')) for name in changed):
            contact = ContactConfig.from_params(values)
            if contact.enabled == self.contact.config.enabled:
                self.contact.configure(contact, self.controller.model)  # the phase goes on
            else:
                self.contact = ContactSupervisor(contact, self.controller.model,
                                                 self.contact.home)
        if 'force_setpoint' in changed or not self.setpoint < config.force_limit:
            if 'force_setpoint' not in changed:
                self.note(f'force_setpoint {self.setpoint:g} N is not below the new '
                          f'force_limit {config.force_limit:g} N: back to the parameter '
                          f'force_setpoint {values["force_setpoint"]:g} N')
            self.setpoint = float(values['force_setpoint'])

    def on_setpoint(self, value: float, now: float) -> list[Answer]:
        """
        Take a ``force_setpoint`` message (N) received at ``now`` (s).

        A non-finite value or one not below ``force_limit`` is ignored with a warning (a
        note on ``/diagnostics``): the setpoint in use, or the running profile, holds.
        """
        self._awake(now)
        if not math.isfinite(value):
            self.note(f'force_setpoint message {value!r} ignored: not finite (holding '
                      f'{self.setpoint:g} N)')
            return []
        if self.safety.observe(SETPOINT, value, now) is not None:
            return self._tripped(self.safety.reason)
        limit = self.safety.config.force_limit
        if not value < limit:
            self.note(f'force_setpoint message {value:g} N ignored: not below force_limit '
                      f'{limit:g} N (holding {self.setpoint:g} N)')
            return []
        if self.profile is not None:
            self.note(f'force_setpoint message {value:g} N ends the setpoint profile')
            self.profile = None
        self.setpoint = value
        return []

    def profile_setpoint(self, stamp: int) -> float:
        """Return F_d (N) of the step stamped ``stamp`` (ns): the profile's, or the held one."""
        if self.profile is None:
            return self.setpoint
        if self.profile_start is None:
            self.profile_start = stamp
        return self.profile((stamp - self.profile_start) * 1e-9)

    def note(self, text: str) -> None:
        """Report an ignored input or a changed setting in this diagnostics window."""
        if text not in self.notes and len(self.notes) < 3:
            self.notes.append(text)
        self._notify('warning', text)

    # -- inputs --------------------------------------------------------------------------

    def end_of_run(self, stamp: int, now: float) -> None:
        """Note that the stage ended the run after its sample stamped ``stamp`` (ns)."""
        self._ended = (stamp, now)

    def _sample_came(self, stamp: int, now: float) -> None:
        if self._ended is not None:
            last, noticed = self._ended
            if stamp > last or now - noticed > self.safety.config.watchdog_timeout:
                self._ended = None  # a new run

    def on_force(self, stamp: int, force: float, now: float) -> list[Answer]:
        """Take the ``force`` (N) of the sample stamped ``stamp`` (ns), received at ``now``."""
        self._awake(now)
        self._sample_came(stamp, now)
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
        self._awake(now)
        self._sample_came(stamp, now)
        answers = self._observe('position', position, stamp, now)
        if self.velocity_measured:
            answers += self._observe('velocity', velocity, stamp, now)
        self.book.put('state', stamp, (position, velocity, applied))
        return answers + self._try(now)

    def on_terms(self, stamp: int, terms: EstimateTerms, now: float) -> list[Answer]:
        """Take the observer's terms computed from the step stamped ``stamp`` (ns)."""
        self._awake(now)
        finite = math.isfinite(terms.offset) and math.isfinite(terms.velocity_gain)
        answers = self._observe(ESTIMATE, terms.offset if finite else math.nan, stamp, now)
        answered = self.book.answered
        if answered is None or stamp >= answered:
            self._terms[stamp] = terms
            if self._newest_terms is None or finite:
                self._newest_terms, self._newest_stamp = terms, stamp
                for old in [s for s in self._after if s < stamp]:
                    del self._after[old]
            for old in [s for s in self._terms if answered is not None and s < answered]:
                del self._terms[old]
        return answers + self._try(now)

    def _awake(self, now: float) -> None:
        if self.lockstep:
            return
        if self._called is not None and now - self._called > 2.0 * self._tick():
            self._woke = now  # this process itself did not run in between
        self._called = now

    def _tick(self) -> float:
        return watchdog_tick(self.safety.config.watchdog_timeout)

    def judging(self, now: float) -> bool:
        """
        Return whether the watchdog judges silence at ``now`` (s).

        Not after the stage ended the run (:meth:`end_of_run`). Otherwise always in lockstep;
        in real time not for half a watchdog tick (s) after the loop resumes from a gap of its
        own of more than two ticks between calls: the inputs queued during it are taken
        first, so a stall of this process is not read as theirs.
        """
        if self._ended is not None:
            return False
        return self.lockstep or now - self._woke >= 0.5 * self._tick()

    def _observe(self, name: str, value: float, stamp: int, now: float) -> list[Answer]:
        # Lockstep: a re-sent step (same stamp) is the plant's sign of life while the loop
        # waits for one input; judged by stamp, the inputs that keep coming would count as
        # stale instead of the one that stopped. Real time: only a newer stamp is news.
        stamp = None if self.lockstep else stamp
        if self.safety.observe(name, value, now, stamp) is not None:
            return self._tripped(self.safety.reason)
        return []

    # -- the step ------------------------------------------------------------------------

    def _required(self, now: float) -> tuple[bool, frozenset[str]]:
        """Return whether the step needs the estimate, and which sample parts it needs."""
        if not self.safety.latched:
            return True, _SAMPLE
        watchdog = self.safety.watchdog
        ages = watchdog.ages(now)
        fresh = {name: ages[name] <= watchdog.timeout for name in ages}
        parts = _SAMPLE if fresh['position'] and fresh.get('velocity', True) else _FORCE
        return fresh[ESTIMATE], parts

    def _try(self, now: float) -> list[Answer]:
        """Run the newest complete step if its inputs are there."""
        needs_estimate, parts = self._required(now)
        stamp = self.book.complete(parts)
        if stamp is None:
            return []
        previous = self.book.answered
        terms: EstimateTerms | None
        if self.lockstep:
            terms = None if previous is None else self._terms.get(previous)
            if terms is None and previous is not None and needs_estimate:
                return []  # this step's estimate is still on its way
        else:
            terms = None if previous is None else self._terms.get(previous)
        inputs = self.book.take(stamp)
        for old in [s for s in self._terms if s < stamp]:
            del self._terms[old]
        dt = self.period
        if not self.lockstep and previous is not None:
            dt = (stamp - previous) * 1e-9
            if not 0.0 < dt < math.inf:
                dt = self.period
        state = inputs.get('state')
        if state is not None:  # every step the observer's loop takes too: same estimates
            applied = state[2]
            state = self.estimator.step(state[0], self._last_force, self._last_effort, dt,
                                        state[1], applied)
            self._last_force = inputs['force']
            if not self.lockstep and previous is not None:
                self._after[previous] = (stamp, Measurement(*state, inputs['force'], applied))
                if len(self._after) > HELD_VELOCITIES:  # no terms for that long: bounded
                    del self._after[next(iter(self._after))]
        else:
            applied = math.nan
        if terms is None and not self.lockstep:
            terms = self._held_terms()  # with this sample's estimates known
        answers = self._step(stamp, inputs['force'], state, terms, dt, now, applied)
        self._last_effort = answers[0].command.effort
        return answers

    def _held_terms(self) -> EstimateTerms | None:
        """
        Real time, the terms of the step before not in yet: continued, or the newest held.

        Terms stamped t_j give ``d_hat[j+1] = offset + gain v_hat[j+1]``, affine in the
        velocity of the sample after j only; evaluated at a later sample's velocity they
        would add ``gain (v_hat[k] - v_hat[j+1])`` (``gain ~ L m``-sized: large). Terms of the
        ZOH observer (a finite ``weight``) are continued over the samples since, with the
        efforts the stage reported applying (:func:`~.observer_zoh.continue_terms`, the
        observer's own recursion on the same estimates: the terms the observer will send);
        otherwise, or where a sample carries no report, the estimate at j + 1 is held.
        """
        newest = self._newest_terms
        after = self._after.get(self._newest_stamp)
        if newest is None or after is None:
            return newest
        terms = newest
        continued = self._continued  # go on from the last continued step, not from j again
        if continued is not None and continued[0] > self._newest_stamp:
            following = self._after.get(continued[0])
            if following is not None:
                terms, after = continued[1], following
        zoh = self._zoh.at(self.period)
        while True:
            stamp, sample = after
            estimate = terms.at(sample.velocity)
            following = self._after.get(stamp)
            if following is None:  # sample is this step's: terms hold d_hat at it
                return terms
            if not (math.isfinite(terms.weight) and math.isfinite(sample.applied_effort)):
                return EstimateTerms(estimate, 0.0, 0.0)  # cannot continue: hold d_hat
            terms = continue_terms(estimate, terms.weight, zoh, sample, sample.applied_effort)
            self._continued = (stamp, terms)
            after = following

    def _step(self, stamp: int, force: float, state: tuple[float, float] | None,
              terms: EstimateTerms | None, dt: float, now: float,
              applied: float = math.nan) -> list[Answer]:
        answers = self._step_once(stamp, force, state, terms, dt, now, applied)
        self._efforts.append(answers[0].command.effort)
        return answers

    def _stalled(self, applied: float) -> bool:
        """
        Real time: return True while the stage holds an older command (a stall), per its report.

        ``applied`` (N) is the effort the stage reports over the period starting with this
        sample; it answers the sample ``transport_delay`` steps before, whose effort this loop
        sent ``D`` answers ago. A few misses are lost impulses that the law makes up; from
        :data:`STALL_PERIODS` in a row the stage is not following, and a law that integrated
        on would slam the object when the stall ends (PI's integrator and the discrete law's
        sliding surface alike): :meth:`_control` hands it over to the applied effort instead.
        """
        efforts = self._efforts
        if self.lockstep or not math.isfinite(applied) or len(efforts) < efforts.maxlen:
            return False
        self._holds = 0 if applied == efforts[0] else self._holds + 1
        return self._holds >= STALL_PERIODS

    def _step_once(self, stamp: int, force: float, state: tuple[float, float] | None,
                   terms: EstimateTerms | None, dt: float, now: float,
                   applied: float = math.nan) -> list[Answer]:
        safety = self.safety
        if not safety.latched and not self.lockstep and (terms is None or not safety.armed):
            # Real-time start-up: no control before every input has arrived once.
            return [self._send(stamp, self._hold(), 0.0)]
        if not safety.latched and safety.check_step(now, self.judging(now)) is not None:
            self._notify('error', self._latched_text())
        if safety.latched or state is None:
            return [self._send(stamp, self._hold(), 0.0)]
        position, velocity = state
        estimate = 0.0 if terms is None else terms.at(velocity)
        self.setpoint = self.profile_setpoint(stamp)
        command = self._control(Measurement(position, velocity, force, applied), estimate, dt)
        return [self._send(stamp, command, estimate if command is not None else 0.0)]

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
        return self.controller.plan(self.plan_periods)

    def retract(self) -> str:
        """Back away to the first position out of contact (:mod:`.contact`); say what happens."""
        return self.contact.retract()

    def task_state(self) -> dict[str, str]:
        """Return the task state for ``/diagnostics``: contact phase and counts, profile."""
        contact = self.contact
        return {
            'contact_phase': (contact.phase or 'starting') if contact.config.enabled else 'off',
            'contacts': str(contact.contacts),
            'contact_losses': str(contact.losses),
            'profile': 'off' if self.profile is None else (
                'waiting' if self.profile_start is None else 'playing'),
            'law': self.controller.mode,
            'fallback': self.fallback or ('watching' if self.model_check.enabled else 'off'),
        }

    def approach(self) -> str:
        """Start a new approach after a retract; return what happens."""
        return self.contact.approach()

    def _control(self, measurement: Measurement, estimate: float, dt: float) -> Command:
        contact = self.contact
        if contact.update(measurement, dt):
            self.controller.hand_over()  # contact detected: the force law takes over
        if self._stalled(measurement.applied_effort):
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
                self.note(f'{reason}: {check.mode} takes over from {mode} until mode is set '
                          'again')
        try:
            command = self.controller.step(measurement, self.setpoint, estimate, dt, law)
        except ValueError as error:  # the compensator refuses a non-finite effort
            self.trip(f'controller output not finite ({error})', math.nan)
            return self._hold()
        if not (math.isfinite(command.voltage) and math.isfinite(command.effort)):
            self.trip(f'controller output not finite (voltage {command.voltage!r} V, '
                      f'effort {command.effort!r} N)', math.nan)
            return self._hold()
        return command

    def _hold(self) -> Command:
        """Return the safe command; every integrator is reset (ForceController.hold)."""
        self.contact.restart()
        return self.controller.hold(self.safety.config.safe_voltage)

    def _send(self, stamp: int, command: Command, estimate: float) -> Answer:
        answer = Answer(stamp, command, estimate)
        self.last = answer
        window = self.window
        window.steps += 1
        window.clamped += command.clamped
        window.slew_limited += command.slew_limited
        return answer

    # -- faults --------------------------------------------------------------------------

    def _latched_text(self) -> str:
        return (f'{FAULT_MARK}{self.safety.reason}; commanding safe_voltage '
                f'{self.safety.config.safe_voltage:g} V until reset_fault')

    def trip(self, reason: str, now: float) -> list[Answer]:
        """Latch the fault with ``reason`` (unless latched) and return what to send now."""
        if self.safety.trip(reason, now) is None:
            return []
        return self._tripped(reason)

    def _tripped(self, reason: str) -> list[Answer]:
        self._notify('error', self._latched_text())
        if self.lockstep:
            return []  # the pending step is answered safe once its inputs are in
        return [self._send(self.book.answered or 0, self._hold(), 0.0)]

    def on_tick(self, now: float) -> list[Answer]:
        """Check the watchdog at ``now`` (s); answer a step waiting for a dead input."""
        self._awake(now)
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
