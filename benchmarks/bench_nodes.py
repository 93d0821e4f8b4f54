"""
Print the node figures in one run (not a test).

    python benchmarks/bench_nodes.py [--steps 5000]

1. raw round trip of a Float64 between two Python processes (the nodes' executor and QoS):
   median and p99;
2. lockstep steps per second of the 3-process loop (plant, observer, controller: stamped
   ``force`` and ``joint_states`` out, ``command`` back, ``estimate_terms`` off the critical
   path), unrecorded and recorded by ``bag_recorder`` (all of the system's topics, MCAP), and
   for both the step period in round trips ("round trips per step"; the critical path of a
   step is one round trip: sample out, command back);
3. real-time mode at 1 kHz: achieved rate and period jitter (p50 / p99), from the plant.
Every figure comes from this one run. Target: >= 2,000 lockstep steps/s on this 2-core machine.
"""

import argparse
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

import numpy as np
from piezo_sim import bringup

ECHO = '''
import rclpy
from std_msgs.msg import Float64
from piezo_force_control.nodes.common import CONTROL_QOS, make_executor
rclpy.init()
node = rclpy.create_node('bench_echo')
pub = node.create_publisher(Float64, 'bench_pong', CONTROL_QOS)
node.create_subscription(Float64, 'bench_ping', pub.publish, CONTROL_QOS)
executor = make_executor()
executor.add_node(node)
try:
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
except KeyboardInterrupt:
    pass
'''


def round_trip(n: int = 3000) -> np.ndarray:
    """Return n round-trip times (s) of a Float64 ping-pong with another process."""
    import rclpy
    from piezo_force_control.nodes.common import CONTROL_QOS, make_executor
    from std_msgs.msg import Float64
    echo = subprocess.Popen([sys.executable, '-c', ECHO])
    rclpy.init()
    node = rclpy.create_node('bench_ping')
    pub = node.create_publisher(Float64, 'bench_ping', CONTROL_QOS)
    got = []
    node.create_subscription(Float64, 'bench_pong', lambda m: got.append(time.perf_counter()),
                             CONTROL_QOS)
    executor = make_executor()
    executor.add_node(node)
    while pub.get_subscription_count() < 1 or node.count_publishers('bench_pong') < 1:
        executor.spin_once(timeout_sec=0.05)
    time.sleep(0.5)
    times = []
    for i in range(n + 100):
        start = time.perf_counter()
        pub.publish(Float64(data=float(i)))
        while len(got) <= i:
            executor.spin_once(timeout_sec=1.0)
        times.append(got[i] - start)
    echo.send_signal(2)
    echo.wait()
    node.destroy_node()
    rclpy.shutdown()
    return np.array(times[100:])


LOG_TIME = r'\[INFO\] \[(\d+\.\d+)\] \[plant_sim\]: '


def lockstep_rate(log: Path) -> float:
    """
    Return the lockstep steps/s of a run from its plant log: start to end, nothing else.

    The plant logs when every node is connected (lockstep starts) and when ``end_time`` is
    reached after N steps; the log times of the two lines bound the lockstep phase alone
    (no process start, discovery or shutdown).
    """
    text = log.read_text()
    start = re.search(LOG_TIME + 'all nodes connected', text)
    end = re.search(LOG_TIME + r'end_time \S+ s reached after (\d+) steps', text)
    if not (start and end):
        raise RuntimeError(f'{log}: no lockstep start and end lines')
    return int(end.group(2)) / (float(end.group(1)) - float(start.group(1)))


def main() -> None:
    """Run the three measurements and print them."""
    parser = argparse.ArgumentParser()
    parser.add_argument('--steps', type=int, default=5000, help='lockstep steps to time')
    args = parser.parse_args()
    rtt = round_trip()
    print(f'round trip: median {np.median(rtt) * 1e6:.0f} us, p99 '
          f'{np.percentile(rtt, 99) * 1e6:.0f} us')
    period = 1e-4  # s, the nominal scenario's control period (10 kHz)
    with tempfile.TemporaryDirectory() as logs:
        rates = {}
        for label, bag in (('unrecorded', False), ('recorded', True)):
            folder = Path(logs, label)
            folder.mkdir()
            run = bringup.run('nominal', 'proposed', args.steps * period, log_dir=str(folder),
                              bag=str(folder / 'bag') if bag else None)
            assert run.ok, (label, run)
            rates[label] = lockstep_rate(folder / 'plant_sim.log')
        median = np.median(rtt)
        for label, rate in rates.items():
            print(f'lockstep {label}: {rate:.0f} steps/s ({args.steps} steps; target >= 2000); '
                  f'round trips per step = {1 / rate / median:.2f}')
        real = bringup.run('nominal', None, 3.0, log_dir=logs, realtime=True)
        if not real.ok:
            log = Path(logs, 'force_controller.log')
            why = [line for line in log.read_text().splitlines() if 'rejected' in line]
            print(f'real-time: run failed ({real.error}) ' + (why[-1] if why else ''))
            return
        report = Path(logs, 'plant_sim.log').read_text()
        line = re.search(r'real-time: .*', report)
        print(line.group(0) if line else 'real-time: no timing report in the plant log')


if __name__ == '__main__':
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    main()
