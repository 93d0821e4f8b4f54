"""
Print the node figures in one run (not a test).

    python benchmarks/bench_nodes.py [--steps 5000]
    python benchmarks/bench_nodes.py --realtime-hold 60 [--mode pi] [--params FILE]

1. raw round trip of a Float64 between two Python processes (the nodes' executor and QoS):
   median and p99;
2. lockstep steps per second of the 3-process loop (plant, observer, controller: stamped
   ``force`` and ``joint_states`` out, ``command`` back, ``estimate_terms`` off the critical
   path), unrecorded and recorded by ``bag_recorder`` (all of the system's topics, MCAP), and
   for both the step period in round trips ("round trips per step"; the critical path of a
   step is one round trip: sample out, command back);
3. real-time mode at 1 kHz: achieved rate and period jitter (p50 / p99), from the plant.
Every figure comes from this one run. Target: >= 2,000 lockstep steps/s on 2 cores.

``--realtime-hold SECONDS`` instead runs ``bringup --realtime`` (``config/realtime.yaml``, the
mode it sets unless ``--mode``; ``--scenario``, default nominal) for that long in wall time,
with a monitor in this process subscribed to ``sim/contact_force`` only (the recorder's nine
topics would load the loop), and prints the largest |F - F_d| / F_d and the RMS after the
transient (``--settle`` s after the first contact), the plant's timing and command-gate line,
and the faults latched. Target: the proposed controller within 2 % of F_d for 60 s,
no fault latched.
"""

import argparse
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np
from piezo_sim.bringup import cli as bringup
from piezo_sim.plant import topics as sim_topics

ECHO = '''
import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import Float64
from piezo_force_control.nodes.qos import CONTROL_QOS
from piezo_force_control.nodes.process.spin import make_executor
rclpy.init()
node = rclpy.create_node('bench_echo')
pub = node.create_publisher(Float64, 'bench_pong', CONTROL_QOS)
node.create_subscription(Float64, 'bench_ping', pub.publish, CONTROL_QOS)
executor = make_executor()
executor.add_node(node)
try:
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
except (KeyboardInterrupt, ExternalShutdownException):  # SIGINT: the end of the benchmark
    pass
'''


def round_trip(n: int = 3000) -> np.ndarray:
    """Return n round-trip times (s) of a Float64 ping-pong with another process."""
    import rclpy
    from piezo_force_control.nodes.qos import CONTROL_QOS
    from piezo_force_control.nodes.process.spin import make_executor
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


def lockstep_phase(log: Path) -> tuple[float, float, int]:
    """
    Return the (start, end) log times (epoch s) and the step count of a run's lockstep phase.

    The plant logs when every node is connected (lockstep starts) and when ``end_time`` is
    reached after N steps; the two lines bound the lockstep phase alone (no process start,
    discovery or shutdown).
    """
    text = log.read_text()
    start = re.search(LOG_TIME + 'all nodes connected', text)
    end = re.search(LOG_TIME + r'end_time \S+ s reached after (\d+) steps', text)
    if not (start and end):
        raise RuntimeError(f'{log}: no lockstep start and end lines')
    return float(start.group(1)), float(end.group(1)), int(end.group(2))


def lockstep_rate(log: Path) -> float:
    """Return the lockstep steps/s of a run from its plant log (:func:`lockstep_phase`)."""
    start, end, steps = lockstep_phase(log)
    return steps / (end - start)


class ContactMonitor:
    """``sim/contact_force`` (stamp ns, N) of a running system, gathered in a thread."""

    def __init__(self) -> None:
        import rclpy
        from piezo_force_control.messages import cdr
        from piezo_force_control.nodes.qos import qos
        from rclpy.context import Context
        from rclpy.experimental import EventsExecutor
        from geometry_msgs.msg import WrenchStamped
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_contact_monitor', context=self.context)
        self.samples: list[tuple[int, float]] = []
        axis = cdr.AXES['z']
        self.node.create_subscription(
            WrenchStamped, sim_topics.SIM_CONTACT_FORCE.name,
            lambda data: self.samples.append((cdr.stamp(data), cdr.wrench_force(data, axis))),
            qos(sim_topics.SIM_CONTACT_FORCE), raw=True)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> np.ndarray:
        """Stop; return the samples as an (n, 2) array of (time s, contact force N)."""
        self._stop.set()
        self._thread.join()
        self.node.destroy_node()
        self.context.try_shutdown()
        data = np.array(self.samples, dtype=float).reshape(-1, 2)
        data[:, 0] *= 1e-9
        return data


def realtime_hold(duration: float, mode: str | None, files: list[str], settle: float,
                  save: str | None = None, scenario: str = 'nominal') -> None:
    """Run real time for ``duration`` s of wall time; print how well F_d was held."""
    from piezo_force_control import params
    from piezo_force_control.resources import config_path
    from piezo_sim.offline.runner import params_files
    setpoint = params.load_params(params.NODE_CONTROLLER, params_files(
        scenario, [str(config_path('realtime.yaml')), *files]))['force_setpoint']
    with tempfile.TemporaryDirectory() as temporary:
        logs = f'{save}.logs' if save else temporary  # with --save, the logs are kept
        os.makedirs(logs, exist_ok=True)
        monitor = ContactMonitor()
        try:
            run = bringup.run(scenario, mode, duration, files, log_dir=logs, realtime=True,
                              run_timeout=duration + 120.0)
        finally:
            data = monitor.close()
            if save:
                np.save(save, data)
        line = re.search(r'real-time: .*', Path(logs, 'plant_sim.log').read_text())
        print(line.group(0) if line else 'real-time: no timing report in the plant log')
    label = f'{scenario} / {mode or "realtime.yaml"}'
    print(f'{label}: run ok={run.ok}; faults latched: {run.faults or "none"}'
          + (f'; error: {run.error}' if run.error else ''))
    touching = np.flatnonzero(data[:, 1] > 0.0)
    if not touching.size:
        print(f'{label}: never touched the object ({len(data)} samples)')
        return
    start = data[touching[0], 0] + settle
    window = data[data[:, 0] >= start]
    error = window[:, 1] - setpoint
    span = window[-1, 0] - window[0, 0] if len(window) else 0.0
    print(f'{label}: {len(data)} samples; after the transient ({settle:g} s after contact, '
          f'{span:.1f} s, {len(window)} samples): max |F - F_d| / F_d '
          f'{np.max(np.abs(error)) / setpoint:.3%}, RMS {np.sqrt(np.mean(error ** 2)) * 1e6:.1f} '
          f'uN; target within 2 % for 60 s, no fault')


def main() -> None:
    """Run the three measurements and print them (or ``--realtime-hold``)."""
    parser = argparse.ArgumentParser()
    parser.add_argument('--steps', type=int, default=5000, help='lockstep steps to time')
    parser.add_argument('--realtime-hold', type=float, metavar='SECONDS',
                        help='only: real time for this wall time, F_d held how well')
    parser.add_argument('--mode', default=None, help='with --realtime-hold: control law '
                        "(default: realtime.yaml's)")
    parser.add_argument('--params', action='append', default=[], metavar='FILE',
                        help='with --realtime-hold: extra params file (repeatable)')
    parser.add_argument('--settle', type=float, default=1.0,
                        help='with --realtime-hold: transient after first contact (s)')
    parser.add_argument('--scenario', default='nominal', help='with --realtime-hold: the '
                        'paper scenario')
    parser.add_argument('--save', metavar='NPY', help='with --realtime-hold: write the '
                        '(time s, contact force N) samples')
    args = parser.parse_args()
    if args.realtime_hold:
        realtime_hold(args.realtime_hold, args.mode, args.params, args.settle, args.save,
                      args.scenario)
        return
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
