"""
rosbags ``Qos`` records of offered QoS profiles, for a bag's ``offered_qos_profiles``.

One place for the conversion: ``bag_recorder`` stores the profiles its publishers offer
(:func:`from_profile`), :func:`piezo_force_control.evaluation.bag.write_trace` the profiles
the system's nodes offer (:func:`for_topic`, the same as
:func:`piezo_force_control.nodes.qos.qos`). ROS-free: a profile is read by its attributes.
"""

from __future__ import annotations

from typing import Any

from piezo_force_control.messages import topics
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

INFINITE = QosTime(2147483647, 4294967295)
"""rmw's "infinite" duration as rosbag2 writes it (s, ns)."""

_FAR = 2 ** 63 - 1


def qos_time(nanoseconds: int) -> QosTime:
    """Return a duration (ns) as a ``QosTime``; negative or >= 2**63 - 1 ns is infinite."""
    if nanoseconds >= _FAR or nanoseconds < 0:
        return INFINITE
    return QosTime(nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000)


def from_profile(profile: Any) -> Qos:
    """
    Return the ``Qos`` of an rclpy ``QoSProfile`` (e.g. an offered one from the graph).

    The policies keep their rmw values (rosbags' enums number them alike); durations
    (``rclpy.duration.Duration``) are converted by :func:`qos_time`.
    """
    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               qos_time(profile.deadline.nanoseconds), qos_time(profile.lifespan.nanoseconds),
               QosLiveliness(int(profile.liveliness)),
               qos_time(profile.liveliness_lease_duration.nanoseconds),
               bool(profile.avoid_ros_namespace_conventions))


def for_topic(topic: topics.Topic) -> Qos:
    """
    Return the ``Qos`` the system's publishers offer on ``topic``.

    Reliable, keep last, durability and depth of
    :func:`piezo_force_control.messages.topics.qos_of`. Durations infinite, liveliness automatic.
    """
    latched, depth = topics.qos_of(topic)
    durability = QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE
    return Qos(QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE, durability, INFINITE, INFINITE,
               QosLiveliness.AUTOMATIC, INFINITE, False)
