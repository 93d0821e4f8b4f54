"""
ROS 2 node ``excite``: plays identification signals in answer to every sample.

Subscribes ``force`` and ``joint_states``; publishes ``command`` stamped with the sample it
answers (vector.x = the excitation voltage, vector.y = vector.z = 0: no effort, no estimate)
and ``voltage_command`` (V) while something subscribes to it. It answers like a controller,
so it runs in lockstep against ``plant_sim`` and in real time against a hardware bridge
unchanged. The signal and its force-limit latch are
:class:`piezo_force_control.stage_id.excitation.ExciteLoop`; ``bag_recorder`` records the run for
``identify``.
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from piezo_force_control import params
from piezo_force_control.messages import cdr, topics
from piezo_force_control.nodes.parameters import ParameterBinding
from piezo_force_control.nodes.process.intra_process import (IntraProcess, raw_publisher,
                                                             raw_subscription)
from piezo_force_control.nodes.process.spin import spin_node
from piezo_force_control.nodes.qos import qos
from piezo_force_control.stage_id.excitation import ExciteAnswer, ExciteLoop
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64


class ExciteNode(Node):
    """Thin adapter: stamped samples to :class:`ExciteLoop`, its voltages back as commands."""

    def __init__(self, intra_process: IntraProcess | None = None, **options: Any) -> None:
        # intra_process: composed with bag_recorder, which takes the samples and the commands
        # from this node by a direct call (nodes.process.intra_process).
        super().__init__(params.NODE_EXCITE, **options)
        self.parameters = ParameterBinding(self, params.NODE_EXCITE)
        values = self.parameters.values
        self.loop = ExciteLoop(values)
        self.axis = cdr.AXES[values['axis']]
        self._reported = ''
        self._ready = False
        self._command = raw_publisher(self, intra_process, Vector3Stamped, topics.COMMAND.name,
                                      qos(topics.COMMAND))
        self._voltage = self.create_publisher(Float64, topics.VOLTAGE_COMMAND.name,
                                              qos(topics.VOLTAGE_COMMAND))
        raw_subscription(self, intra_process, WrenchStamped, topics.FORCE.name, self._on_force,
                         qos(topics.FORCE))
        raw_subscription(self, intra_process, JointState, topics.JOINT_STATES.name,
                         self._on_state, qos(topics.JOINT_STATES))
        self.get_logger().info(f'excitation of {self.loop.excitation.duration:g} s, then '
                               f'{self.loop.excitation.voltage_min:g} V')

    def _connected(self) -> bool:
        # Until every reader of `command` (plant, recorder) is matched, a sample is dropped:
        # the plant sends it again (resend_timeout) and the recording misses no command. A
        # reader in this process (composed) needs no match.
        if self._ready:
            return True
        need = self.parameters.values['excite.command_subscribers']
        self._ready = self._command.get_subscription_count() >= need
        return self._ready

    def _on_force(self, data: bytes) -> None:
        if self._connected():
            self._send(self.loop.on_force(cdr.stamp(data), cdr.wrench_force(data, self.axis)))

    def _on_state(self, data: bytes) -> None:
        if self._connected():
            position, velocity = cdr.joint_state_values(data)
            self._send(self.loop.on_state(cdr.stamp(data), position, velocity))

    def _send(self, answers: list[ExciteAnswer]) -> None:
        for answer in answers:
            self._command.publish(cdr.vector3(answer.stamp, b'', answer.voltage, 0.0, 0.0))
            if self._voltage.get_subscription_count():
                self._voltage.publish(cdr.float64(answer.voltage))
        if self.loop.latched and self.loop.latched != self._reported:
            self._reported = self.loop.latched
            self.get_logger().error(f'excitation stopped: {self.loop.latched}; commanding '
                                    f'{self.loop.excitation.voltage_min:g} V')


def main(args: list[str] | None = None) -> int:
    """Run the ``excite`` node."""
    return spin_node(ExciteNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
