"""
ROS 2 node ``plant_sim``: the simulated stage, and the owner of ``/clock`` in lockstep.

Publishes ``force`` (WrenchStamped), ``position``, ``velocity``, ground truth
``sim/disturbance`` and ``sim/contact_force``; subscribes ``voltage_command``.

Lockstep (parameter ``lockstep``, the default), one control period k:

1. plant: publishes ``/clock = t_k``, then ``sim/*``, ``position``, ``velocity`` and last
   ``force`` (header stamp t_k), all of step k;
2. observer: with its state from k-1 and ``control_effort`` T_{k-1}, publishes
   ``disturbance_estimate`` d_hat_k;
3. controller: from the sensors of step k and d_hat_k publishes ``control_effort`` T_k, then
   ``voltage_command`` v_k;
4. observer: holds T_k for its step k+1;
5. plant: on v_k holds it over [t_k, t_k+1] (zero-order hold), then goes to 1 with k+1.

Nothing of step k+1 is sent before v_k arrives, so each node can take "the newest value of
every input" as the inputs of one step (:mod:`piezo_force_control.nodes.sync`). The plant
starts once every sensor topic has ``startup_subscribers`` subscribers and a
``voltage_command`` publisher exists; if no command comes within ``resend_timeout`` (a node
restarted, or discovery was late) it sends step k again, which the other nodes answer without
integrating twice. With ``wait_for_recorder`` it also waits until ``bag_recorder`` reports on
``recorder/recorded_time`` that it is at most ``recorder_window`` steps behind. At
``end_time`` it publishes a last ``/clock`` and stops.

Real time (``lockstep: false``): a wall-clock timer at ``control_rate`` advances the stage one
period per tick with the newest voltage; the achieved rate and period jitter are logged at
``end_time``.
"""

from __future__ import annotations

import time

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import WrenchStamped
import numpy as np
from piezo_force_control import params, topics
from piezo_force_control.nodes.common import ParameterBinding, qos, spin_node
from piezo_sim.plant import config_from_params, PiezoPlant, PlantSample
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64


def _stamp(nanoseconds: int) -> TimeMsg:
    return TimeMsg(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


class PlantNode(Node):
    """Thin adapter around :class:`piezo_sim.plant.PiezoPlant`."""

    def __init__(self) -> None:
        super().__init__(params.NODE_PLANT)
        self.parameters = ParameterBinding(self, params.NODE_PLANT, self._on_parameters)
        values = self.parameters.values
        self.plant = PiezoPlant(config_from_params(values))
        self.lockstep = values['lockstep']
        self.period_ns = int(round(1e9 / values['control_rate']))
        self.axis = values['axis']
        self.frame_id = values['frame_id']
        self.clock_decimation = values['clock_decimation']
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._clock_pub = self.create_publisher(ClockMsg, topics.CLOCK.name, qos(topics.CLOCK))
        self._pubs = {topic.name: self.create_publisher(
            WrenchStamped if topic is topics.FORCE else Float64, topic.name, qos(topic))
            for topic in (topics.SIM_DISTURBANCE, topics.SIM_CONTACT_FORCE, topics.POSITION,
                          topics.VELOCITY, topics.FORCE)}
        self._force_msg = WrenchStamped()
        self._force_msg.header.frame_id = self.frame_id
        self.create_subscription(Float64, topics.VOLTAGE_COMMAND.name, self._on_voltage,
                                 qos(topics.VOLTAGE_COMMAND))
        self._voltage = self.plant.voltage
        self._awaiting = False        # lockstep: step k published, command not yet in
        self._started = False
        self._finished = False
        self._sent_at = 0.0
        self._recorded_time = -1.0
        self._ticks: list[float] = []
        self._born = time.monotonic()
        self._start_ns = 0
        self.exit_code = 0
        if values['wait_for_recorder']:
            self.create_subscription(Float64, topics.RECORDED_TIME.name, self._on_recorded,
                                     qos(topics.RECORDED_TIME))
        if self.lockstep:
            self.create_timer(0.05, self._poll, clock=self._wall)
        else:
            self.create_timer(1.0 / values['control_rate'], self._tick, clock=self._wall)

    # -- parameters ------------------------------------------------------------------------

    def _on_parameters(self, values: dict, changed: set[str]) -> None:
        if changed - {'end_time', 'resend_timeout', 'recorder_window'}:
            self.get_logger().warning(
                f'{", ".join(sorted(changed))} changed: they act when the stage is restarted '
                '(a simulated stage is built once)')

    # -- lockstep --------------------------------------------------------------------------

    def _ready(self) -> bool:
        need = self.parameters.values['startup_subscribers']
        sensors = all(self._pubs[t.name].get_subscription_count() >= need
                      for t in (topics.FORCE, topics.POSITION, topics.VELOCITY))
        return sensors and self.count_publishers(topics.VOLTAGE_COMMAND.name) >= 1

    def _recorder_ok(self) -> bool:
        values = self.parameters.values
        if not values['wait_for_recorder']:
            return True
        lag = values['recorder_window'] * self.period_ns * 1e-9
        return self._recorded_time >= self.plant.steps * self.period_ns * 1e-9 - lag

    def _poll(self) -> None:
        """Start, resend a step whose command is overdue, or resume after the recorder."""
        if self._finished:
            return
        if not self._started:
            if self._ready():
                self._started = True
                self.get_logger().info('all nodes connected: lockstep starts')
                self._advance()
            elif 0.0 < self.parameters.values['startup_timeout'] < time.monotonic() - self._born:
                self.get_logger().error('the other nodes did not connect within '
                                        'startup_timeout: giving up')
                self.finish(3)
            return
        if self._awaiting:
            overdue = time.monotonic() - self._sent_at > self.parameters.values['resend_timeout']
            if overdue:
                self.get_logger().warning(f'no command for t = {self._time_ns() * 1e-9:.4f} s '
                                          'within resend_timeout: sending the step again')
                self._publish(self.plant.sample())
        else:
            self._advance()

    def _on_recorded(self, msg: Float64) -> None:
        self._recorded_time = msg.data
        if self._started and not self._awaiting and not self._finished:
            self._advance()

    def _on_voltage(self, msg: Float64) -> None:
        if not self.lockstep:
            self._voltage = msg.data
            return
        if not self._awaiting:
            return  # a duplicate answer to a re-sent step
        self._awaiting = False
        self.plant.step(msg.data)
        self._advance()

    def _advance(self) -> None:
        """Publish the current step if the run goes on and the recorder keeps up."""
        end = self.parameters.values['end_time']
        if end > 0.0 and self._time_ns() >= int(round(end * 1e9)):
            self._finished = True
            self.get_logger().info(f'end_time {end:g} s reached after {self.plant.steps} steps')
            self._clock_pub.publish(ClockMsg(clock=_stamp(self._time_ns())))
            if self.parameters.values['exit_at_end']:
                self.finish(0)
            return
        if not self._recorder_ok():
            return  # _on_recorded or _poll resumes
        self._awaiting = True
        self._publish(self.plant.sample())

    def finish(self, code: int) -> None:
        """End the process with exit code ``code`` (after the current callback)."""
        self.exit_code = code
        self.context.try_shutdown()

    # -- real time -------------------------------------------------------------------------

    def _tick(self) -> None:
        self._ticks.append(time.monotonic())
        if self._started:
            self.plant.step(self._voltage)
        else:
            self._start_ns = self.get_clock().now().nanoseconds
        self._started = True
        end = self.parameters.values['end_time']
        if end > 0.0 and self._time_ns() >= int(round(end * 1e9)):
            self.get_logger().info(self.timing_report())
            if self.parameters.values['exit_at_end']:
                self.finish(0)
            return
        # Stamped on the fixed grid start + k period: the stage moves exactly one period per
        # tick, so a late tick must not look like a longer period to the controller.
        self._publish(self.plant.sample(), self._start_ns + self._time_ns())

    def timing_report(self) -> str:
        """Return the achieved rate and period jitter of real-time mode."""
        ticks = np.diff(np.asarray(self._ticks))
        if ticks.size < 2:
            return 'real-time: too few ticks to report'
        nominal = self.period_ns * 1e-9
        jitter = np.abs(ticks - nominal) * 1e6
        return (f'real-time: {1.0 / np.mean(ticks):.1f} Hz achieved of {1.0 / nominal:.1f} Hz, '
                f'period jitter p50 {np.percentile(jitter, 50):.1f} us, '
                f'p99 {np.percentile(jitter, 99):.1f} us over {ticks.size} periods')

    # -- messages --------------------------------------------------------------------------

    def _time_ns(self) -> int:
        return self.plant.steps * self.period_ns

    def _publish(self, sample: PlantSample, stamp_ns: int | None = None) -> None:
        stamp = _stamp(self._time_ns() if stamp_ns is None else stamp_ns)
        if self.lockstep and self.plant.steps % self.clock_decimation == 0:
            self._clock_pub.publish(ClockMsg(clock=stamp))
        pubs = self._pubs
        for topic, value in ((topics.SIM_DISTURBANCE, sample.disturbance),
                             (topics.SIM_CONTACT_FORCE, sample.contact_force)):
            publisher = pubs[topic.name]
            if publisher.get_subscription_count():  # ground truth costs nothing unrecorded
                publisher.publish(Float64(data=value))
        pubs[topics.POSITION.name].publish(Float64(data=sample.position))
        pubs[topics.VELOCITY.name].publish(Float64(data=sample.velocity))
        msg = self._force_msg
        msg.header.stamp = stamp
        setattr(msg.wrench.force, self.axis, sample.force)
        pubs[topics.FORCE.name].publish(msg)
        self._sent_at = time.monotonic()


def main(args: list[str] | None = None) -> int:
    """Run the ``plant_sim`` node."""
    return spin_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
