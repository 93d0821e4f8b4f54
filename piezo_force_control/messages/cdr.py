"""
CDR bytes of the per-step messages, without rclpy's message conversion (ROS-free).

The lockstep rate is bounded by the Python work per message; converting a message object to
and from C costs more than the rest of a step. The nodes therefore publish serialized bytes
(``Publisher.publish(bytes)``) and subscribe with ``raw=True``, and this module writes and
reads the few types of the loop: ``geometry_msgs/WrenchStamped`` (one force component),
``geometry_msgs/Vector3Stamped``, ``sensor_msgs/JointState`` (one joint),
``std_msgs/Float64`` and the ``command_plan`` ``trajectory_msgs/JointTrajectory``. The layout
is XCDR1 little endian as rmw_fastrtps writes it: a 4-byte encapsulation header, then the
fields with each primitive aligned to its size relative to the end of that header.
``test/test_cdr.py`` checks every function against ``rclpy.serialization``.
"""

from __future__ import annotations

import struct

HEADER = b'\x00\x01\x00\x00'
"""Encapsulation: CDR, little endian."""
AXES = {'x': 0, 'y': 1, 'z': 2}

_I2 = struct.Struct('<iI')
_U = struct.Struct('<I')
_D = struct.Struct('<d')
_D3 = struct.Struct('<3d')
_D6 = struct.Struct('<6d')


def _pad(offset: int, size: int) -> int:
    return (-offset) % size


def _header(stamp_ns: int, frame_id: bytes) -> bytes:
    """Return ``std_msgs/Header`` (stamp and NUL-terminated frame_id), unaligned tail."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return _I2.pack(sec, nanosec) + _U.pack(len(frame_id) + 1) + frame_id + b'\x00'


def _aligned(body: bytes, size: int) -> bytes:
    return body + b'\x00' * _pad(len(body), size)


def stamp(data: bytes) -> int:
    """Return the time (ns) in the header of a stamped message, or the time of a Clock."""
    sec, nanosec = _I2.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


def _after_header(data: bytes) -> int:
    """Return the offset (from the message start) of the first byte after the header."""
    (length,) = _U.unpack_from(data, 12)
    return 16 + length


def wrench(stamp_ns: int, frame_id: bytes, axis: int, force: float) -> bytes:
    """Return a WrenchStamped with ``force`` (N) on one force ``axis`` (0, 1, 2)."""
    values = [0.0] * 6
    values[axis] = force
    return HEADER + _aligned(_header(stamp_ns, frame_id), 8) + _D6.pack(*values)


def wrench_force(data: bytes, axis: int) -> float:
    """Return force component ``axis`` (0, 1, 2) of a WrenchStamped."""
    offset = _after_header(data)
    offset += _pad(offset - 4, 8)
    return _D.unpack_from(data, offset + 8 * axis)[0]


def vector3(stamp_ns: int, frame_id: bytes, x: float, y: float, z: float) -> bytes:
    """Return a Vector3Stamped."""
    return HEADER + _aligned(_header(stamp_ns, frame_id), 8) + _D3.pack(x, y, z)


def vector3_values(data: bytes) -> tuple[float, float, float]:
    """Return ``(x, y, z)`` of a Vector3Stamped."""
    offset = _after_header(data)
    offset += _pad(offset - 4, 8)
    return _D3.unpack_from(data, offset)


def joint_state(stamp_ns: int, frame_id: bytes, name: bytes, position: float,
                velocity: float | None, effort: float | None = None) -> bytes:
    """Return a JointState of one joint: position (m), velocity (m/s), effort (N) (None: empty)."""
    body = _aligned(_header(stamp_ns, frame_id), 4)
    body += _U.pack(1) + _U.pack(len(name) + 1) + name + b'\x00'
    body = _aligned(body, 4) + _U.pack(1)
    body = _aligned(body, 8) + _D.pack(position)
    if velocity is None:
        body += _U.pack(0)
    else:
        body += _U.pack(1)
        body = _aligned(body, 8) + _D.pack(velocity)
    if effort is None:
        body = _aligned(body, 4) + _U.pack(0)
    else:
        body = _aligned(body, 4) + _U.pack(1)
        body = _aligned(body, 8) + _D.pack(effort)
    return HEADER + body


def joint_state_values(data: bytes) -> tuple[float, float]:
    """
    Return ``(position, velocity)`` of the first joint of a JointState.

    A missing value (an empty array) is NaN.
    """
    position, velocity, _ = _joint_values(data)
    return position, velocity


def joint_state_effort(data: bytes) -> float:
    """Return the effort (N) of the first joint of a JointState (NaN if it carries none)."""
    return _joint_values(data)[2]


def _joint_values(data: bytes) -> tuple[float, float, float]:
    """Return the first position, velocity and effort of a JointState (NaN: empty array)."""
    offset = _after_header(data)
    offset += _pad(offset - 4, 4)
    (count,) = _U.unpack_from(data, offset)
    offset += 4
    for _ in range(count):
        (length,) = _U.unpack_from(data, offset + _pad(offset - 4, 4))
        offset += _pad(offset - 4, 4) + 4 + length
    values = []
    for _ in range(3):
        offset += _pad(offset - 4, 4)
        (count,) = _U.unpack_from(data, offset)
        offset += 4
        if count:
            offset += _pad(offset - 4, 8)
            values.append(_D.unpack_from(data, offset)[0])
            offset += 8 * count
        else:
            values.append(float('nan'))
    return values[0], values[1], values[2]


def float64(value: float) -> bytes:
    """Return a ``std_msgs/Float64``."""
    return HEADER + _D.pack(value)


def float64_value(data: bytes) -> float:
    """Return the value of a ``std_msgs/Float64``."""
    return _D.unpack_from(data, 4)[0]


def stamp_bytes(stamp_ns: int) -> bytes:
    """Return ``builtin_interfaces/Time`` of ``stamp_ns``: a ``rosgraph_msgs/Clock`` body."""
    return _I2.pack(*divmod(stamp_ns, 1_000_000_000))


def command_plan(stamp_ns: int, plan: list[tuple[float, float]], period_ns: int) -> bytes:
    """
    Return a ``trajectory_msgs/JointTrajectory`` of a command plan (``command_plan``).

    ``plan`` is [(voltage V, effort N), ...] for the periods after the answer to step
    ``stamp_ns``; point i has ``positions = [voltage]``, ``effort = [T]``, empty velocities and
    accelerations, ``time_from_start = (i + 1) period_ns``; the header's frame_id and
    ``joint_names`` are empty.
    """
    body = bytearray(_header(stamp_ns, b''))
    body += b'\x00' * _pad(len(body), 4) + _U.pack(0)  # joint_names: none
    body += _U.pack(len(plan))
    for i, (voltage, effort) in enumerate(plan):
        for values in ((voltage,), (), (), (effort,)):  # positions, velocities, accel., effort
            body += b'\x00' * _pad(len(body), 4) + _U.pack(len(values))
            if values:
                body += b'\x00' * _pad(len(body), 8) + _D.pack(values[0])
        sec, nanosec = divmod((i + 1) * period_ns, 1_000_000_000)
        body += b'\x00' * _pad(len(body), 4) + _I2.pack(sec, nanosec)
    return HEADER + bytes(body)


def command_plan_values(data: bytes) -> list[tuple[float, float]]:
    """
    Return the plan [(voltage V, effort N), ...] of a serialized ``command_plan``.

    A point without exactly one position and one effort gives (NaN, NaN), so that the
    command gate drops the plan whole.
    """
    offset = _after_header(data) - 4  # offsets below are relative to the payload
    payload = memoryview(data)[4:]

    def u32() -> int:
        nonlocal offset
        offset += _pad(offset, 4)
        (value,) = _U.unpack_from(payload, offset)
        offset += 4
        return value

    for _ in range(u32()):  # joint_names
        offset += u32()
    plan = []
    for _ in range(u32()):
        arrays = []
        for _ in range(4):  # positions, velocities, accelerations, effort
            count = u32()
            if count:
                offset += _pad(offset, 8)
            arrays.append(struct.unpack_from(f'<{count}d', payload, offset))
            offset += 8 * count
        offset += _pad(offset, 4) + 8  # time_from_start
        positions, _, _, effort = arrays
        plan.append((positions[0], effort[0]) if len(positions) == len(effort) == 1
                    else (float('nan'), float('nan')))
    return plan
