"""
The ``command_plan`` message: the law's commands for the periods after one answer.

A ``trajectory_msgs/JointTrajectory`` whose header stamp is the stamp of the step the answer
answers (as ``command``'s); point i is the command for the (i + 1)-th period after that
answer's period: ``positions = [voltage]`` (V), ``effort = [T]`` (N), ``time_from_start =
(i + 1) dt``. ``joint_names`` is empty: the values are of the stage's one driven axis.
"""

from __future__ import annotations

from collections.abc import Sequence

from builtin_interfaces.msg import Duration, Time
from piezo_force_control.controllers import Command
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def plan_message(stamp_ns: int, plan: Sequence[Command], period: float) -> JointTrajectory:
    """Return the ``command_plan`` message of ``plan`` answering step ``stamp_ns`` (ns)."""
    message = JointTrajectory()
    message.header.stamp = Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    for i, command in enumerate(plan):
        offset = int(round((i + 1) * period * 1e9))
        message.points.append(JointTrajectoryPoint(
            positions=[command.voltage], effort=[command.effort],
            time_from_start=Duration(sec=offset // 1_000_000_000,
                                     nanosec=offset % 1_000_000_000)))
    return message


def plan_of(message: JointTrajectory) -> tuple[float, list[tuple[float, float]]]:
    """
    Return the stamp (s) and the plan [(voltage V, effort N), ...] of a ``command_plan``.

    A point without exactly one position and one effort makes the plan non-finite (NaN), so
    the command gate drops it whole.
    """
    stamp = message.header.stamp
    plan = [(float(p.positions[0]), float(p.effort[0]))
            if len(p.positions) == 1 and len(p.effort) == 1 else (float('nan'),) * 2
            for p in message.points]
    return (stamp.sec * 1_000_000_000 + stamp.nanosec) * 1e-9, plan
