"""
ROS 2 node ``disturbance_observer``: the acceleration-free observer (paper eq. 33).

Subscribes ``force``, ``position``, ``velocity`` and ``control_effort``; publishes
``disturbance_estimate`` (N). In lockstep, step k runs when the sensors of step k and the
effort of step k-1 have arrived (see :mod:`piezo_force_control.nodes.sync`).
"""

from __future__ import annotations

from geometry_msgs.msg import WrenchStamped
from piezo_force_control import params, topics
from piezo_force_control.model import Measurement
from piezo_force_control.nodes.common import float_message, ParameterBinding, qos, spin_node
from piezo_force_control.nodes.sync import StepInputs
from piezo_force_control.observer import DisturbanceObserver
from rclpy.node import Node
from rclpy.time import Time
from std_msgs.msg import Float64

SENSORS = ('force', 'position', 'velocity')


class DisturbanceObserverNode(Node):
    """Thin adapter: messages to :class:`DisturbanceObserver.step` and back."""

    def __init__(self) -> None:
        super().__init__(params.NODE_OBSERVER)
        self.parameters = ParameterBinding(self, params.NODE_OBSERVER, self._on_parameters)
        values = self.parameters.values
        self.observer = DisturbanceObserver.from_params(values)
        self.lockstep = values['lockstep']
        self.period = 1.0 / values['control_rate']
        self.inputs = StepInputs(SENSORS + ('effort',))
        self.axis = values['axis']
        self._stamp: int | None = None  # ns of the last processed sample
        self._publisher = self.create_publisher(Float64, topics.DISTURBANCE_ESTIMATE.name,
                                                qos(topics.DISTURBANCE_ESTIMATE))
        self.create_subscription(WrenchStamped, topics.FORCE.name, self._on_force,
                                 qos(topics.FORCE))
        for topic, name in ((topics.POSITION, 'position'), (topics.VELOCITY, 'velocity'),
                            (topics.CONTROL_EFFORT, 'effort')):
            self.create_subscription(Float64, topic.name,
                                     lambda msg, name=name: self._on_value(name, msg.data),
                                     qos(topic))
        self._force_stamp = 0

    def _on_parameters(self, values: dict, changed: set[str]) -> None:
        self.observer.apply_params(values)

    def _on_force(self, msg: WrenchStamped) -> None:
        self._force_stamp = Time.from_msg(msg.header.stamp).nanoseconds
        self._on_value('force', getattr(msg.wrench.force, self.axis))

    def _on_value(self, name: str, value: float) -> None:
        self.inputs.put(name, value)
        self._try_step()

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
            if not first and not inputs.fresh(('effort',)):
                return
        elif not inputs.fresh(('force',)):
            return
        stamp = self._force_stamp
        dt = self.period if (self.lockstep or first) else (stamp - self._stamp) * 1e-9
        values = inputs.values
        estimate = self.observer.step(
            Measurement(values['position'], values['velocity'], values['force']),
            0.0 if first else values['effort'], dt)
        self._stamp = stamp
        inputs.consume()
        self._publisher.publish(float_message(estimate))


def main(args: list[str] | None = None) -> int:
    """Run the ``disturbance_observer`` node."""
    return spin_node(DisturbanceObserverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
