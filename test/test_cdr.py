"""The hand-written CDR of the per-step messages against rclpy's own serialization."""

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from piezo_force_control.messages import cdr
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

STAMPS = [0, 1, 999_999_999, 1_000_000_000, 12_345_678_901_234]
FRAMES = [b'', b'a', b'ab', b'abc', b'piezo_tip', b'frame_of_seven_']


def _time(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('stamp', STAMPS)
def test_wrench_round_trips_through_rclpy(stamp, frame):
    for axis, name in enumerate('xyz'):
        data = cdr.wrench(stamp, frame, axis, -1.25e-3)
        msg = deserialize_message(data, WrenchStamped)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(stamp, 10**9)
        assert msg.header.frame_id == frame.decode()
        assert getattr(msg.wrench.force, name) == -1.25e-3
        assert sum(abs(v) for v in (msg.wrench.force.x, msg.wrench.force.y,
                                    msg.wrench.force.z)) == 1.25e-3
        ours = cdr.wrench_force(serialize_message(msg), axis)
        assert ours == -1.25e-3
        assert cdr.stamp(serialize_message(msg)) == stamp


@pytest.mark.parametrize('frame', FRAMES)
def test_vector3_round_trips_through_rclpy(frame):
    data = cdr.vector3(STAMPS[-1], frame, 1.5, -2.5, 3.25e-9)
    msg = deserialize_message(data, Vector3Stamped)
    assert (msg.vector.x, msg.vector.y, msg.vector.z) == (1.5, -2.5, 3.25e-9)
    assert msg.header.frame_id == frame.decode()
    assert cdr.vector3_values(serialize_message(msg)) == (1.5, -2.5, 3.25e-9)


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('name', [b'z', b'piezo_z', b'abcd'])
@pytest.mark.parametrize('velocity', [None, -3.5e-4])
@pytest.mark.parametrize('effort', [None, 0.0375])
def test_joint_state_round_trips_through_rclpy(frame, name, velocity, effort):
    data = cdr.joint_state(STAMPS[2], frame, name, 2.5e-5, velocity, effort)
    msg = deserialize_message(data, JointState)
    assert list(msg.name) == [name.decode()]
    assert list(msg.position) == [2.5e-5]
    assert list(msg.velocity) == ([] if velocity is None else [velocity])
    assert list(msg.effort) == ([] if effort is None else [effort])
    position, measured = cdr.joint_state_values(serialize_message(msg))
    assert position == 2.5e-5
    assert (math.isnan(measured) if velocity is None else measured == velocity)
    applied = cdr.joint_state_effort(serialize_message(msg))
    assert (math.isnan(applied) if effort is None else applied == effort)


def test_joint_state_of_a_foreign_publisher_with_several_joints_reads_the_first():
    msg = JointState(name=['a', 'bb'], position=[1.0, 2.0], velocity=[3.0, 4.0],
                     effort=[5.0, 6.0])
    msg.header.stamp = _time(7)
    assert cdr.joint_state_values(serialize_message(msg)) == (1.0, 3.0)
    assert cdr.joint_state_effort(serialize_message(msg)) == 5.0


def test_float64_round_trips_through_rclpy():
    assert deserialize_message(cdr.float64(0.05), Float64).data == 0.05
    assert cdr.float64_value(serialize_message(Float64(data=-7.5))) == -7.5


def test_a_command_plan_round_trips_through_rclpy():
    plan = [(1.5, 0.25), (-2.0, 0.125), (3.25, 1e-3)]
    stamp_ns, period_ns = 1_765_881_234_000_000_123, 1_000_000
    message = deserialize_message(cdr.command_plan(stamp_ns, plan, period_ns), JointTrajectory)
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == (1_765_881_234, 123)
    assert [(list(p.positions), list(p.effort), list(p.velocities), list(p.accelerations),
             p.time_from_start.nanosec) for p in message.points] == [
        ([v], [e], [], [], (i + 1) * period_ns) for i, (v, e) in enumerate(plan)]
    # and rclpy's bytes read back: one point with two positions cannot be played
    message.points[1].positions = [0.0, 1.0]
    values = cdr.command_plan_values(serialize_message(message))
    assert values[0] == plan[0] and values[2] == plan[2]
    assert all(math.isnan(x) for x in values[1])
    assert cdr.stamp(serialize_message(message)) == stamp_ns
