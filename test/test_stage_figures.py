"""``closed_loop_figures`` on a stage bag written in the test with rosbags (no ROS)."""

from pathlib import Path

import numpy as np
from piezo_sim.reports.stage_figures import closed_loop_figures
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
EPOCH_NS = 1_797_765_854_000_000_000
"""System time (ns) of the first sample."""
RATE = 1000
SAMPLES = 2000
SAFE = -20.0
CLOSES_AT = 100
"""Sample at which the first command other than the safe voltage answers (0.1 s)."""


def _header(ns: int):
    return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
        sec=ns // 10**9, nanosec=ns % 10**9), frame_id='tip')


def _status(name: str, values: dict, level: int = 0):
    return T['diagnostic_msgs/msg/DiagnosticStatus'](
        level=level, name=name, message='', hardware_id='piezo',
        values=[T['diagnostic_msgs/msg/KeyValue'](key=k, value=str(v)) for k, v in values.items()])


def _bridge(applied: int, missed: int, deadlines: int, p50=1.5, p99=4.0, top=9.0) -> dict:
    return {'applied_voltage': '0', 'rate': '0', 'missed_deadlines': deadlines,
            'latency_p50_ms': p50, 'latency_p99_ms': p99, 'latency_max_ms': top,
            'device_errors': 0, 'commands_applied': applied, 'commands_missed': missed,
            'commands_watchdog': 0}


def _controller(faults: int, reason: str = '') -> dict:
    return {'mode': 'pi', 'fault': 'true' if reason else 'false', 'reason': reason,
            'faults': faults}


def write_stage_bag(path: Path, bridge: list, controller: list) -> Path:
    """Write force and command per sample, and the given statuses at their times (s)."""
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_custom_data('clock', 'system')
    writer.set_custom_data('force_setpoint', '0.05')
    writer.open()
    force = writer.add_connection('/force', 'geometry_msgs/msg/WrenchStamped', typestore=STORE)
    command = writer.add_connection('/command', 'geometry_msgs/msg/Vector3Stamped',
                                    typestore=STORE)
    diagnostics = writer.add_connection('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                                        typestore=STORE)
    statuses = sorted([(t, 'stage_bridge: stage', v) for t, v in bridge]
                      + [(t, 'force_controller: safety', v) for t, v in controller],
                      key=lambda row: row[0])
    vector = T['geometry_msgs/msg/Vector3']
    for k in range(SAMPLES):
        ns = EPOCH_NS + k * 10**9 // RATE
        while statuses and statuses[0][0] * 1e9 <= k * 10**9 / RATE:
            at, name, values = statuses.pop(0)
            stamp = EPOCH_NS + int(round(at * 1e9))
            msg = T['diagnostic_msgs/msg/DiagnosticArray'](header=_header(stamp),
                                                           status=[_status(name, values)])
            writer.write(diagnostics, stamp, STORE.serialize_cdr(msg, msg.__msgtype__))
        wrench = T['geometry_msgs/msg/WrenchStamped'](header=_header(ns), wrench=T[
            'geometry_msgs/msg/Wrench'](force=vector(x=0.0, y=0.0, z=0.05),
                                        torque=vector(x=0.0, y=0.0, z=0.0)))
        writer.write(force, ns, STORE.serialize_cdr(wrench, wrench.__msgtype__))
        voltage = SAFE if k < CLOSES_AT else 10.0
        answer = T['geometry_msgs/msg/Vector3Stamped'](header=_header(ns),
                                                       vector=vector(x=voltage, y=0.0, z=0.0))
        writer.write(command, ns, STORE.serialize_cdr(answer, answer.__msgtype__))
    for at, name, values in statuses:  # after the last sample: the bridge has stopped
        stamp = EPOCH_NS + int(round(at * 1e9))
        msg = T['diagnostic_msgs/msg/DiagnosticArray'](header=_header(stamp),
                                                       status=[_status(name, values)])
        writer.write(diagnostics, stamp, STORE.serialize_cdr(msg, msg.__msgtype__))
    writer.close()
    return path


@pytest.mark.parametrize('applied, kept_up', [(1800, True), (1500, False)])
def test_closed_loop_figures_count_from_the_closing_to_the_last_sample(
        tmp_path, applied, kept_up):
    bridge = [(0.05, _bridge(10, 40, 5)),            # before the loop closed: the baseline
              (0.5, _bridge(400, 60, 9)),
              (1.95, _bridge(applied, 90, 25)),      # the last one before the end
              (2.5, _bridge(applied + 400, 900, 99, top=80.0))]  # after the last sample
    controller = [(0.5, _controller(0)),
                  (1.0, _controller(1, 'force 0.6 N above force_limit 0.5 N')),
                  (2.5, _controller(2, 'stale force'))]  # the inputs stopped: not counted
    bag = write_stage_bag(tmp_path / 'bag', bridge, controller)
    fig = closed_loop_figures(bag, control_rate=RATE, safe_voltage=SAFE)
    periods = applied + 90 - 10 - 40
    assert fig['closed_s'] == pytest.approx(CLOSES_AT / RATE, abs=1e-9)
    assert fig['periods'] == periods and fig['held'] == 50
    assert fig['rate_Hz'] == pytest.approx(periods / (1.95 - 0.05), rel=1e-6)
    assert fig['held_fraction'] == pytest.approx(50 / periods)
    assert fig['missed_deadlines'] == 20
    assert (fig['latency_p50_ms'], fig['latency_p99_ms'], fig['latency_max_ms']) == (
        1.5, 4.0, 9.0)
    assert fig['faults'] == 1
    assert fig['fault_reasons'] == ['force 0.6 N above force_limit 0.5 N']
    # 1840 periods in 1.9 s (968 Hz >= 95 % of 1 kHz), 2.7 % held: kept up; 1540 (811 Hz):
    # not.
    assert fig['kept_up'] is kept_up
    assert np.isfinite(fig['rate_Hz'])
