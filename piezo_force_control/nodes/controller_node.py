"""
ROS 2 node ``force_controller``: robust impedance, impedance-only or PI force control.

Subscribes ``force``, ``position``, ``velocity``, ``disturbance_estimate`` and
``force_setpoint``; publishes ``control_effort`` (N, the paper's T) and then
``voltage_command`` (V). In lockstep, step k runs when the sensors and the disturbance
estimate of step k have arrived (see :mod:`piezo_force_control.nodes.sync`). The parameter
``mode`` switches the law at run time with a bumpless hand-over.
"""

from __future__ import annotations

from geometry_msgs.msg import WrenchStamped
from piezo_force_control import params, topics
from piezo_force_control.controllers import Command, ForceController
from piezo_force_control.model import Measurement
from piezo_force_control.nodes.common import float_message, ParameterBinding, qos, spin_node
from piezo_force_control.nodes.sync import StepInputs
from rclpy.node import Node
from rclpy.time import Time
from std_msgs.msg import Float64

INPUTS = ('force', 'position', 'velocity', 'disturbance')


class ForceControllerNode(Node):
    """Thin adapter: messages to :class:`ForceController.step` and back."""

    def __init__(self) -> None:
        super().__init__(params.NODE_CONTROLLER)
        self.parameters = ParameterBinding(self, params.NODE_CONTROLLER, self._on_parameters)
        values = self.parameters.values
        self.controller = ForceController.from_params(values)
        self.setpoint = values['force_setpoint']
        self.lockstep = values['lockstep']
        self.period = 1.0 / values['control_rate']
        self.axis = values['axis']
        self.inputs = StepInputs(INPUTS)
        self._stamp: int | None = None
        self._force_stamp = 0
        self._last: Command | None = None
        self._effort = self.create_publisher(Float64, topics.CONTROL_EFFORT.name,
                                             qos(topics.CONTROL_EFFORT))
        self._voltage = self.create_publisher(Float64, topics.VOLTAGE_COMMAND.name,
                                              qos(topics.VOLTAGE_COMMAND))
        self.create_subscription(WrenchStamped, topics.FORCE.name, self._on_force,
                                 qos(topics.FORCE))
        for topic, name in ((topics.POSITION, 'position'), (topics.VELOCITY, 'velocity'),
                            (topics.DISTURBANCE_ESTIMATE, 'disturbance')):
            self.create_subscription(Float64, topic.name,
                                     lambda msg, name=name: self._on_value(name, msg.data),
                                     qos(topic))
        self.create_subscription(Float64, topics.FORCE_SETPOINT.name, self._on_setpoint,
                                 qos(topics.FORCE_SETPOINT))

    def _on_parameters(self, values: dict, changed: set[str]) -> None:
        self.controller.apply_params(values)
        if 'force_setpoint' in changed:
            self.setpoint = values['force_setpoint']

    def _on_setpoint(self, msg: Float64) -> None:
        self.setpoint = msg.data

    def _on_force(self, msg: WrenchStamped) -> None:
        self._force_stamp = Time.from_msg(msg.header.stamp).nanoseconds
        self._on_value('force', getattr(msg.wrench.force, self.axis))

    def _on_value(self, name: str, value: float) -> None:
        self.inputs.put(name, value)
        self._try_step()

    def _try_step(self) -> None:
        inputs = self.inputs
        if self.lockstep:
            if not inputs.fresh(INPUTS):
                return
            if self._force_stamp == self._stamp and self._last is not None:
                inputs.consume()
                self._send(self._last)  # the plant re-sent a step it had no command for
                return
        elif not inputs.fresh(('force',)):
            return
        values = inputs.values
        if any(value != value for value in values.values()):
            return  # an input has never arrived (real-time start-up)
        stamp = self._force_stamp
        first = self._stamp is None
        dt = self.period if (self.lockstep or first) else (stamp - self._stamp) * 1e-9
        command = self.controller.step(
            Measurement(values['position'], values['velocity'], values['force']),
            self.setpoint, values['disturbance'], dt)
        self._stamp = stamp
        self._last = command
        inputs.consume()
        self._send(command)

    def _send(self, command: Command) -> None:
        # The voltage first: it is what the plant waits for. The observer needs the effort only
        # for its next step, and waits for it (sync.py).
        self._voltage.publish(float_message(command.voltage))
        self._effort.publish(float_message(command.effort))


def main(args: list[str] | None = None) -> int:
    """Run the ``force_controller`` node."""
    return spin_node(ForceControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
