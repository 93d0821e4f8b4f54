"""The nodes' ``/diagnostics``: topic, report period, QoS, publisher and message."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DIAGNOSTICS_TOPIC = '/diagnostics'
DIAGNOSTICS_PERIOD = 0.1
"""Wall time (s) between two periodic ``/diagnostics`` reports."""
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
HARDWARE_ID = 'piezo_force_control'
"""``/diagnostics`` of the nodes: topic, report period, QoS and hardware_id."""


def diagnostics_publisher(node: Node) -> Publisher:
    """Return a publisher of ``/diagnostics`` (:data:`DIAGNOSTICS_QOS`) for ``node``."""
    return node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)


def diagnostic_array(node: Node, level: int, name: str, message: str,
                     values: dict[str, str]) -> DiagnosticArray:
    """
    Return a ``diagnostic_msgs/DiagnosticArray`` with one status of ``node``.

    The status is named ``'<node name>: <name>'`` with :data:`HARDWARE_ID`; ``level`` is a
    :class:`piezo_force_control.supervision.status.Level` (0 OK, 1 WARN, 2 ERROR), ``values`` its
    key-value pairs. The header is stamped with the node's clock.
    """
    array = DiagnosticArray()
    array.header.stamp = node.get_clock().now().to_msg()
    array.status = [DiagnosticStatus(
        level=bytes([int(level)]), name=f'{node.get_name()}: {name}', message=message,
        hardware_id=HARDWARE_ID,
        values=[KeyValue(key=key, value=value) for key, value in values.items()])]
    return array
