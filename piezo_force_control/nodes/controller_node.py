"""
ROS 2 node ``force_controller``: robust impedance, impedance-only or PI force control.

Subscribes ``force``, ``position``, ``velocity``, ``disturbance_estimate`` and
``force_setpoint``; publishes ``control_effort`` (N, the paper's T) and then
``voltage_command`` (V). In lockstep, step k runs when the sensors and the disturbance
estimate of step k have arrived (see :mod:`piezo_force_control.nodes.sync`). The parameter
``mode`` switches the law at run time with a bumpless hand-over.

Safety (:mod:`piezo_force_control.safety`; the node only feeds it values and wall times):

* a measured force above ``force_limit``, a non-finite value on any input (never used), or a
  force / position / velocity / disturbance estimate older than the watchdog timeout latches a
  fault: the controller then sends ``safe_voltage`` with every integrator reset until the
  service ``~/reset_fault`` (std_srvs/Trigger) succeeds, which it refuses while a condition
  persists;
* the watchdog runs on a wall-clock timer: in real time it allows ``watchdog_periods``
  control periods (the force's age counts from its header stamp), in lockstep, where sim time
  stops with the loop, ``watchdog_lockstep_timeout`` seconds of wall time;
* on a trip in real time the safe voltage goes out at once (and again at 10 Hz while no input
  comes); in lockstep it answers the pending step once the inputs that still arrive are in
  (one that went stale is not waited for), so that the plant gets exactly one command per
  step and the estimate of a step is never taken for the next one's;
* ``slew_rate`` bounds the voltage slope (0 = off), in :class:`ForceController`;
* ``/diagnostics`` gets OK / WARN (clamped, slew-limited, setpoint ignored, waiting for
  inputs) / ERROR (fault latched, with the reason) at 10 Hz and at once on a change.

Nothing non-finite is ever published: a non-finite controller output latches the fault too.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from piezo_force_control import params, topics
from piezo_force_control.controllers import Command, ForceController
from piezo_force_control.model import Measurement
from piezo_force_control.nodes.common import (
    diagnostic_array, DIAGNOSTICS_PERIOD, float_message, qos, SENSORS, spin_node, StepNode)
from piezo_force_control.safety import (Level, SafetyConfig, SafetySupervisor, SETPOINT,
                                        Status, summarize)
from rclpy.clock import Clock, ClockType
from rclpy.time import Time
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

INPUTS = SENSORS + ('disturbance',)


def watchdog_tick(timeout: float) -> float:
    """Return the wall period (s) of the watchdog timer for a timeout (s): half, 1-100 ms."""
    return min(0.1, max(1e-3, 0.5 * timeout))


class ForceControllerNode(StepNode):
    """Thin adapter: messages to :class:`ForceController.step` and back, guarded."""

    def __init__(self) -> None:
        super().__init__(params.NODE_CONTROLLER, self._on_parameters,
                         {'position': topics.POSITION, 'velocity': topics.VELOCITY,
                          'disturbance': topics.DISTURBANCE_ESTIMATE})
        values = self.parameters.values
        self.controller = ForceController.from_params(values)
        self.safety = SafetySupervisor(SafetyConfig.from_params(values))
        self.setpoint = values['force_setpoint']
        self._stamp: int | None = None
        self._last: Command | None = None
        self._steps = self._clamped = self._slewed = 0  # of the reporting window
        self._notes: list[str] = []
        self._reported: tuple[Level, str] | None = None
        self._effort = self.create_publisher(Float64, topics.CONTROL_EFFORT.name,
                                             qos(topics.CONTROL_EFFORT))
        self._voltage = self.create_publisher(Float64, topics.VOLTAGE_COMMAND.name,
                                              qos(topics.VOLTAGE_COMMAND))
        self.create_subscription(Float64, topics.FORCE_SETPOINT.name, self._on_setpoint,
                                 qos(topics.FORCE_SETPOINT))
        self.create_service(Trigger, '~/reset_fault', self._on_reset)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)  # ticks when sim time stops
        self._tick = watchdog_tick(self.safety.config.watchdog_timeout)
        self._watchdog_timer = self.create_timer(self._tick, self._on_watchdog, clock=self._wall)
        self.create_timer(DIAGNOSTICS_PERIOD, self._on_diagnostics_timer, clock=self._wall)

    # -- parameters and setpoint -----------------------------------------------------------

    def _on_parameters(self, values: dict, changed: set[str]) -> None:
        # The set passed params.validate as a whole; building the safety config and applying
        # the controller's set are all-or-nothing. Should one still fail, the safe state is
        # the only consistent one.
        try:
            config = SafetyConfig.from_params(values)
            self.controller.apply_params(values)
        except ValueError as error:
            self._trip(f'parameter set could not be applied: {error}')
            return
        self.safety.apply(config)
        if 'force_setpoint' in changed or not self.setpoint < config.force_limit:
            if 'force_setpoint' not in changed:
                self._note(f'force_setpoint {self.setpoint:g} N is not below the new '
                           f'force_limit {config.force_limit:g} N: back to the parameter '
                           f'force_setpoint {values["force_setpoint"]:g} N')
            self.setpoint = values['force_setpoint']
        tick = watchdog_tick(config.watchdog_timeout)
        if tick != self._tick:
            self.destroy_timer(self._watchdog_timer)
            self._tick = tick
            self._watchdog_timer = self.create_timer(tick, self._on_watchdog, clock=self._wall)

    def _on_setpoint(self, msg: Float64) -> None:
        value = msg.data
        reason = self.safety.observe(SETPOINT, value, time.monotonic())
        if reason is not None:
            self._trip(reason, observed=True)
            return
        if not math.isfinite(value):
            return  # latched already; never used
        limit = self.safety.config.force_limit
        if not value < limit:
            self._note(f'force_setpoint message {value:g} N ignored: not below force_limit '
                       f'{limit:g} N (holding {self.setpoint:g} N)')
            return
        self.setpoint = value

    def _note(self, text: str) -> None:
        """Log a warning (at most once a second) and report it in this diagnostics window."""
        self.get_logger().warning(text, throttle_duration_sec=1.0)
        if text not in self._notes and len(self._notes) < 3:
            self._notes.append(text)
        self._report()

    # -- inputs and the step ---------------------------------------------------------------

    def _on_force(self, msg: WrenchStamped) -> None:
        self._force_stamp = stamp = Time.from_msg(msg.header.stamp).nanoseconds
        now = time.monotonic()
        sampled = now
        if not self.lockstep:
            # Real time: the sample's age counts from its header stamp (system time).
            clock = self.get_clock().now().nanoseconds
            if clock > 0 and clock > stamp:
                sampled = now - (clock - stamp) * 1e-9
        self._on_value('force', getattr(msg.wrench.force, self.axis), sampled)

    def _on_value(self, name: str, value: float, sampled: float | None = None) -> None:
        self.inputs.put(name, value)
        reason = self.safety.observe(name, value, time.monotonic() if sampled is None
                                     else sampled)
        if reason is not None:
            self._trip(reason, observed=True)
        self._try_step()

    def _try_step(self) -> None:
        inputs = self.inputs
        latched = self.safety.latched
        if self.lockstep:
            if not inputs.fresh(self._lockstep_inputs()):
                return
            if self._force_stamp == self._stamp and self._last is not None:
                inputs.consume()
                # The plant re-sent a step it had no command for: the same answer, or the
                # safe one if a fault latched since.
                self._send(self._hold() if latched else self._last)
                return
        elif not inputs.fresh(('force',)):
            return
        if not latched and not all(inputs.received.values()):
            return  # an input has never arrived (start-up)
        stamp = self._force_stamp
        if not latched and self.safety.check_step(time.monotonic()) is not None:
            self._trip(self.safety.reason, answer=False, observed=True)
        if self.safety.latched:
            command = self._hold()
        else:
            command = self._control(stamp)
        self._stamp = stamp
        self._last = command
        inputs.consume()
        self._send(command)

    def _lockstep_inputs(self) -> tuple[str, ...]:
        """
        Return the inputs a lockstep step waits for: every one that still arrives.

        The observer answers every step (a re-sent one too), so exactly one estimate arrives
        between two steps of the controller and the freshest one is this step's. Answering a
        step without it would let it arrive afterwards and pass for the next step's: the
        controller would then run one estimate behind (seen after a reset). So a latched
        controller, too, waits for each input of the step, except one older than the
        watchdog timeout (a dead publisher): the safe voltage never waits for that. The force
        is always needed; its stamp marks the step.
        """
        if not self.safety.latched:
            return INPUTS
        watchdog = self.safety.watchdog
        ages = watchdog.ages(time.monotonic())
        return ('force',) + tuple(name for name in INPUTS[1:] if ages[name] <= watchdog.timeout)

    def _control(self, stamp: int) -> Command:
        values = self.inputs.values
        first = self._stamp is None
        dt = self.period if (self.lockstep or first) else (stamp - self._stamp) * 1e-9
        if not 0.0 < dt < math.inf:
            dt = self.period  # a repeated or reordered stamp (real time)
        try:
            command = self.controller.step(
                Measurement(values['position'], values['velocity'], values['force']),
                self.setpoint, values['disturbance'], dt)
        except ValueError as error:  # the compensator refuses a non-finite effort
            self._trip(f'controller output not finite ({error})', answer=False)
            return self._hold()
        if not (math.isfinite(command.voltage) and math.isfinite(command.effort)):
            self._trip(f'controller output not finite (voltage {command.voltage!r} V, '
                       f'effort {command.effort!r} N)', answer=False)
            return self._hold()
        return command

    def _hold(self) -> Command:
        """Return the safe command; every integrator is reset (ForceController.hold)."""
        return self.controller.hold(self.safety.config.safe_voltage)

    def _send(self, command: Command) -> None:
        # The voltage first: it is what the plant waits for. The observer needs the effort only
        # for its next step, and waits for it (sync.py).
        self._voltage.publish(float_message(command.voltage))
        self._effort.publish(float_message(command.effort))
        self._steps += 1
        self._clamped += command.clamped
        self._slewed += command.slew_limited
        if (command.clamped and self._clamped == 1) or (command.slew_limited
                                                        and self._slewed == 1):
            self._report()  # the first limited step of a window: WARN at once

    # -- faults ----------------------------------------------------------------------------

    def _trip(self, reason: str, answer: bool = True, observed: bool = False) -> None:
        """
        React to a fault that latched (or latch it, unless ``observed``): log, report, act.

        With ``answer`` the safe voltage goes out: in real time now, in lockstep as the answer
        to the pending step (one command per step; see :meth:`_lockstep_inputs`).
        """
        if not observed and self.safety.trip(reason, time.monotonic()) is None:
            return  # latched before
        self.get_logger().error(f'fault latched: {reason}; commanding safe_voltage '
                                f'{self.safety.config.safe_voltage:g} V until reset_fault')
        if answer:
            if self.lockstep:
                self._try_step()  # the pending step, once its inputs that still arrive are in
            else:
                self._send(self._hold())
        self._report()

    def _on_watchdog(self) -> None:
        if self.safety.check_watchdog(time.monotonic()) is not None:
            self._trip(self.safety.reason, observed=True)
        elif self.lockstep and self.safety.latched:
            self._try_step()  # a step waiting for an input that has just become stale

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        response.success, response.message = self.safety.reset(time.monotonic())
        if response.success:  # rclpy: one severity per call site
            self.get_logger().info(f'reset_fault: {response.message}')
        else:
            self.get_logger().warning(f'reset_fault: {response.message}')
        self._report()
        return response

    # -- diagnostics -----------------------------------------------------------------------

    def _on_diagnostics_timer(self) -> None:
        if not self.lockstep and self.safety.latched and self._steps == 0:
            self._send(self._hold())  # no input comes: keep asserting the safe voltage
        self._report(periodic=True)

    def _report(self, periodic: bool = False) -> None:
        """Publish the state if it changed (level or fault reason), or ``periodic``ally."""
        status = summarize(self.safety, self._steps, self._clamped, self._slewed, self._notes)
        key = (status.level, self.safety.reason)
        if periodic or key != self._reported:
            self._reported = key
            self._diagnostics.publish(self._diagnostic_array(status))
        if periodic:
            self._steps = self._clamped = self._slewed = 0
            self._notes = []

    def _diagnostic_array(self, status: Status) -> DiagnosticArray:
        safety = self.safety
        now = time.monotonic()
        last = self._last
        values = {
            'fault': str(safety.latched).lower(),
            'reason': safety.reason,
            'faults': str(safety.faults),
            'mode': self.controller.mode,
            'force_setpoint_N': f'{self.setpoint:.6g}',
            'force_limit_N': f'{safety.config.force_limit:g}',
            'safe_voltage_V': f'{safety.config.safe_voltage:g}',
            'voltage_V': '' if last is None else f'{last.voltage:.6g}',
            'steps': str(self._steps),
            'clamped_steps': str(self._clamped),
            'slew_limited_steps': str(self._slewed),
            'watchdog_timeout_ms': f'{safety.config.watchdog_timeout * 1e3:.4g}',
        }
        for name, age in safety.watchdog.ages(now).items():
            values[f'age_{name}_ms'] = f'{age * 1e3:.4g}'
        return diagnostic_array(self, status.level, 'safety', status.message, values)


def main(args: list[str] | None = None) -> int:
    """Run the ``force_controller`` node."""
    return spin_node(ForceControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
