"""
The disturbance observer's loop logic: step matching, holding and gap bridging (ROS-free).

:class:`ObserverLoop` takes what the ``disturbance_observer`` node receives as stamped values
and returns the :class:`~piezo_force_control.estimation.observer.EstimateTerms` to publish; the
offline runner and the fault tests drive the same object.

Step k (stamps in ns, :mod:`piezo_force_control.loop.protocol`) needs ``force`` and
``joint_states`` of sample k and the controller's ``command`` answering it (the effort T_k
applied over [k, k+1]). It then integrates eq. 33 over that period and publishes the terms
of ``d_hat[k+1]`` stamped t_k, before sample k+1 exists: the observer is off the loop's
critical path (the controller completes ``d_hat[k+1] = z1 + L m x'[k+1]``).

* A step with a non-finite input is never integrated: the terms hold the estimate of the last
  good sample (velocity gain 0), so the loop still gets one answer per step; at the next good
  sample the gap is bridged period by period with the last good sample held and the efforts
  that were applied (an outage longer than :data:`MAX_BRIDGED_PERIODS` is not bridged).
* A re-sent step is answered again: if it was answered, with the same terms; if it is still
  waiting for its command, with the terms of the step before (the controller may have missed
  them: a restarted controller whose subscription matched late would wait for ever).
* A non-finite estimate of its own restarts the observer from ``d_hat = 0``.
* Real time with a transport delay (``transport_delay`` D >= 1) on a stage that reports the
  effort it applies (``joint_states`` effort, the command gate's choice): the effort over
  [k, k+1] is known with sample k, since it answers an older sample. The observer then
  integrates step k as soon as the sample is in, without waiting for the command that
  answers it (which acts only D periods later, and which the stage's next reports will name):
  the terms leave one hop after the sample instead of after a round trip through the
  controller, so they are in before the next sample.

Position and velocity come from the state estimator (:mod:`piezo_force_control.estimation.state`),
the same one the controller's loop runs on the same inputs, so both see the same x_hat, v_hat.
The period of each observer step is the control period, in real time too (the next sample's
time is not known when the terms are sent); the estimator takes the stamps' difference.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import math
from typing import Any

from piezo_force_control.estimation.observer import EstimateTerms
from piezo_force_control.estimation.observer_zoh import observer_from_params
from piezo_force_control.estimation.state import StateEstimator
from piezo_force_control.loop import timing
from piezo_force_control.loop.protocol import Arrival, StepBook
from piezo_force_control.model import Measurement

MAX_BRIDGED_PERIODS = 1000
"""Longest gap (periods) bridged step by step; after a longer one the state just goes on."""

STEP = ('force', 'state', 'command')
"""The messages of one observer step: the sample and the command that answers it."""

SAMPLE = frozenset(('force', 'state'))
"""The messages of a step whose applied effort the stage reports (real time, D >= 1)."""


@dataclass
class Health:
    """What the observer did in one reporting window of ``/diagnostics``."""

    held: int = 0
    held_inputs: set[str] = field(default_factory=set)
    restarts: int = 0


class ObserverLoop:
    """
    The ``disturbance_observer``'s step logic (see the module docstring).

    Parameters
    ----------
    values : mapping
        The ``disturbance_observer`` parameter set (:mod:`piezo_force_control.params`).

    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.period: float = 1.0 / float(values['control_rate'])  # s
        self.timing = timing.from_params(values)
        self.lockstep: bool = self.timing.lockstep
        # Integrate on the sample alone once the stage reports the effort it applies.
        self.early_possible = not self.lockstep and int(values['transport_delay']) >= 1
        self.reporting = False  # a finite effort report has been seen
        self._last_applied = math.nan  # the last reported effort (N)
        self.observer = observer_from_params(values)  # eq. 33, or its ZOH form
        # The same estimator as the controller's loop, on the same inputs (shared parameters).
        self.estimator = StateEstimator.from_params(values)
        self.velocity_measured = values['estimator.kind'] == 'measured'
        self._last_force = math.nan   # F_{k-1} (N), the estimator's input
        self._last_effort = 0.0       # T_{k-1} (N), the estimator's input
        self._last_stamp: int | None = None
        self.book = StepBook(STEP)
        self.health = Health()
        self.held_total = 0
        self.last: tuple[int, EstimateTerms] | None = None
        self._good: Measurement | None = None   # last integrated sample
        self._bridge: list[float] = []          # efforts of the held steps since then
        self._good_effort = 0.0                 # effort applied after the last good sample

    def apply_params(self, values: Mapping[str, Any]) -> None:
        """Take a validated parameter set; the estimate stays continuous."""
        self.observer.apply_params(values)

    def on_force(self, stamp: int, force: float) -> list[tuple[int, EstimateTerms]]:
        """Take the ``force`` (N) of the sample stamped ``stamp`` (ns)."""
        arrival = self.book.put('force', stamp, force)
        if arrival in (Arrival.ANSWERED, Arrival.DUPLICATE) and self.last is not None:
            # A re-sent step: the same answer again if it was this step, else the answer to
            # the step before, which the controller may not have got (a restarted controller
            # whose subscription matched too late waits for it).
            return [self.last]
        return self._try()

    def on_state(self, stamp: int, position: float, velocity: float,
                 applied: float = math.nan) -> list[tuple[int, EstimateTerms]]:
        """
        Take position (m) and velocity (m/s) of the sample stamped ``stamp`` (ns).

        ``applied`` (N): the effort the stage reports it applies from this sample on (NaN:
        none; :meth:`piezo_force_control.zoh.EffortDelay.applies_next`).
        """
        if math.isfinite(applied) and self.early_possible:
            self.reporting = True
        self.book.put('state', stamp, (position, velocity, applied))
        return self._try()

    def on_command(self, stamp: int, effort: float) -> list[tuple[int, EstimateTerms]]:
        """Take the applied effort T (N) of the command answering the step ``stamp`` (ns)."""
        if self.reporting:
            return []  # the stage's reports name the efforts (module docstring)
        self.book.put('command', stamp, effort)
        return self._try()

    def _try(self) -> list[tuple[int, EstimateTerms]]:
        stamp = self.book.complete(SAMPLE if self.reporting else None)
        if stamp is None:
            return []
        inputs = self.book.take(stamp)
        if self.reporting:  # the effort over [k, k+1]: the report (or the last one, if none)
            applied = inputs['state'][2]
            if math.isfinite(applied):
                self._last_applied = applied
            inputs['command'] = self._last_applied
        dt = self.timing.period(stamp, self._last_stamp, self.period)
        self._last_stamp = stamp
        force, effort = inputs['force'], inputs['command']
        measured_position, measured_velocity, applied = inputs['state']
        position, velocity = self.estimator.step(measured_position, self._last_force,
                                                 self._last_effort, dt, measured_velocity,
                                                 applied)
        self._last_force, self._last_effort = force, effort
        measurement = Measurement(position, velocity, force, applied)
        # The raw inputs decide (the estimator holds its estimate on a non-finite one); a
        # velocity counts only where the stage measures one.
        raw_velocity = measured_velocity if self.velocity_measured else velocity
        bad = [name for name, value in (('force', force), ('position', measured_position),
                                        ('velocity', raw_velocity), ('effort', effort))
               if not (math.isfinite(value) and (name != 'position' or math.isfinite(position)))]
        if bad:
            terms = self._hold(bad, effort)
        else:
            terms = self._integrate(measurement, effort)
        self.last = (stamp, terms)
        return [self.last]

    def _hold(self, bad: list[str], effort: float) -> EstimateTerms:
        """Skip a step with non-finite inputs: keep the state, answer the held estimate."""
        self.health.held += 1
        self.health.held_inputs.update(bad)
        self.held_total += 1
        if self._good is not None:
            last = self._bridge[-1] if self._bridge else self._good_effort
            self._bridge.append(effort if math.isfinite(effort) else last)
        return EstimateTerms(self.observer.estimate, 0.0)

    def _integrate(self, measurement: Measurement, effort: float) -> EstimateTerms:
        observer = self.observer
        if self._good is not None and len(self._bridge) <= MAX_BRIDGED_PERIODS:
            for held_effort in self._bridge:  # zero-order hold of the last good sample
                observer.advance(self._good, held_effort, self.period)
        self._bridge = []
        terms = observer.advance(measurement, effort, self.period)
        if not (math.isfinite(terms.offset) and math.isfinite(terms.velocity_gain)
                and math.isfinite(observer.estimate)):
            self.health.restarts += 1
            observer.reset()
            self._good = None
            return EstimateTerms(0.0, 0.0)
        self._good = measurement._replace(applied_effort=math.nan)  # bridged: no report
        self._good_effort = effort
        return terms
