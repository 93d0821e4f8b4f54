"""
``bringup --stage emulator``: the whole loop through ``stage_emulator`` and ``stage_bridge``.

Each test runs ``bringup`` as a process (emulator on a free loopback port, bridge, observer,
controller, recorder) and then reads what happened from the bag and the emulator's event
log, by stamps: the loop ran closed, and a device error ended in the safe voltage. The runs
use ``config/stage_200hz.yaml`` (a loop rate that two shared cores sustain).
"""

from pathlib import Path
import re
import socket
import subprocess
import sys

import numpy as np
from piezo_force_control import params
from piezo_force_control.evaluation.bag import typestore
from piezo_force_control.resources import config_path
from pipython.pidevice.gcserror import GCSError
import pytest
from rosbags.highlevel import AnyReader

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BRIDGE = params.defaults(params.NODE_BRIDGE)
CONTROLLER = params.load_params(params.NODE_CONTROLLER, [config_path('realtime.yaml')])
SAFE = BRIDGE['safe_voltage']
SETPOINT = CONTROLLER['force_setpoint']


def bringup(tmp_path, duration, *extra):
    """Run bringup on the emulator; return (exit code, stderr, bag path, log folder)."""
    bag, logs = tmp_path / 'bag', tmp_path / 'logs'
    done = subprocess.run(
        [sys.executable, '-m', 'piezo_sim.bringup', '--stage', 'emulator', '--mode', 'pi',
         '--duration', str(duration), '--params', str(config_path('stage_200hz.yaml')),
         '--bag', str(bag), '--log-dir', str(logs), '--timeout', '300', *extra],
        capture_output=True, text=True)
    return done.returncode, done.stderr, bag, logs


def read_bag(bag):
    """Return {topic: [(header stamp ns, message)]} of the bag."""
    rows = {}
    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            rows.setdefault(connection.topic, []).append((stamp, msg))
    return rows


def bridge_statuses(rows):
    """Return [(stamp ns, level, message, {key: value})] of the bridge's diagnostics."""
    out = []
    for stamp, msg in rows.get('/diagnostics', []):
        for status in msg.status:
            values = {pair.key: pair.value for pair in status.values}
            if 'applied_voltage' in values:
                out.append((stamp, int(status.level), status.message, values))
    return out


@pytest.mark.parametrize('layout', [(), ('--compose',)], ids=['separate', 'composed'])
def test_the_loop_runs_closed_through_the_emulator_and_holds_the_setpoint(tmp_path, layout):
    code, stderr, bag, logs = bringup(tmp_path, 3.0, *layout)
    assert code == 0, stderr
    # composed: the observer runs in the controller's process, which has the one log
    assert (logs / f'{params.NODE_OBSERVER}.log').exists() == (not layout)
    rows = read_bag(bag)
    force = {stamp: msg.wrench.force.z for stamp, msg in rows['/force']}
    commands = {stamp: msg.vector.x for stamp, msg in rows['/command']}
    stamps = np.array(sorted(force))
    assert len(stamps) > 200
    # commands answer the samples the bridge published (matched by stamp; the recorder may
    # lose a message under load, so by share, not one by one)
    assert np.mean([s in force for s in commands]) > 0.95
    assert np.mean([s in commands for s in stamps]) > 0.8
    # the loop closed: commands other than the safe voltage, inside the device's range
    active = sorted(s for s, v in commands.items() if v != SAFE)
    assert active, 'the controller never left the safe voltage'
    assert all(BRIDGE['voltage_min'] <= v <= BRIDGE['voltage_max'] for v in commands.values())
    # the force reaches F_d and holds it over the last second of the run
    values = np.array([force[s] for s in stamps])
    reached = stamps[np.abs(values - SETPOINT) < 0.01 * SETPOINT]
    assert reached.size and reached[0] > active[0]
    last = values[stamps > stamps[-1] - 1_000_000_000]
    assert abs(np.mean(last) - SETPOINT) < 0.02 * SETPOINT
    assert np.mean(np.abs(last - SETPOINT) < 0.1 * SETPOINT) > 0.95
    # the bridge's diagnostics are in the bag: the emulated device, OK while the loop runs
    statuses = bridge_statuses(rows)
    assert statuses and all('E-727' in values['device'] for _, _, _, values in statuses)
    steady = [level for stamp, level, _, _ in statuses if stamp > reached[0]]
    assert steady and max(steady) == 0


def test_a_device_error_through_bringup_ends_in_the_safe_voltage(tmp_path):
    events = tmp_path / 'events.csv'
    code, stderr, bag, logs = bringup(
        tmp_path, 2.5, '--emulator-arg=--faults-from=command',
        '--emulator-arg=--fault=error@1.0:10', f'--emulator-arg=--event-log={events}')
    assert code == 0, stderr
    fired = re.search(r'stage_emulator fault error@1.0:10 at (\d+\.\d+)',
                      (logs / 'stage_emulator.log').read_text())
    assert fired, 'the scheduled fault did not fire'
    injected = float(fired.group(1))
    rows = np.genfromtxt(events, delimiter=',', names=True, dtype=None, encoding='utf-8')
    times, kinds, values = rows['time_s'], rows['event'], rows['value']
    voltages = values[kinds == 'SVA']
    assert np.all(np.isfinite(voltages))
    assert np.all((BRIDGE['voltage_min'] <= voltages) & (voltages <= BRIDGE['voltage_max']))
    # the device reported the error after it was injected; the very next voltage the bridge
    # commanded is the safe one
    errors = np.flatnonzero((kinds == 'ERR') & (values == 10.0))
    assert errors.size == 1 and times[errors[0]] >= injected
    after = np.flatnonzero((kinds == 'SVA') & (times >= times[errors[0]]))
    assert after.size and values[after[0]] == SAFE
    assert voltages[-1] == SAFE                 # and the run ended in the safe voltage
    # the bridge reported it: ERROR with PI's text, one device error counted
    statuses = bridge_statuses(read_bag(bag))
    text = GCSError.translate_error(10)
    reported = [(stamp, values) for stamp, level, message, values in statuses
                if level == 2 and text in message]
    assert reported and reported[0][0] >= int(injected * 1e9)
    assert statuses[-1][3]['device_errors'] == '1'


def test_pi_gcs_stage_on_an_unreachable_controller_fails_with_the_bridges_reason(tmp_path):
    with socket.socket() as probe:       # a free loopback port nothing listens on
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    logs = tmp_path / 'logs'
    done = subprocess.run(
        [sys.executable, '-m', 'piezo_sim.bringup', '--stage', 'pi_gcs', '--host', '127.0.0.1',
         '--port', str(port), '--duration', '1', '--log-dir', str(logs), '--timeout', '120'],
        capture_output=True, text=True)
    assert done.returncode == 1
    assert f'{params.NODE_BRIDGE} exited with 3' in done.stderr
    log = (logs / f'{params.NODE_BRIDGE}.log').read_text()
    assert '127.0.0.1' in log and str(port) in log    # the one line naming host and port
    assert not (logs / 'stage_emulator.log').exists()   # no emulator on a real stage
