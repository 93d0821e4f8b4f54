"""
ROS 2 node ``disturbance_observer``: the acceleration-free observer (paper eq. 33).

Subscribes ``force``, ``position``, ``velocity`` and ``control_effort``; publishes
``disturbance_estimate`` (N). In lockstep, step k runs when the sensors of step k and the
effort of step k-1 have arrived (see :mod:`piezo_force_control.nodes.sync`).

A sample with a non-finite input is never integrated: the observer holds its state, answers
the step with the estimate it holds (lockstep still gets one answer per step), and bridges the
gap at the next finite sample with one Euler step per control period from the last finite
sample. If the plant re-sends a step whose ``control_effort`` never came (the controller died
between its voltage and its effort), the step runs with the effort held, instead of blocking the
loop. It reports on ``/diagnostics``: OK, WARN while it held the estimate (with the input and
the count) or used a held effort, ERROR if its own estimate was not finite (it then restarts
from 0 N). Nothing non-finite is published.
"""

from __future__ import annotations

import math

from piezo_force_control import params, topics
from piezo_force_control.model import Measurement
from piezo_force_control.nodes.common import (
    diagnostic_array, DIAGNOSTICS_PERIOD, float_message, qos, SENSORS, spin_node, StepNode)
from piezo_force_control.observer import DisturbanceObserver
from piezo_force_control.safety import Level
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Float64

MAX_BRIDGED_PERIODS = 1000
"""Longest gap (periods) bridged step by step; a longer one is taken as one nominal step."""


class DisturbanceObserverNode(StepNode):
    """Thin adapter: messages to :class:`DisturbanceObserver.step` and back."""

    def __init__(self) -> None:
        super().__init__(params.NODE_OBSERVER, self._on_parameters,
                         {'position': topics.POSITION, 'velocity': topics.VELOCITY,
                          'effort': topics.CONTROL_EFFORT})
        self.observer = DisturbanceObserver.from_params(self.parameters.values)
        self._stamp: int | None = None  # ns of the last answered sample
        self._good: tuple[int, Measurement] | None = None  # last integrated sample
        self._held = 0           # samples held since the last report
        self._held_total = 0
        self._held_inputs: set[str] = set()
        self._errors = 0         # own non-finite estimates (restarts)
        self._awaiting: tuple[int, int] | None = None  # (stamp, force count) waiting for T
        self._lost_efforts = 0   # steps re-sent without their effort, since the last report
        self._reported: Level | None = None
        self._publisher = self.create_publisher(Float64, topics.DISTURBANCE_ESTIMATE.name,
                                                qos(topics.DISTURBANCE_ESTIMATE))
        self.create_timer(DIAGNOSTICS_PERIOD, lambda: self._report(periodic=True),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_parameters(self, values: dict, changed: set[str]) -> None:
        self.observer.apply_params(values)

    def _try_step(self) -> None:
        inputs = self.inputs
        first = self._stamp is None
        if self.lockstep:
            if not inputs.fresh(SENSORS):
                return
            if self._force_stamp == self._stamp:
                inputs.consume()
                self._publisher.publish(float_message(self.observer.estimate))  # re-sent step
                return
            if not first and not inputs.fresh(('effort',)) and not self._effort_lost():
                return
        elif not inputs.fresh(('force',)):
            return
        if not all(inputs.received[name] for name in SENSORS):
            return  # real-time start-up: a sensor has never arrived
        stamp = self._force_stamp
        values = inputs.values
        measurement = Measurement(values['position'], values['velocity'], values['force'])
        effort = 0.0 if self._good is None else values['effort']
        bad = [name for name in SENSORS if not math.isfinite(values[name])]
        if self._good is not None and not math.isfinite(effort):
            if inputs.received['effort']:
                bad.append('effort')
            else:
                bad.append('')  # real-time start-up: no effort yet, hold quietly
        if bad:
            estimate = self._hold([name for name in bad if name])
        else:
            estimate = self._integrate(measurement, effort, stamp)
        self._stamp = stamp
        self._awaiting = None
        inputs.consume()
        self._publisher.publish(float_message(estimate))

    def _effort_lost(self) -> bool:
        """
        Return True when the plant re-sent a step whose control effort never came.

        The controller sends the voltage, then the effort: if it dies between the two, the
        plant has the voltage and goes on to step k, but T_{k-1} never reaches the observer.
        Waiting for it would block the loop for good (a restarted controller waits for this
        step's estimate); so when the force of step k arrives a second time (the plant's
        re-send) without the effort, the step runs with the effort held from before.
        """
        count = self.inputs.received['force']
        if self._awaiting is None or self._awaiting[0] != self._force_stamp:
            self._awaiting = (self._force_stamp, count)
            return False
        if count == self._awaiting[1]:
            return False
        self._lost_efforts += 1
        self.get_logger().warning(f'step t = {self._force_stamp * 1e-9:.4f} s re-sent without '
                                  'its control_effort (controller restarted?): using the '
                                  'previous effort')
        self._report(lost=True)
        return True

    def _hold(self, bad: list[str]) -> float:
        """Skip a sample with non-finite inputs: keep the state, return the held estimate."""
        if not bad:
            return self.observer.estimate
        if not self._held:
            self.get_logger().warning(f'non-finite {", ".join(bad)}: holding the estimate '
                                      f'{self.observer.estimate:.6g} N')
        self._held += 1
        self._held_total += 1
        self._held_inputs.update(bad)
        self._report()
        return self.observer.estimate

    def _integrate(self, measurement: Measurement, effort: float, stamp: int) -> float:
        observer = self.observer
        good = self._good
        if good is None:
            estimate = observer.step(measurement, 0.0, self.period)
        else:
            last_stamp, last = good
            gap = self.period if self.lockstep and self._stamp == last_stamp else (
                (stamp - last_stamp) * 1e-9)
            if not 0.0 < gap < math.inf:
                return observer.estimate  # a repeated or reordered stamp: nothing to add
            steps = max(1, round(gap / self.period))
            if steps > MAX_BRIDGED_PERIODS:
                # An outage too long to bridge: one nominal step keeps the estimate continuous.
                estimate = observer.step(measurement, effort, self.period)
            else:
                # Held samples are bridged with the last finite sample held (zero-order),
                # one period per Euler step: one long step would leave the stable range
                # L dt < 2. Without a gap this is exactly one step of dt = period (lockstep)
                # or of the stamp difference (real time), as before.
                for _ in range(steps - 1):
                    observer.step(last, effort, gap / steps)
                estimate = observer.step(measurement, effort, gap / steps)
        if not math.isfinite(estimate):
            self._errors += 1
            self.get_logger().error(f'estimate {estimate!r} not finite: observer restarted')
            observer.reset()
            self._good = None
            self._report()
            return 0.0
        self._good = (stamp, measurement)
        return estimate

    def _report(self, periodic: bool = False, lost: bool = False) -> None:
        level = Level.ERROR if self._errors else (
            Level.WARN if self._held or self._lost_efforts else Level.OK)
        if periodic or lost or level != self._reported:
            self._reported = level
            if self._errors:
                message = (f'estimate was not finite {self._errors} times: restarted '
                           'from 0 N')
            elif self._held:
                message = (f'held the estimate on {self._held} samples with non-finite '
                           f'{", ".join(sorted(self._held_inputs))} (never integrated)')
            elif self._lost_efforts:
                message = (f'{self._lost_efforts} re-sent steps without their control_effort '
                           '(controller restarted?): used the previous effort')
            else:
                message = 'estimating' if self._good is not None else 'waiting for inputs'
            values = {'estimate_N': f'{self.observer.estimate:.6g}',
                      'held_samples': str(self._held),
                      'held_samples_total': str(self._held_total),
                      'restarts': str(self._errors)}
            self._diagnostics.publish(diagnostic_array(self, level, 'estimate', message, values))
        if periodic:
            self._held = self._errors = self._lost_efforts = 0
            self._held_inputs = set()


def main(args: list[str] | None = None) -> int:
    """Run the ``disturbance_observer`` node."""
    return spin_node(DisturbanceObserverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
