"""
``stage_bridge`` started as a process against the emulators in this test process.

A small rclpy probe subscribes ``force``, ``joint_states`` and ``/diagnostics`` and publishes
``command``; the emulated controller records every ``SVA`` it receives with its time, so
each test waits for an event (a message, a stamp, a voltage at the device) and then checks it.
"""

from dataclasses import replace
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from piezo_force_control.nodes.diagnostics import DIAGNOSTICS_QOS
from piezo_force_control.nodes.qos import CONTROL_QOS
from piezo_sim.emulator.gcs_server import GcsDevice
from piezo_sim.emulator.stage import Emulator
import pytest
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState

pytestmark = pytest.mark.ros

VMIN, VMAX = -10.0, 100.0
RATE = 500.0
TIMEOUT = 0.1  # command_timeout (s)


class Probe:
    """The test's node: records samples and diagnostics, publishes commands."""

    def __init__(self):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bridge_probe', context=self.context)
        self.force, self.joints, self.statuses = [], [], []
        self.node.create_subscription(WrenchStamped, 'force', self.force.append, CONTROL_QOS)
        self.node.create_subscription(JointState, 'joint_states', self.joints.append,
                                      CONTROL_QOS)
        self.node.create_subscription(DiagnosticArray, '/diagnostics',
                                      lambda m: self.statuses.extend(m.status), DIAGNOSTICS_QOS)
        self.command = self.node.create_publisher(Vector3Stamped, 'command', CONTROL_QOS)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.01)

    def send(self, stamp, voltage):
        msg = Vector3Stamped()
        msg.header.stamp = stamp
        msg.vector.x = voltage
        self.command.publish(msg)

    def value(self, key):
        """Return the newest value of ``key`` in the bridge's diagnostics."""
        for status in reversed(self.statuses):
            for pair in status.values:
                if pair.key == key:
                    return pair.value
        return None

    def close(self):
        self._stop = True
        self._thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def wait(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.002)


def ns(stamp: TimeMsg) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def start_bridge(port, *extra):
    args = [sys.executable, '-m', 'piezo_force_control.nodes.bridge_node', '--ros-args',
            '-p', f'port:={port}', '-p', f'voltage_min:={VMIN}', '-p', f'voltage_max:={VMAX}',
            '-p', f'safe_voltage:={VMIN}', '-p', f'control_rate:={RATE}',
            '-p', f'command_timeout:={TIMEOUT}', '-p', 'reply_timeout:=0.2']
    for item in extra:
        args += ['-p', item]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED='1'))


@pytest.fixture
def emulator():
    device = replace(GcsDevice(), voltage_min=VMIN, voltage_max=VMAX)
    with Emulator(device=device, rdt_port=None) as emulator:
        yield emulator


@pytest.fixture
def probe():
    probe = Probe()
    yield probe
    probe.close()


def applied(emulator):
    return list(emulator.gcs.voltages)


def test_bridge_publishes_stamped_samples_applies_commands_and_stops_safely(emulator, probe):
    started = time.monotonic()
    bridge = start_bridge(emulator.gcs.port)
    try:
        wait(lambda: len(probe.force) >= 20 and len(probe.joints) >= 20, 30.0, 'samples')
        assert applied(emulator)[0][1] == VMIN                  # safe voltage on start
        force_stamps = {ns(m.header.stamp) for m in list(probe.force)}
        joints = list(probe.joints)[:10]
        assert all(ns(m.header.stamp) in force_stamps for m in joints)
        assert all(m.name == ['piezo_axis'] and list(m.velocity) == [] and
                   m.header.frame_id == 'piezo_tip' for m in joints)
        now_ns = time.time_ns()
        assert all(0 < now_ns - s < 30e9 for s in force_stamps)   # system time
        stamps = [ns(m.header.stamp) for m in list(probe.force)]
        assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)

        # a command answering the newest sample is applied; an older one is ignored
        newest = probe.force[-1].header.stamp
        probe.send(newest, 30.0)
        wait(lambda: applied(emulator)[-1][1] == 30.0, 5.0, 'the command at the device')
        older = probe.force[-5].header.stamp
        probe.send(older, 70.0)
        wait(lambda: probe.value('commands_out_of_order') == '1', 5.0, 'the older command')
        assert 70.0 not in [v for _, v in applied(emulator)]
        probe.send(newest, math.nan)   # NaN on a valid stamp never reaches the device
        wait(lambda: probe.value('commands_non_finite') == '1', 5.0, 'the NaN command')

        # watchdog: the safe voltage within command_timeout + one period of the last command
        sent = time.monotonic()
        probe.send(probe.force[-1].header.stamp, 40.0)
        wait(lambda: applied(emulator)[-1][1] == VMIN and any(
            v == 40.0 for _, v in applied(emulator)), 5.0, 'the watchdog')
        safe_at = next(t for t, v in reversed(applied(emulator)) if v != VMIN)
        safe_at = next(t for t, v in applied(emulator) if t > safe_at and v == VMIN)
        assert safe_at - sent <= TIMEOUT + 1.0 / RATE + 0.05  # 50 ms: DDS and scheduling
        wait(lambda: probe.value('commands_watchdog') == '1', 5.0, 'the watchdog count')
        assert all(VMIN <= v <= VMAX and math.isfinite(v) for _, v in applied(emulator))

        # /diagnostics: rate, latency, missed deadlines, device
        assert float(probe.value('rate')) > 0.0
        assert math.isfinite(float(probe.value('latency_p50_ms')))
        # each deadline since the start is either a tick (a sample the probe may have seen)
        # or missed, so missed + samples seen <= elapsed periods (+ the first tick)
        missed, seen = int(probe.value('missed_deadlines')), len(probe.force)
        assert 0 <= missed <= (time.monotonic() - started) * RATE + 1 - seen, (missed, seen)
        assert 'E-727' in probe.value('device')

        probe.send(probe.force[-1].header.stamp, 50.0)
        wait(lambda: applied(emulator)[-1][1] == 50.0, 5.0, 'a command before SIGINT')
        signaled = time.monotonic()
        bridge.send_signal(signal.SIGINT)
        assert bridge.wait(timeout=10.0) == 0
        assert time.monotonic() - signaled < 2.0
        assert applied(emulator)[-1][1] == VMIN                 # safe voltage on shutdown
    finally:
        if bridge.poll() is None:
            bridge.kill()
            bridge.wait()


def test_device_error_reply_is_on_diagnostics_with_the_gcs_text(emulator, probe):
    bridge = start_bridge(emulator.gcs.port)
    try:
        wait(lambda: len(probe.force) >= 5, 30.0, 'samples')
        probe.send(probe.force[-1].header.stamp, 30.0)
        wait(lambda: applied(emulator)[-1][1] == 30.0, 5.0, 'the command')
        emulator.gcs.inject_error(10)
        wait(lambda: any(s.level == b'\x02' and 'Controller was stopped' in s.message
                         for s in list(probe.statuses)), 5.0, 'an ERROR with the GCS text')
        assert applied(emulator)[-1][1] == VMIN
        assert int(probe.value('device_errors')) == 1
        signaled = time.monotonic()
        bridge.send_signal(signal.SIGTERM)
        assert bridge.wait(timeout=10.0) == 0
        assert time.monotonic() - signaled < 2.0
    finally:
        if bridge.poll() is None:
            bridge.kill()
            bridge.wait()


def test_lost_connection_without_reconnect_exits_with_code_4_after_the_safe_voltage(emulator):
    bridge = start_bridge(emulator.gcs.port, 'reconnect_attempts:=0')
    wait(lambda: len(applied(emulator)) >= 2, 30.0, 'the loop to run')
    emulator.gcs.close()
    assert bridge.wait(timeout=10.0) == 4
    errors = [line for line in bridge.stderr.read().splitlines() if 'FATAL' in line]
    assert len(errors) == 1 and f'127.0.0.1:{emulator.gcs.port}' in errors[0]


def _closed_port():
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize('extra, code, words', [
    ((), 3, ['cannot reach the PI GCS controller at 127.0.0.1:{port}', 'refused']),
    (('connect_timeout:=0.5', 'host:=10.255.255.1'), 3, ['10.255.255.1:{port}']),
])
def test_unreachable_controller_one_line_and_exit_code(extra, code, words):
    port = _closed_port()
    start = time.monotonic()
    bridge = start_bridge(port, *extra)
    out, err = bridge.communicate(timeout=30.0)
    assert bridge.returncode == code
    assert time.monotonic() - start < 15.0   # bounded: connect_timeout plus process start
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    for word in words:
        assert word.format(port=port) in lines[0]


def test_configuration_the_device_contradicts_refuses_to_start(emulator):
    bridge = start_bridge(emulator.gcs.port, 'stage_axis:=B')
    out, err = bridge.communicate(timeout=30.0)
    assert bridge.returncode == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "stage_axis = 'B'" in lines[0] and 'has axes 1' in lines[0]
