"""
ROS 2 node ``stage_bridge``: a real (or emulated) stage in real time.

Each period of a wall-clock loop at ``control_rate`` (its own thread) it reads one sample
through the driver named by ``driver`` and publishes ``force`` and ``joint_states``, both
stamped with the sample time; it applies ``command`` (vector.x, V) through the command gate:
the newest one (``transport_delay`` 0) or the one answering the sample read ``transport_delay``
periods before, the last one held when it has not come (counted: ``commands_missed``);
out-of-order, late and non-finite commands are ignored, and without a fresh one within
``command_timeout`` the safe voltage applies. The safe voltage is also commanded on start, on
a device error and on SIGINT/SIGTERM. ``/diagnostics`` reports the achieved rate, missed
deadlines, latency (receipt time minus command stamp, p50/p99/max), device errors,
counters and ``loop_closed`` (``true`` from the first accepted command other than the safe
voltage on, reported at once; ``bringup --stage`` starts its clock there).
``realtime_priority``, ``lock_memory`` and ``gc_freeze`` apply to its process (the loop thread
included) once it is built
(:func:`piezo_force_control.nodes.process.realtime_setup.start_realtime`).

Exit codes: 0 (signal or ``duration``), 2 (bad parameters or a configuration the device
contradicts), 3 (device unreachable at start), 4 (connection lost, reconnection failed).
The logic is ROS-free in :mod:`piezo_force_control.hardware`.
"""

from __future__ import annotations

import math
import sys
import threading
import time
import traceback

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from piezo_force_control import params
from piezo_force_control.hardware.bridge import StageBridge
from piezo_force_control.hardware.driver import (ConnectError, ConnectionLost, DriverError,
                                                 make_driver, Sample)
from piezo_force_control.hardware.loop import DeadlineClock, LatencyStats
from piezo_force_control.messages import cdr, topics
from piezo_force_control.nodes.diagnostics import (diagnostic_array, DIAGNOSTICS_PERIOD,
                                                   DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC)
from piezo_force_control.nodes.parameters import ParameterBinding
from piezo_force_control.nodes.process.realtime_setup import realtime_options
from piezo_force_control.nodes.process.spin import spin_node, stop_spin
from piezo_force_control.nodes.qos import qos
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

EXIT_UNREACHABLE = 3
EXIT_CONNECTION_LOST = 4


def _stamp(seconds: float) -> TimeMsg:
    nanoseconds = int(round(seconds * 1e9))
    return TimeMsg(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


class StageBridgeNode(Node):
    """Thin adapter around :class:`piezo_force_control.hardware.bridge.StageBridge`."""

    def __init__(self) -> None:
        super().__init__(params.NODE_BRIDGE)
        values = ParameterBinding(self, params.NODE_BRIDGE).values
        self.exit_code = 0
        self.realtime_options = realtime_options(self, values, True)  # always real time
        driver = make_driver(values)
        try:
            self.limits = driver.open()
        except ConnectError as error:
            print(f'[FATAL] stage_bridge: {error}', file=sys.stderr, flush=True)
            raise SystemExit(EXIT_UNREACHABLE)
        except DriverError as error:
            raise ValueError(f'stage_bridge: {error}') from None  # exit code 2
        self.bridge = StageBridge(driver, values)
        self.values = values
        self.period = 1.0 / values['control_rate']
        self.latency = LatencyStats()
        self._force = WrenchStamped()
        self._force.header.frame_id = values['frame_id']
        self._joints = JointState(name=[values['joint_name']])
        self._joints.header.frame_id = values['frame_id']
        self._pub_force = self.create_publisher(WrenchStamped, topics.FORCE.name,
                                                qos(topics.FORCE))
        self._pub_joints = self.create_publisher(JointState, topics.JOINT_STATES.name,
                                                 qos(topics.JOINT_STATES))
        self._diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                  DIAGNOSTICS_QOS)
        self.create_subscription(Vector3Stamped, topics.COMMAND.name, self._on_command,
                                 qos(topics.COMMAND))
        if values['transport_delay'] >= 1:  # a late answer plays the law's plan
            self.create_subscription(JointTrajectory, topics.COMMAND_PLAN.name, self._on_plan,
                                     qos(topics.COMMAND_PLAN), raw=True)
        self.create_timer(DIAGNOSTICS_PERIOD, self._report,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'{values["driver"]}: {self.limits.identification}; voltage '
                               f'[{self.limits.voltage_min:g}, {self.limits.voltage_max:g}] V; '
                               f'safe voltage {values["safe_voltage"]:g} V')
        self._loop_closed = False
        self._faults_reported = 0  # device errors and reconnections already reported ERROR
        self.clock = DeadlineClock(self.period, time.monotonic())
        self._end = self.create_publisher(TimeMsg, topics.END_OF_RUN.name,
                                          qos(topics.END_OF_RUN))
        self._last_stamp: TimeMsg | None = None
        self._recorder_ready = threading.Event()
        if values['wait_for_recorder']:
            self.create_subscription(Float64, topics.RECORDED_TIME.name, self._on_recorded,
                                     qos(topics.RECORDED_TIME))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='stage_bridge-loop', daemon=True)
        self._thread.start()

    def _on_plan(self, data: bytes) -> None:
        ns = cdr.stamp(data)
        stamp = ns // 1_000_000_000 + (ns % 1_000_000_000) * 1e-9  # as _on_command reads it
        self.bridge.gate.offer_plan(stamp, cdr.command_plan_values(data))

    def _on_command(self, msg: Vector3Stamped) -> None:
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        received = time.time()
        if self.bridge.gate.offer(stamp, msg.vector.x, time.monotonic(), msg.vector.y):
            self.latency.add(received - stamp)
            if not self._loop_closed and msg.vector.x != self.values['safe_voltage']:
                self._loop_closed = True
                self.get_logger().info('loop closed: first command other than the safe voltage')
                self._report()

    def _publish(self, sample: Sample) -> None:
        stamp = _stamp(sample.time)
        self._force.header.stamp = stamp
        setattr(self._force.wrench.force, self.values['axis'], sample.force)
        self._joints.header.stamp = stamp
        self._joints.position = [sample.position]
        self._joints.velocity = [sample.velocity] if math.isfinite(sample.velocity) else []
        effort = self.bridge.last_decision.effort  # applied from this sample on (gate's)
        self._joints.effort = [effort] if math.isfinite(effort) else []
        self._pub_force.publish(self._force)
        self._pub_joints.publish(self._joints)
        self._last_stamp = stamp

    def _on_recorded(self, msg: Float64) -> None:
        if msg.data >= 0.0:  # the recorder's subscriptions all matched
            self._recorder_ready.set()

    def _wait_for_subscribers(self) -> None:
        """Hold the safe voltage (commanded on open) until the nodes have subscribed."""
        need = self.values['startup_subscribers']
        recorder = self.values['wait_for_recorder']
        publishers = (self._pub_force, self._pub_joints)
        while (need or recorder) and not self._stop.is_set():
            if (min(p.get_subscription_count() for p in publishers) >= need
                    and (not recorder or self._recorder_ready.is_set())):
                self.get_logger().info(f'{need} subscriber(s) connected'
                                       f'{" and the recorder ready" if recorder else ""}: '
                                       'the loop starts')
                break
            self._stop.wait(0.01)
        self.clock = DeadlineClock(self.period, time.monotonic())

    def _run(self) -> None:
        duration = self.values['duration']
        self._wait_for_subscribers()
        while not self._stop.is_set():
            delay = self.clock.delay(time.monotonic())
            if delay > 0.0 and self._stop.wait(delay):
                break
            now = time.monotonic()
            self.clock.tick(now)
            try:
                sample = self.bridge.step()
                if sample is not None:
                    self._publish(sample)
            except ConnectionLost as error:
                print(f'[FATAL] stage_bridge: {error}', file=sys.stderr, flush=True)
                self._finish(EXIT_CONNECTION_LOST)
                return
            except Exception:  # a publish racing the shutdown, or a bug: stop safely
                if rclpy.ok():
                    traceback.print_exc()
                    self._finish(1)
                return
            if duration and now - self.clock.start >= duration:
                self.get_logger().info(f'end of run: duration {duration:g} s reached')
                if self._last_stamp is not None:  # the silence that follows is the end
                    self._end.publish(self._last_stamp)
                self._finish(0)
                return

    def _finish(self, code: int) -> None:
        # From the loop's thread: spin_node's spin ends after its current callback.
        self.exit_code = code
        self._stop.set()
        stop_spin()

    def _report(self) -> None:
        if not self.context.ok():  # shutting down: the publisher may be gone
            return
        bridge, decision = self.bridge, self.bridge.last_decision
        p50, p99, top = self.latency.percentiles(50.0, 99.0, 100.0)
        faults = bridge.counters['device_errors'] + bridge.counters['reconnects']
        fresh_fault, self._faults_reported = faults > self._faults_reported, faults
        level = 2 if fresh_fault or decision.reason in ('device error', 'reconnecting') else (
            int(decision.safe))
        values = {'driver': self.values['driver'], 'device': self.limits.identification,
                  'voltage_range': f'[{self.limits.voltage_min:g}, {self.limits.voltage_max:g}]',
                  'applied_voltage': f'{bridge.applied:.6g}', 'state': decision.reason,
                  'rate': f'{self.clock.rate(time.monotonic()):.1f}',
                  'missed_deadlines': str(self.clock.missed),
                  'latency_p50_ms': f'{p50 * 1e3:.3f}', 'latency_p99_ms': f'{p99 * 1e3:.3f}',
                  'latency_max_ms': f'{top * 1e3:.3f}',
                  'last_error': bridge.last_error,
                  'loop_closed': str(self._loop_closed).lower()}
        counts = {**bridge.counters, **bridge.driver.counters(),
                  **{f'commands_{k}': v for k, v in bridge.gate.counters.items()}}
        values.update({k: str(v) for k, v in counts.items()})
        message = bridge.last_error if level == 2 else decision.reason
        self._diagnostics.publish(diagnostic_array(self, level, 'stage', message, values))

    def destroy_node(self) -> None:
        """Stop the loop, command the safe voltage, close the driver."""
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        self.bridge.shutdown()
        self._end.wait_for_all_acked(Duration(seconds=1.0))
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run ``stage_bridge`` until SIGINT/SIGTERM, ``duration`` or a fatal fault."""
    return spin_node(StageBridgeNode, args)


if __name__ == '__main__':
    sys.exit(main())
