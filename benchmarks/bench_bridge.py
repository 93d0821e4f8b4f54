"""
Bridge over the emulators: loop rate and latency per driver, against raw ``pipython``.

Prints, measured in this run on the machine it runs on:

1. the cost of one bridge step (read sample, gate, write voltage, error query) per driver as
   fast as it goes, and of the same GCS exchange with ``pipython`` alone (``POS?``, ``TAV?``,
   ``SVA``, ``ERR?``): p50/p99 step time and their ratio (what the bridge adds);
2. the ``stage_bridge`` node at ``--rate`` against the emulator, with an echo node in this
   process that answers every ``force`` sample with a ``command`` stamped like it: the
   achieved rate, missed deadlines and the command latency (receipt minus sample stamp,
   p50/p99) from its ``/diagnostics``.

Usage: ``python benchmarks/bench_bridge.py [--steps N] [--rate HZ] [--seconds S]
[--out docs/stage.md]``; ``--out FILE`` writes the tables into FILE's ``bridge_table`` block
(``doc_blocks``).
"""

import argparse
import subprocess
import sys
import time

import doc_blocks
import numpy as np
from piezo_force_control import params
from piezo_force_control.hardware.bridge import StageBridge
from piezo_force_control.hardware.driver import make_driver
from piezo_sim.emulator.stage import Emulator
from pipython import GCSDevice
from pipython.pidevice.interfaces.pisocket import PISocket


STEP_COLUMNS = ('loop', 'p50 step (us)', 'p99 step (us)', 'rate (Hz)', 'p50 / raw pipython')
NODE_COLUMNS = ('stage_bridge node (pi_gcs), echo controller over DDS', 'value')
HEADERS = {'bridge_table': tuple('| ' + ' | '.join(c) + ' |'
                                 for c in (STEP_COLUMNS, NODE_COLUMNS))}
"""The header rows of the tables this benchmark writes (``doc_blocks``)."""
NODE_KEYS = ('rate', 'missed_deadlines', 'latency_p50_ms', 'latency_p99_ms',
             'commands_accepted', 'commands_watchdog')
"""The ``stage_bridge`` diagnostics values the node run reports."""


def _row(cells):
    return '| ' + ' | '.join(str(c) for c in cells) + ' |'


def _stats(durations):
    d = np.asarray(durations)
    return np.percentile(d, 50), np.percentile(d, 99), len(d) / d.sum()


def raw_pipython(port, steps):
    """Return step times (s) of POS?, TAV?, SVA, ERR? through stock pipython alone."""
    sock = PISocket('127.0.0.1', port)
    device = GCSDevice(gateway=sock)
    device.SVO('1', False)
    device.errcheck = False
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        device.qPOS('1')
        device.qTAV(1)
        device.SVA('1', 10.0)
        device.qERR()
        times.append(time.perf_counter() - start)
    sock.unregister_connection_status_changed_callback(device.connection_status_changed)
    return times  # GCSDevice.__del__ closes the socket


def bridge_steps(values, steps):
    """Return step times (s) of StageBridge.step with the driver of ``values``."""
    driver = make_driver(values)
    driver.open()
    bridge = StageBridge(driver, values)
    times = []
    for k in range(steps):
        bridge.gate.offer(float(k + 1), 10.0, time.monotonic())
        start = time.perf_counter()
        bridge.step()
        times.append(time.perf_counter() - start)
    bridge.shutdown()
    return times


def node_run(port, rate, seconds):
    """Run the node with an echo controller; return its last diagnostics values."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped, WrenchStamped
    from piezo_force_control.nodes.diagnostics import DIAGNOSTICS_QOS
    from piezo_force_control.nodes.qos import CONTROL_QOS
    bridge = subprocess.Popen([sys.executable, '-m', 'piezo_force_control.nodes.bridge_node',
                               '--ros-args', '-p', f'port:={port}', '-p',
                               f'control_rate:={float(rate)}', '-p', 'command_timeout:=0.5'])
    rclpy.init()
    node = rclpy.create_node('bench_echo')
    pub = node.create_publisher(Vector3Stamped, 'command', CONTROL_QOS)
    last = {}

    def echo(msg):
        out = Vector3Stamped()
        out.header.stamp = msg.header.stamp
        out.vector.x = 10.0
        pub.publish(out)

    def diagnostics(msg):
        last.update({kv.key: kv.value for kv in msg.status[0].values})
    node.create_subscription(WrenchStamped, 'force', echo, CONTROL_QOS)
    node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics, DIAGNOSTICS_QOS)
    end = time.monotonic() + seconds + 3.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    bridge.terminate()
    bridge.wait()
    node.destroy_node()
    rclpy.shutdown()
    return last


def main():
    """Print the figures (and write them with ``--out``)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--steps', type=int, default=3000)
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--seconds', type=float, default=5.0)
    parser.add_argument('--out', help='write the bridge_table block into this file')
    args = parser.parse_args()
    rows = [_row(STEP_COLUMNS), _row(['---'] * len(STEP_COLUMNS))]
    with Emulator() as emulator:
        values = params.defaults(params.NODE_BRIDGE)
        values.update({'port': emulator.gcs.port, 'netft.port': emulator.rdt.port})
        raw = _stats(raw_pipython(emulator.gcs.port, args.steps))
        rows.append(_row(['raw pipython (POS?, TAV?, SVA, ERR?: four exchanges)',
                          f'{raw[0] * 1e6:.0f}', f'{raw[1] * 1e6:.0f}', f'{raw[2]:.0f}',
                          '1.00']))
        print(rows[-1], flush=True)
        for driver in ('pi_gcs', 'pi_gcs+netft', 'sim'):
            run = _stats(bridge_steps(dict(values, driver=driver), args.steps))
            rows.append(_row([f'bridge step, `{driver}`', f'{run[0] * 1e6:.0f}',
                              f'{run[1] * 1e6:.0f}', f'{run[2]:.0f}',
                              f'{run[0] / raw[0]:.2f}']))
            print(rows[-1], flush=True)
        result = node_run(emulator.gcs.port, args.rate, args.seconds)
    rows += ['', _row(NODE_COLUMNS), _row(['---'] * len(NODE_COLUMNS))]
    rows.append(_row(['control_rate (Hz), run (s)', f'{args.rate:g}, {args.seconds:g}']))
    rows += [_row([key, result.get(key)]) for key in NODE_KEYS]
    text = '\n'.join(rows) + '\n'
    print(text)
    if args.out:
        doc_blocks.write(args.out, {'bridge_table': lambda: text},
                         doc_blocks.command(__file__, sys.argv[1:]))


if __name__ == '__main__':
    main()
