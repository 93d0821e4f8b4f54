"""The bridge's pure logic: command gate, deadlines, latency, RDT packets, fault handling."""

import math
import subprocess
import sys

from piezo_force_control import params
from piezo_force_control.hardware import rdt
from piezo_force_control.hardware.bridge import StageBridge
from piezo_force_control.hardware.driver import (ConnectError, ConnectionLost, DeviceError,
                                                 DeviceLimits, make_driver, Sample, StageDriver)
from piezo_force_control.hardware.loop import DeadlineClock, LatencyStats
from piezo_force_control.hardware.netft import StaleForce
from piezo_force_control.loop.protocol import NewestCommand
import pytest


def test_gate_gives_the_safe_voltage_until_a_command_and_after_its_timeout():
    gate = NewestCommand(safe_voltage=-20.0, timeout=0.05)
    assert (gate.decide(0.0).voltage, gate.decide(0.0).reason) == (-20.0, 'no command')
    assert gate.offer(stamp=1.0, voltage=30.0, now=10.0)
    assert gate.decide(10.049).voltage == 30.0         # within the timeout: still fresh
    decision = gate.decide(10.0501)
    assert (decision.voltage, decision.reason, decision.safe) == (-20.0, 'watchdog', True)
    assert gate.counters['watchdog'] == 1
    assert gate.offer(stamp=1.1, voltage=31.0, now=10.2)   # a fresh command resumes
    assert gate.decide(10.2).voltage == 31.0


def test_gate_ignores_older_and_non_finite_commands_and_takes_a_second_answer():
    gate = NewestCommand(safe_voltage=0.0, timeout=1.0)
    assert gate.offer(2.0, 10.0, 0.0)
    assert not gate.offer(1.0, 99.0, 0.1)     # older sample
    assert not gate.offer(3.0, math.nan, 0.1)
    assert not gate.offer(math.inf, 5.0, 0.1)
    assert gate.decide(0.2).voltage == 10.0
    assert gate.offer(2.0, -20.0, 0.3)        # the same sample answered again (safe): it wins
    assert gate.decide(0.4).voltage == -20.0
    assert gate.counters == {'accepted': 2, 'out_of_order': 1, 'non_finite': 2, 'watchdog': 0}


def test_void_keeps_commands_answering_samples_before_it_out():
    gate = NewestCommand(safe_voltage=-5.0, timeout=1.0)
    gate.offer(1.0, 10.0, 0.0)
    gate.void(stamp=5.0)
    assert gate.decide(0.1).voltage == -5.0
    assert not gate.offer(4.9, 10.0, 0.2)
    assert gate.offer(5.1, 11.0, 0.2)
    assert gate.decide(0.3).voltage == 11.0


def test_deadline_clock_counts_the_deadlines_a_late_tick_skipped():
    clock = DeadlineClock(period=0.001, start=100.0)
    for k in range(10):
        assert clock.delay(100.0 + k * 0.001 - 0.0004) == pytest.approx(0.0004)
        clock.tick(100.0 + k * 0.001)
    assert clock.missed == 0
    clock.tick(100.0 + 0.010 + 0.0035)  # deadline 10 started 3.5 periods late
    assert clock.missed == 3
    assert clock.next == pytest.approx(100.0 + 0.014)  # aligned to the grid, no burst
    assert clock.rate(100.011) == pytest.approx(11 / 0.011)


def test_latency_percentiles_over_the_newest_values():
    stats = LatencyStats(size=101)
    assert all(math.isnan(v) for v in stats.percentiles(50.0))
    for value in range(1, 102):
        stats.add(float(value))
    assert stats.percentiles(50.0, 99.0) == (51.0, 100.0)  # linear interpolation on 1..101
    for value in range(1000, 1101):
        stats.add(float(value))          # the ring holds only these 101 now
    assert stats.percentiles(50.0) == (1050.0,)


def _packet(sequence, status=0, fz=0):
    # Written from the protocol description, not with the module's Struct.
    return (sequence.to_bytes(4, 'big') + sequence.to_bytes(4, 'big') + status.to_bytes(4, 'big')
            + b'\0' * 8 + fz.to_bytes(4, 'big', signed=True) + b'\0' * 12)


def test_rdt_packets_follow_the_documented_layout():
    assert rdt.request(rdt.CMD_START, 0) == b'\x12\x34\x00\x02\x00\x00\x00\x00'
    assert rdt.parse_request(b'\x12\x34\x00\x00\x00\x00\x00\x05') == (0, 5)
    with pytest.raises(ValueError, match='header'):
        rdt.parse_request(b'\x00\x00\x00\x02\x00\x00\x00\x00')
    record = rdt.Record(7, 7, 0, (0, 0, -1234567, 0, 0, 0))
    assert rdt.encode(record) == _packet(7, fz=-1234567)


def test_rdt_validator_drops_and_counts_malformed_bad_status_and_out_of_order():
    check = rdt.RdtValidator()
    assert check.check(_packet(10, fz=5)).counts[2] == 5
    assert check.check(_packet(11)[:20]) is None
    assert check.check(_packet(11) + b'\0') is None
    assert check.check(_packet(12, status=0x80000000)) is None
    assert check.check(_packet(9)) is None and check.check(_packet(10)) is None
    assert check.check(_packet(13)) is not None
    assert check.counters == {'accepted': 2, 'malformed': 2, 'status': 1, 'out_of_order': 2}


def test_rdt_sequence_wraps_around():
    check = rdt.RdtValidator()
    assert check.check(_packet(0xFFFFFFFF)) is not None
    assert check.check(_packet(0)) is not None
    assert check.check(_packet(0xFFFFFFFE)) is None


def test_device_limits_clamp_and_refuse_non_finite():
    limits = DeviceLimits(-10.0, 100.0)
    assert (limits.clamp(-50.0), limits.clamp(50.0), limits.clamp(500.0)) == (-10.0, 50.0, 100.0)
    with pytest.raises(ValueError, match='not finite'):
        limits.clamp(math.nan)


class FakeDriver(StageDriver):
    """A driver whose faults a test scripts: a list of exceptions to raise, in order."""

    def __init__(self, values, read_faults=(), write_faults=(), open_faults=()):
        super().__init__(values)
        self.limits = DeviceLimits(-20.0, 120.0)
        self.read_faults, self.write_faults = list(read_faults), list(write_faults)
        self.open_faults = list(open_faults)
        self.written, self.opened = [], 0

    def open(self):
        self.opened += 1
        if self.open_faults:
            raise self.open_faults.pop(0)
        self.written.append(self.values['safe_voltage'])
        return self.limits

    def read_sample(self):
        if self.read_faults:
            raise self.read_faults.pop(0)
        return Sample(1.0, 2e-5, 0.05)

    def write_voltage(self, voltage):
        if self.write_faults:
            raise self.write_faults.pop(0)
        self.written.append(self.limits.clamp(voltage))
        return self.written[-1]

    def close(self):
        pass


def _values(**overrides):
    values = params.defaults(params.NODE_BRIDGE)
    values.update(overrides)
    return params.validate(params.NODE_BRIDGE, values)


def test_bridge_commands_the_safe_voltage_on_a_device_error_and_voids_the_command():
    clock = [0.0]
    driver = FakeDriver(_values(), write_faults=[DeviceError(10, 'Controller was stopped')])
    bridge = StageBridge(driver, driver.values, clock=lambda: clock[0])
    bridge.gate.offer(0.5, 30.0, 0.0)
    assert bridge.step() is None
    assert driver.written == [-20.0]
    assert bridge.counters['device_errors'] == 1 and '10' in bridge.last_error
    assert bridge.step() is not None and driver.written[-1] == -20.0  # command voided


def test_bridge_limits_commands_to_its_configured_range():
    driver = FakeDriver(_values(voltage_max=60.0))
    bridge = StageBridge(driver, driver.values, clock=lambda: 0.0)
    bridge.gate.offer(0.5, 100.0, 0.0)
    bridge.step()
    assert driver.written == [60.0]


def test_bridge_publishes_nothing_on_a_stale_force_but_still_applies_the_gate():
    driver = FakeDriver(_values(), read_faults=[StaleForce('old')])
    bridge = StageBridge(driver, driver.values, clock=lambda: 0.0)
    bridge.gate.offer(0.5, 30.0, 0.0)
    assert bridge.step() is None
    assert driver.written == [30.0] and bridge.counters['stale_samples'] == 1


class TickingDriver(FakeDriver):
    """A fault-free driver whose sample n is stamped ``1000 + n`` ms (system time, s)."""

    def read_sample(self):
        self.n = getattr(self, 'n', -1) + 1
        return Sample(1000.0 + 1e-3 * self.n, 2e-5, 0.05)


def test_bridge_with_a_transport_delay_writes_the_answer_to_the_sample_read_that_long_ago():
    driver = TickingDriver(_values(transport_delay=2))
    bridge = StageBridge(driver, driver.values, clock=lambda: 0.0)
    stamps = []
    for n in range(6):
        stamps.append(bridge.step().time)
        if n != 3:  # sample 3 is never answered: its period holds the answer to sample 2
            assert bridge.gate.offer(stamps[-1], float(n), 0.0)
    # two periods of no command (safe), then sample n - 2's answer at step n
    assert driver.written == [-20.0, -20.0, 0.0, 1.0, 2.0, 2.0]
    assert (bridge.gate.counters['missed'], bridge.last_decision.reason) == (1, 'held')


def test_bridge_delay_must_fit_inside_the_command_timeout():
    with pytest.raises(params.ParameterError, match='command_timeout.*transport_delay'):
        _values(transport_delay=10, control_rate=100.0, command_timeout=0.1)


def test_bridge_reconnects_then_gives_up_after_the_configured_attempts():
    waits = []
    driver = FakeDriver(_values(reconnect_attempts=2, reconnect_period=0.25),
                        read_faults=[ConnectionLost('gone'), ConnectionLost('gone')],
                        open_faults=[ConnectError('refused')])
    bridge = StageBridge(driver, driver.values, clock=lambda: 0.0, sleep=waits.append)
    assert bridge.step() is None          # attempt 1 refused, attempt 2 reconnects
    assert (driver.opened, bridge.counters['reconnects'], waits) == (2, 1, [0.25, 0.25])
    assert driver.written == [-20.0]      # the reopened driver commanded the safe voltage
    driver.open_faults = [ConnectError('refused')] * 2
    with pytest.raises(ConnectionLost, match='gave up after 2'):
        bridge.step()


def test_unknown_driver_is_refused_with_the_known_names():
    with pytest.raises(ValueError, match='unknown; known: pi_gcs, sim'):
        make_driver(dict(_values(), driver='labview'))


def test_bridge_parameters_cross_check_the_safe_voltage():
    with pytest.raises(params.ParameterError, match='safe_voltage'):
        _values(safe_voltage=130.0)


def test_the_control_side_hardware_package_never_imports_the_simulator():
    code = ('import sys; import piezo_force_control.hardware.bridge, '
            'piezo_force_control.hardware.pi_gcs, piezo_force_control.hardware.netft; '
            'print([m for m in sys.modules if m.startswith("piezo_sim")])')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
