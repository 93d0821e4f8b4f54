"""
ROS 2 node ``force_controller``: robust impedance, impedance-only or PI force control.

Subscribes ``force``, ``joint_states``, ``estimate_terms`` and ``force_setpoint``; publishes
``command`` (the answer to each step: voltage, effort, d_hat; stamped with the step),
``command_plan`` after it when the law plans (``plan_periods``), and
``voltage_command`` (V) while something subscribes to it. All step logic, the safety layer
included, is :class:`piezo_force_control.loop.control_loop.ControlLoop`; this node converts
messages (serialized CDR, :mod:`piezo_force_control.messages.cdr`) and runs two wall-clock timers:
the watchdog and ``/diagnostics``; ``end_of_run`` (the stage ended the run) rests the watchdog.
It offers ``~/reset_fault``, ``~/retract`` and ``~/approach`` (std_srvs/Trigger; the last two
command the contact supervision, :mod:`.contact`).
"""

from __future__ import annotations

import time
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from piezo_force_control import params
from piezo_force_control.estimation.observer import EstimateTerms
from piezo_force_control.loop.control_loop import Answer, ControlLoop
from piezo_force_control.messages import cdr, topics
from piezo_force_control.nodes.diagnostics import (diagnostic_array, DIAGNOSTICS_PERIOD,
                                                   diagnostics_publisher)
from piezo_force_control.nodes.parameters import ParameterBinding
from piezo_force_control.nodes.process.intra_process import (IntraProcess, raw_publisher,
                                                             raw_subscription)
from piezo_force_control.nodes.process.realtime_setup import realtime_options
from piezo_force_control.nodes.process.spin import spin_node
from piezo_force_control.nodes.qos import qos, subscribe_samples, subscribe_setpoint
from piezo_force_control.supervision.status import Level, Status
from piezo_force_control.supervision.watchdog import watchdog_tick
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory


class ForceControllerNode(Node):
    """Thin adapter: stamped messages to :class:`ControlLoop` and its answers back."""

    def __init__(self, intra_process: IntraProcess | None = None, **options: Any) -> None:
        # intra_process: the nodes of the process share their samples and their messages to
        # each other (composed); options: rclpy Node's keywords.
        super().__init__(params.NODE_CONTROLLER, **options)
        self.parameters = ParameterBinding(self, params.NODE_CONTROLLER, self._on_parameters)
        values = self.parameters.values
        self.realtime_options = realtime_options(self, values, not values['lockstep'])
        self.loop = ControlLoop(values, self._notify)
        self.axis = cdr.AXES[values['axis']]
        # Receipt times on the monotonic wall clock, in both modes: the watchdog judges
        # whether inputs keep arriving, not their stamps' age (sim time stops in lockstep).
        self._now = time.monotonic
        self._reported: tuple[Level, str] | None = None
        self._command = raw_publisher(self, intra_process, Vector3Stamped, topics.COMMAND.name,
                                      qos(topics.COMMAND))
        self._voltage = self.create_publisher(Float64, topics.VOLTAGE_COMMAND.name,
                                              qos(topics.VOLTAGE_COMMAND))
        self._plan = self.create_publisher(JointTrajectory, topics.COMMAND_PLAN.name,
                                           qos(topics.COMMAND_PLAN))
        self._period_ns = int(round(self.loop.period * 1e9))
        self._diagnostics = diagnostics_publisher(self)
        subscribe_samples(self, self._on_force, self._on_state, intra_process)
        raw_subscription(self, intra_process, Vector3Stamped, topics.ESTIMATE_TERMS.name,
                         self._on_terms, qos(topics.ESTIMATE_TERMS))
        subscribe_setpoint(self, self._on_setpoint)
        self.create_subscription(TimeMsg, topics.END_OF_RUN.name, self._on_end_of_run,
                                 qos(topics.END_OF_RUN))
        self.create_service(Trigger, '~/reset_fault', self._on_reset)
        self.create_service(Trigger, '~/retract', self._on_retract)
        self.create_service(Trigger, '~/approach', self._on_approach)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)  # ticks when sim time stops
        self._tick = watchdog_tick(self.loop.safety.config.watchdog_timeout)
        self._watchdog_timer = self.create_timer(self._tick, self._on_watchdog, clock=self._wall)
        self.create_timer(DIAGNOSTICS_PERIOD, self._on_diagnostics_timer, clock=self._wall)

    def _on_parameters(self, values: dict, changed: set[str]) -> None:
        self.loop.apply_params(values, changed)
        tick = watchdog_tick(self.loop.safety.config.watchdog_timeout)
        if tick != self._tick:
            self.destroy_timer(self._watchdog_timer)
            self._tick = tick
            self._watchdog_timer = self.create_timer(tick, self._on_watchdog, clock=self._wall)
        self._report()

    # -- messages in, answers out ----------------------------------------------------------

    def _on_force(self, data: bytes) -> None:
        self._send(self.loop.on_force(cdr.stamp(data), cdr.wrench_force(data, self.axis),
                                      self._now()))

    def _on_state(self, data: bytes) -> None:
        position, velocity = cdr.joint_state_values(data)
        self._send(self.loop.on_state(cdr.stamp(data), position, velocity, self._now(),
                                      cdr.joint_state_effort(data)))

    def _on_terms(self, data: bytes) -> None:
        offset, gain, weight = cdr.vector3_values(data)
        self._send(self.loop.on_terms(cdr.stamp(data), EstimateTerms(offset, gain, weight),
                                      self._now()))

    def _on_end_of_run(self, msg: TimeMsg) -> None:
        self.loop.end_of_run(msg.sec * 1_000_000_000 + msg.nanosec, self._now())
        self.get_logger().info(f'the stage ended the run (last sample stamped '
                               f'{msg.sec + msg.nanosec * 1e-9:.6f} s): the watchdog rests')

    def _on_setpoint(self, value: float) -> None:
        self._send(self.loop.on_setpoint(value, self._now()))

    def _send(self, answers: list[Answer]) -> None:
        for answer in answers:
            command = answer.command
            self._command.publish(cdr.vector3(answer.stamp, b'', command.voltage,
                                              command.effort, answer.estimate))
            if self._voltage.get_subscription_count():
                self._voltage.publish(cdr.float64(command.voltage))
            window = self.loop.window
            if (command.clamped and window.clamped == 1) or (command.slew_limited
                                                             and window.slew_limited == 1):
                self._report()  # the first limited step of a window: WARN at once
        if answers:  # after the command, so that the plan costs it no time
            plan = self.loop.plan()
            if plan:
                self._plan.publish(cdr.command_plan(
                    answers[-1].stamp, [(c.voltage, c.effort) for c in plan], self._period_ns))

    # -- faults ----------------------------------------------------------------------------

    def _notify(self, level: str, text: str) -> None:
        if level == 'error':
            self.get_logger().error(text)
        else:
            self.get_logger().warning(text, throttle_duration_sec=1.0)
        if hasattr(self, '_diagnostics'):
            self._report()

    def _on_watchdog(self) -> None:
        self._send(self.loop.on_tick(self._now()))

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        response.success, response.message = self.loop.reset_fault(self._now())
        if response.success:  # rclpy: one severity per call site
            self.get_logger().info(f'reset_fault: {response.message}')
        else:
            self.get_logger().warning(f'reset_fault: {response.message}')
        self._report()
        return response

    def _on_retract(self, request: Trigger.Request, response: Trigger.Response
                    ) -> Trigger.Response:
        response.message = self.loop.retract()
        response.success = response.message == 'retracting'
        self.get_logger().info(f'retract: {response.message}')
        return response

    def _on_approach(self, request: Trigger.Request, response: Trigger.Response
                     ) -> Trigger.Response:
        response.message = self.loop.approach()
        response.success = response.message == 'approaching'
        self.get_logger().info(f'approach: {response.message}')
        return response

    # -- diagnostics -----------------------------------------------------------------------

    def _on_diagnostics_timer(self) -> None:
        if self.loop.window.steps == 0:
            self._send(self.loop.keep_safe())  # real time, no input: assert the safe voltage
        self._report(periodic=True)

    def _report(self, periodic: bool = False) -> None:
        """Publish the state if it changed (level or fault reason), or ``periodic``ally."""
        loop = self.loop
        status = loop.status()
        key = (status.level, loop.safety.reason)
        if periodic or key != self._reported:
            self._reported = key
            self._diagnostics.publish(self._diagnostic_array(status))
        if periodic:
            loop.report.restart()

    def _diagnostic_array(self, status: Status) -> DiagnosticArray:
        values = self.loop.diagnostic_values(self._now())
        for group, reason in self.parameters.pending.items():
            values[f'pending.{group}'] = reason  # ParameterBinding: the old values act
        return diagnostic_array(self, status.level, 'safety', status.message, values)


def main(args: list[str] | None = None) -> int:
    """Run the ``force_controller`` node."""
    return spin_node(ForceControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
