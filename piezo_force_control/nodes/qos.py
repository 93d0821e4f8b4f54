"""QoS profiles of the system's topics, and the subscriptions the loop nodes share."""

from __future__ import annotations

from collections.abc import Callable

from geometry_msgs.msg import WrenchStamped
from piezo_force_control.messages import topics
from piezo_force_control.nodes.process.intra_process import IntraProcess, raw_subscription
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=topics.CONTROL_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""Per-step control topics: reliable, so that lockstep never loses a step."""


def qos(topic: topics.Topic) -> QoSProfile:
    """Return the QoS profile of a topic (:func:`piezo_force_control.messages.topics.qos_of`)."""
    latched, depth = topics.qos_of(topic)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


def subscribe_samples(node: Node, on_force: Callable[[bytes], None],
                      on_state: Callable[[bytes], None], bus: IntraProcess | None = None
                      ) -> None:
    """
    Subscribe ``node`` to the stage's per-step samples, ``force`` and ``joint_states``.

    Both arrive as serialized CDR (``raw``): the callbacks parse them with
    :mod:`piezo_force_control.messages.cdr`. ``bus``: the process's in-process delivery
    (:mod:`.process.intra_process`), which takes each sample once for all its nodes.
    """
    raw_subscription(node, bus, WrenchStamped, topics.FORCE.name, on_force, qos(topics.FORCE))
    raw_subscription(node, bus, JointState, topics.JOINT_STATES.name, on_state,
                     qos(topics.JOINT_STATES))


def subscribe_setpoint(node: Node, callback: Callable[[float], None]) -> None:
    """
    Subscribe ``node`` to ``force_setpoint``; ``callback(F_d)`` with each value (N).

    rclpy's default profile (:func:`piezo_force_control.messages.topics.qos_of`), what ``ros2 topic
    pub`` and rqt publish with: no ``incompatible QoS`` warning on either side. The price: the
    last value of a latched publisher started before the node does not reach it (the
    parameter ``force_setpoint`` holds until a message arrives).
    """
    def take(msg: Float64) -> None:
        callback(msg.data)

    node.create_subscription(Float64, topics.FORCE_SETPOINT.name, take,
                             qos(topics.FORCE_SETPOINT))
