"""
ROS 2 node ``plant_sim``: the simulated stage, and the owner of ``/clock`` in lockstep.

Publishes ``force`` (WrenchStamped) and ``joint_states`` (JointState), ground truth
``sim/disturbance``, ``sim/contact_force`` and ``sim/joint_states`` (while subscribed), all
stamped with the sample time; subscribes ``command`` (the controller's stamped answer).

Lockstep (parameter ``lockstep``, the default), one control period k
(docs/architecture.md, "One lockstep period"):

1. plant: publishes ``/clock = t_k`` (every ``clock_decimation`` steps), ``sim/*``,
   ``joint_states`` and ``force``, all stamped t_k;
2. controller: from the sensors of step k and the observer's terms of d_hat_k (sent after
   step k-1) publishes ``command`` stamped t_k;
3. plant: applies the voltage of the command stamped t_k, and only that one
   (:class:`piezo_force_control.loop.protocol.CommandGate`: a duplicate, late or foreign command is
   dropped and counted), holds it over [t_k, t_k+1] (zero-order hold) and goes to 1 with k+1;
   meanwhile the observer integrates step k and sends the terms of d_hat_{k+1}.

The plant starts once ``force`` and ``joint_states`` have ``startup_subscribers`` subscribers,
``end_of_run`` has ``end_of_run_subscribers`` (``bringup``'s listener among them) and a
``command`` publisher exists; if no command comes within ``resend_timeout`` (a node
restarted, or discovery was late) it sends step k again, which the other nodes answer by stamp
without integrating twice. With ``wait_for_recorder`` it also waits until ``bag_recorder``
reports on ``recorder/recorded_time`` that it is at most ``recorder_window`` steps behind. At
``end_time`` it publishes a last ``/clock`` and ``end_of_run`` (the stamp of its last sample),
and stops; with ``exit_at_end`` it then leaves (with ``wait_for_recorder`` once the recorder
has every sample).

``/diagnostics`` carries the run's state, status ``plant_sim: run`` (level OK): ``state``
(``running``, ``ended`` at ``end_time``, ``stopped`` when it leaves before), ``sim_time_s``
(the sim time reached, s) and ``steps``; reported when the run starts, when it reaches
``end_time`` and when the node leaves (also on SIGINT), not periodically. ``bringup`` takes
the sim time a run reached from it.

Real time (``lockstep: false``): once connected as above (with ``wait_for_recorder``, once the
recorder is ready), a wall-clock timer at ``control_rate`` ticks the stage, which moves for
the whole periods since the last tick with the voltage held (one, or more when a tick comes
late: like a real stage, and as the loops' ZOH designs take the stamps' difference); samples
are stamped with the system time at which they are taken, so that a sample's age is what the
controller's clock says. With ``transport_delay`` 0 each period is
integrated with the newest command (by stamp), whenever it came; with D >= 1 the voltage held
over the period that starts at tick n is the command answering the sample of tick n - D
(:class:`piezo_force_control.loop.delayed_command.DelayedCommand`; the last one is held when it has
not come, a miss), exactly the offline runner's delay line, and each sample's
``joint_states`` carries in ``effort`` the effort T of the command it applies over the period
that starts with it (none before the first), so that the loops know a held command. The
achieved rate, period jitter, latency (p50, p99, max) and the gate's counts (applied, missed,
late; and the periods held from the first applied command on, the loop's own misses) are
logged at ``end_time``. ``realtime_priority``, ``lock_memory`` and ``gc_freeze`` act in real
time only (:func:`piezo_force_control.nodes.process.realtime_setup.realtime_options`).
"""

from __future__ import annotations

import math
import sys
import time

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from piezo_force_control import params
from piezo_force_control.loop.delayed_command import command_gate
from piezo_force_control.loop.protocol import CommandGate, Decision
from piezo_force_control.messages import cdr, topics
from piezo_force_control.nodes.diagnostics import diagnostic_array, diagnostics_publisher
from piezo_force_control.nodes.parameters import ParameterBinding
from piezo_force_control.nodes.process.realtime_setup import realtime_options
from piezo_force_control.nodes.process.spin import spin_node, stop_spin
from piezo_force_control.nodes.qos import qos
from piezo_force_control.supervision.status import Level
from piezo_sim.plant import topics as sim_topics
from piezo_sim.plant.config import config_from_params
from piezo_sim.plant.simulator import PiezoPlant, PlantSample
from piezo_sim.plant.ticks import periods_between
from piezo_sim.plant.timing import TimingRecord
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory


RECORDER_GRACE = 10.0
"""Wall time (s) the plant waits at the end for the recorder to report the last sample."""


def _stamp(nanoseconds: int) -> TimeMsg:
    return TimeMsg(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


class PlantNode(Node):
    """Thin adapter around :class:`piezo_sim.plant.simulator.PiezoPlant`."""

    def __init__(self) -> None:
        super().__init__(params.NODE_PLANT)
        self.parameters = ParameterBinding(self, params.NODE_PLANT, self._on_parameters)
        values = self.parameters.values
        self.plant_values = dict(values)
        self.plant = PiezoPlant(config_from_params(values))
        self.lockstep = values['lockstep']
        self.realtime_options = realtime_options(self, values, not self.lockstep)
        self.period_ns = int(round(1e9 / values['control_rate']))
        self.axis = values['axis']
        self.frame_id = values['frame_id']
        self.clock_decimation = values['clock_decimation']
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        # Real-time sample stamps: system time whatever use_sim_time says (the node clock
        # would stand still at the last /clock, which nobody publishes in real time).
        self._system = Clock(clock_type=ClockType.SYSTEM_TIME)
        self._clock_pub = self.create_publisher(ClockMsg, topics.CLOCK.name, qos(topics.CLOCK))
        self._end_pub = self.create_publisher(TimeMsg, topics.END_OF_RUN.name,
                                              qos(topics.END_OF_RUN))
        self._diagnostics = diagnostics_publisher(self)
        self._pubs = {topic.name: self.create_publisher(
            JointState if topic.type.startswith('sensor_msgs') else WrenchStamped,
            topic.name, qos(topic))
            for topic in (sim_topics.SIM_DISTURBANCE, sim_topics.SIM_CONTACT_FORCE,
                          sim_topics.SIM_JOINT_STATES, topics.JOINT_STATES, topics.FORCE)}
        self._frame = self.frame_id.encode()
        self._joint = values['joint_name'].encode()
        self._axis = cdr.AXES[self.axis]
        self.create_subscription(Vector3Stamped, topics.COMMAND.name, self._on_command,
                                 qos(topics.COMMAND), raw=True)
        self.gate = CommandGate()
        # Real time: the newest command by stamp (transport_delay 0) or the one answering the
        # sample transport_delay ticks old (a stage without an amplifier watchdog holds the
        # last voltage), its latency, and the samples whose answer had not come by the next
        # tick (missed deadlines).
        self.delay = values['transport_delay']
        self.newest = command_gate(self.delay, values['initial_voltage'], math.inf)
        if not values['lockstep'] and self.delay >= 1:  # a late answer plays the law's plan
            self.create_subscription(JointTrajectory, topics.COMMAND_PLAN.name, self._on_plan,
                                     qos(topics.COMMAND_PLAN), raw=True)
        self._decision = Decision(values['initial_voltage'], 'no command')
        self._sent_stamp = -1
        self._answered_stamp = -1
        self._awaiting = False        # lockstep: step k published, command not yet in
        self._started = False
        self._finished = False
        self._sent_at = 0.0
        self._recorded_time = -1.0
        self.timing = TimingRecord(self.period_ns, self.delay)  # real time: the loop's record
        self._born = time.monotonic()
        self._start_ns = 0
        self.exit_code = 0
        self._leaving = False
        self._ended_at = 0.0
        if values['wait_for_recorder']:
            self.create_subscription(Float64, topics.RECORDED_TIME.name, self._on_recorded,
                                     qos(topics.RECORDED_TIME))
        if self.lockstep:
            self.create_timer(0.05, self._poll, clock=self._wall)
        else:
            self.create_timer(1.0 / values['control_rate'], self._tick, clock=self._wall)

    # -- parameters ------------------------------------------------------------------------

    def _on_parameters(self, values: dict, changed: set[str]) -> None:
        built = self.plant_values  # what the stage was built with (a load of a dump: all)
        later = {name for name in changed - {'end_time', 'resend_timeout', 'recorder_window'}
                 if values[name] != built[name]}
        if later:
            self.get_logger().warning(
                f'{", ".join(sorted(later))} changed: they act when the stage is restarted '
                '(a simulated stage is built once)')

    # -- lockstep --------------------------------------------------------------------------

    def _ready(self) -> bool:
        need = self.parameters.values['startup_subscribers']
        sensors = all(self._pubs[t.name].get_subscription_count() >= need
                      for t in (topics.FORCE, topics.JOINT_STATES))
        listeners = (self._end_pub.get_subscription_count()
                     >= self.parameters.values['end_of_run_subscribers'])
        return sensors and listeners and self.count_publishers(topics.COMMAND.name) >= 1

    def _recorder_ok(self) -> bool:
        values = self.parameters.values
        if not values['wait_for_recorder']:
            return True
        lag = values['recorder_window'] * self.period_ns * 1e-9
        return self._recorded_time >= self.plant.steps * self.period_ns * 1e-9 - lag

    def _poll(self) -> None:
        """Start, resend a step whose command is overdue, or resume after the recorder."""
        if self._finished:
            self._end()
            return
        if not self._started:
            if self._ready():
                self._started = True
                self.get_logger().info('all nodes connected: lockstep starts')
                self._report_run('running')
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
        if self._finished:
            self._end()
        elif self.lockstep and self._started and not self._awaiting:
            self._advance()

    def _on_command(self, data: bytes) -> None:
        stamp = cdr.stamp(data)
        voltage, effort, _ = cdr.vector3_values(data)
        if not self.lockstep:
            now = self._system.now().nanoseconds
            self.timing.latency.add((now - stamp) * 1e-9)  # every answer, in time or late
            if self.newest.offer(stamp * 1e-9, voltage, now * 1e-9, effort):
                self._answered_stamp = max(self._answered_stamp, stamp)
            return
        if not self.gate.offer(stamp):
            return  # not the answer to the step sent: a duplicate, late or foreign command
        self._awaiting = False
        self.plant.step(voltage)
        self._advance()

    def _on_plan(self, data: bytes) -> None:
        self.newest.offer_plan(cdr.stamp(data) * 1e-9, cdr.command_plan_values(data))

    def _advance(self) -> None:
        """Publish the current step if the run goes on and the recorder keeps up."""
        if self._end_reached():
            self._end()
            return
        if not self._recorder_ok():
            return  # _on_recorded or _poll resumes
        self._awaiting = True
        self.gate.expect(self._time_ns())
        self._publish(self.plant.sample())

    def _end_reached(self) -> bool:
        end = self.parameters.values['end_time']
        return end > 0.0 and self._time_ns() >= int(round(end * 1e9))

    def _end(self) -> None:
        """
        At ``end_time``: the stage stops; with ``exit_at_end`` the process leaves.

        With ``wait_for_recorder`` it leaves once the recorder reports every sample sent (so
        the bag is complete when the recorder is stopped next), or after
        :data:`RECORDER_GRACE` s without that report.
        """
        values = self.parameters.values
        if not self._finished:
            self._finished = True
            self._ended_at = time.monotonic()
            if self._sent_stamp >= 0:  # the controller's watchdog: the silence is the end
                self._end_pub.publish(_stamp(self._sent_stamp))
            self._report_run('ended')
            if self.lockstep:
                self.get_logger().info(f'end_time {values["end_time"]:g} s reached after '
                                       f'{self.plant.steps} steps')
                self._clock_pub.publish(ClockMsg(clock=_stamp(self._time_ns())))
            else:
                self.get_logger().info(self.timing.report(self.newest.counters))
        if not values['exit_at_end'] or self._leaving:
            return
        if values['wait_for_recorder'] and self._recorded_time < self._sent_stamp * 1e-9:
            if time.monotonic() - self._ended_at < RECORDER_GRACE:
                return  # _on_recorded or the timer comes back
            self.get_logger().warning(f'the recorder did not report the last sample within '
                                      f'{RECORDER_GRACE:g} s: leaving')
        self.finish(0)

    def finish(self, code: int) -> None:
        """End the process with exit code ``code`` (after the current callback)."""
        self.exit_code = code
        self._finished = self._leaving = True
        stop_spin()

    def _report_run(self, state: str) -> None:
        """Publish the run's state and the sim time reached (``plant_sim: run``)."""
        self._diagnostics.publish(diagnostic_array(
            self, Level.OK, 'run', state,
            {'state': state, 'sim_time_s': f'{self._time_ns() * 1e-9:.9f}',
             'steps': str(self.plant.steps)}))

    def destroy_node(self) -> None:
        """Say how far the run got (on stderr, and on ``/diagnostics``), destroy the node."""
        print(f'[{self.get_name()}] stopped at {self._time_ns() * 1e-9:.6f} s of sim '
              f'time, {self.plant.steps} steps', file=sys.stderr, flush=True)
        if self.context.ok():
            self._report_run('ended' if self._end_reached() else 'stopped')
            self._diagnostics.wait_for_all_acked(Duration(seconds=1.0))  # bringup's included
        self._end_pub.wait_for_all_acked(Duration(seconds=1.0))  # end_of_run reached them
        super().destroy_node()

    # -- real time -------------------------------------------------------------------------

    def _tick(self) -> None:
        if self._finished:
            self._end()
            return
        if not self._started and not (self._ready() and (
                self._recorded_time >= 0.0 or not self.parameters.values['wait_for_recorder'])):
            # Real time starts, like lockstep, once the nodes (and a recorder) are connected:
            # a run that started before would lose its first samples from the bag.
            if 0.0 < self.parameters.values['startup_timeout'] < time.monotonic() - self._born:
                self.get_logger().error('the other nodes did not connect within '
                                        'startup_timeout: giving up')
                self.finish(3)
            return
        self.timing.ticks.append(time.monotonic())
        now_ns = self._system.now().nanoseconds
        if self._started:
            if self._answered_stamp < self._sent_stamp:
                self.timing.missed += 1  # the last sample's answer did not come within the period
            if not self.delay:
                self._decision = self.newest.decide(0.0)
            # The stage moves for the time that passed (whole periods, as the loops' ZOH
            # designs take a stamp difference), holding the voltage, like a real stage when
            # a tick comes late: so a sample's stamp and the stage's state agree.
            for _ in range(periods_between(self._sent_stamp, now_ns, self.period_ns)):
                self.plant.step(self._decision.voltage)
        else:
            self._start_ns = self._system.now().nanoseconds
            self._report_run('running')
        self._started = True
        if self._end_reached():
            self._end()
            return
        # Stamped with the real sample time, on the clock the controller ages samples by.
        self._sent_stamp = now_ns
        applied = None
        if self.delay:  # the voltage of the period starting now, filed before the sample goes
            self._decision = self.newest.tick(self._sent_stamp * 1e-9, self._sent_stamp * 1e-9)
            self.timing.note_closed(self.newest.counters)  # the loop closes: (tick, missed)
            if math.isfinite(self._decision.effort):
                applied = self._decision.effort
        self._publish(self.plant.sample(), self._sent_stamp, applied)

    # -- messages --------------------------------------------------------------------------

    def _time_ns(self) -> int:
        return self.plant.steps * self.period_ns

    def _publish(self, sample: PlantSample, stamp_ns: int | None = None,
                 effort: float | None = None) -> None:
        stamp = self._time_ns() if stamp_ns is None else stamp_ns
        self._sent_stamp = stamp
        if self.lockstep and self.plant.steps % self.clock_decimation == 0:
            self._clock_pub.publish(ClockMsg(clock=_stamp(stamp)))
        pubs = self._pubs
        frame, axis = self._frame, self._axis
        velocity = sample.measured_velocity  # NaN where the stage measures none: not sent
        pubs[topics.JOINT_STATES.name].publish(cdr.joint_state(
            stamp, frame, self._joint, sample.measured_position,
            velocity if math.isfinite(velocity) else None, effort))
        pubs[topics.FORCE.name].publish(cdr.wrench(stamp, frame, axis, sample.force))
        self._sent_at = time.monotonic()
        # Ground truth after the sample: the controller computes while it goes out (the
        # recorder stamps it by its header, so the order within the step does not matter).
        for topic, value in ((sim_topics.SIM_DISTURBANCE, sample.disturbance),
                             (sim_topics.SIM_CONTACT_FORCE, sample.contact_force)):
            publisher = pubs[topic.name]
            if publisher.get_subscription_count():  # ground truth costs nothing unrecorded
                publisher.publish(cdr.wrench(stamp, frame, axis, value))
        truth = pubs[sim_topics.SIM_JOINT_STATES.name]
        if truth.get_subscription_count():
            truth.publish(cdr.joint_state(stamp, frame, self._joint, sample.position,
                                          sample.velocity))


def main(args: list[str] | None = None) -> int:
    """Run the ``plant_sim`` node."""
    return spin_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
