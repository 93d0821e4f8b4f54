"""
Sustained lossless recording rate of ``bag_recorder`` against a naive rclpy recorder.

A lockstep-like source in this process publishes, per step k, the eight per-step topics of the
system in the loop's order (``/clock`` = t_k, ``sim/disturbance``, ``sim/contact_force``,
``sim/joint_states``, ``joint_states``, ``force``, then the controller's ``command`` and the
observer's ``estimate_terms``), every one stamped t_k and serialized CDR as the nodes publish
them (``piezo_force_control.messages.cdr``), and,
like ``plant_sim`` with ``wait_for_recorder``, starts step k only when
``recorder/recorded_time`` >= t_{k-W}. The recorder runs in its own process. The rate is
steps (and messages) per second of wall time from the first step until the recorder reports
the last one; the bag is then closed (SIGINT) and its message count checked.

Recorders compared:

* ``naive``: one process, ``rclpy.spin`` with the ``SingleThreadedExecutor``, one callback
  per message (``raw=True``), each writing to the ``rosbags`` writer with the receipt time;
  it reports progress by message counts (``python bench_recorder.py --naive-recorder``).
* ``bag_recorder``: this package's node (drain on wake + writer thread), MCAP and sqlite3.
* ``source only``: the source with nobody to wait for (its own ceiling).

Run: ``python benchmarks/bench_recorder.py [--steps 20000] [--window 200]`` in the venv, with
your own ``ROS_DOMAIN_ID``.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from piezo_force_control.messages import topics  # noqa: E402
from piezo_sim.plant import topics as sim_topics  # noqa: E402

RECORDED_TIME = 'recorder/recorded_time'
SOURCE_TOPICS = (topics.CLOCK, sim_topics.SIM_DISTURBANCE, sim_topics.SIM_CONTACT_FORCE,
                 sim_topics.SIM_JOINT_STATES, topics.JOINT_STATES, topics.FORCE, topics.COMMAND,
                 topics.ESTIMATE_TERMS)
"""The eight per-step topics, in the order the lockstep loop (plant_sim, then the controller,
then the observer) publishes them."""

FRAME_ID = b'piezo_tip'
JOINT = b'piezo_z'
AXIS = 2

PERIOD_NS = 100_000
"""Sim period of the source (10 kHz)."""


def value_of(step: int, topic_index: int) -> float:
    """
    Return the value the source publishes at ``step`` on ``SOURCE_TOPICS[topic_index]``.

    It is the force of a wrench, the position (and velocity) of a joint state and every
    component of a vector.
    """
    return step + topic_index / 16.0


def message_bytes(topic: topics.Topic, stamp_ns: int, value: float) -> bytes:
    """Return the serialized message of ``topic`` stamped ``stamp_ns`` carrying ``value``."""
    from piezo_force_control.messages import cdr
    if topic is topics.CLOCK:
        return cdr.HEADER + cdr.stamp_bytes(stamp_ns)
    if topic.type == 'geometry_msgs/msg/WrenchStamped':
        return cdr.wrench(stamp_ns, FRAME_ID, AXIS, value)
    if topic.type == 'sensor_msgs/msg/JointState':
        return cdr.joint_state(stamp_ns, FRAME_ID, JOINT, value, value)
    return cdr.vector3(stamp_ns, b'', value, value, value)


class LockstepSource:
    """
    Publish the system's per-step topics step by step, waiting for the recorder like the plant.

    Parameters
    ----------
    window : int
        Steps the source may run ahead of ``recorder/recorded_time`` (the plant's
        ``recorder_window``); 0 publishes without waiting.
    namespace : str
        Namespace of the source node (relative topic names resolve in it).
    depth : int, optional
        History depth of the per-step publishers (default: the system's, ``CONTROL_DEPTH``).
    clock_decimation : int
        ``/clock`` is published every this many steps (as ``plant_sim`` does).

    """

    def __init__(self, window: int = 40, namespace: str = '', depth: int | None = None,
                 clock_decimation: int = 1) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions

        from piezo_force_control.nodes.qos import qos

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('lockstep_source', namespace=namespace,
                                      context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.window = window
        self.clock_decimation = clock_decimation
        self.recorded = -math.inf
        self.progress_messages = 0
        profiles = [qos(topic) for topic in SOURCE_TOPICS]
        if depth is not None:
            profiles = [QoSProfile(history=p.history, depth=depth, reliability=p.reliability,
                                   durability=p.durability) for p in profiles]
        self.publishers = [self.node.create_publisher(self._msg_class(topic), topic.name,
                                                      profile)
                           for topic, profile in zip(SOURCE_TOPICS, profiles)]
        from std_msgs.msg import Float64
        self.node.create_subscription(
            Float64, RECORDED_TIME, self._on_recorded,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    @staticmethod
    def _msg_class(topic: topics.Topic) -> Any:
        from piezo_force_control.nodes.recorder_node import message_class
        return message_class(topic.type)

    def _on_recorded(self, msg: Any) -> None:
        self.recorded = msg.data
        self.progress_messages += 1

    def spin(self, seconds: float) -> None:
        """Process incoming messages for up to ``seconds``."""
        self.executor.spin_once(timeout_sec=seconds)

    def wait_ready(self, timeout: float = 20.0, subscribers: int = 1) -> None:
        """Wait until the recorder reports (ready) and every topic has ``subscribers``."""
        deadline = time.monotonic() + timeout
        while (self.recorded == -math.inf
               or any(p.get_subscription_count() < subscribers for p in self.publishers)):
            if time.monotonic() > deadline:
                raise TimeoutError(f'no recorder ready within {timeout:g} s '
                                   f'(recorded_time {self.recorded})')
            self.spin(0.05)

    def run(self, steps: int, first: int = 0, timeout: float = 120.0,
            rate: float = 0.0, resend: tuple[int, ...] = ()) -> float:
        """
        Publish steps ``first`` .. ``first + steps - 1``; return the wall time taken (s).

        ``rate`` (steps/s, wall time) paces the steps like a loop of that speed; 0: as fast as
        the window allows. Each step in ``resend`` is published twice (the plant re-sending a
        step whose command is overdue, and the nodes answering it again).
        """
        start = time.monotonic()
        deadline = start + timeout
        publishers = self.publishers
        for k in range(first, first + steps):
            if rate > 0.0:
                delay = start + (k - first) / rate - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
            if self.window:
                need = (k - self.window) * PERIOD_NS * 1e-9
                while self.recorded < need - 1e-12:
                    if time.monotonic() > deadline:
                        raise TimeoutError(f'recorder stuck at {self.recorded} s before step {k}')
                    self.spin(0.1)
            stamp = k * PERIOD_NS
            for copy in range(2 if k in resend else 1):
                if k % self.clock_decimation == 0 and not copy:
                    publishers[0].publish(message_bytes(topics.CLOCK, stamp, 0.0))
                for index in range(1, len(SOURCE_TOPICS)):
                    publishers[index].publish(
                        message_bytes(SOURCE_TOPICS[index], stamp, value_of(k, index)))
        return time.monotonic() - start

    def wait_recorded(self, step: int, timeout: float = 30.0) -> None:
        """Wait until ``recorder/recorded_time`` covers ``step``."""
        deadline = time.monotonic() + timeout
        while self.recorded < step * PERIOD_NS * 1e-9 - 1e-12:
            if time.monotonic() > deadline:
                raise TimeoutError(f'recorded_time {self.recorded} s never reached step {step}')
            self.spin(0.02)

    def close(self) -> None:
        """Destroy the node and shut its context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def naive_recorder(bag: str, every: int = 10) -> int:
    """Record the source's topics the straightforward way (see the module docstring)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores
    from std_msgs.msg import Float64

    from piezo_force_control.nodes.recorder_node import stamp_of

    rclpy.init()
    node = rclpy.create_node('naive_recorder')
    typestore = get_typestore(Stores.ROS2_JAZZY)
    writer = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    counts = [0] * len(SOURCE_TOPICS)
    clocks: list[int] = []
    progress = node.create_publisher(
        Float64, RECORDED_TIME, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                           durability=DurabilityPolicy.TRANSIENT_LOCAL))
    published = [-every]

    def callback(index: int, connection: Any, data: bytes) -> None:
        writer.write(connection, node.get_clock().now().nanoseconds, data)
        counts[index] += 1
        if index == 0:
            clocks.append(stamp_of(data))
        done = min(counts) - 1
        if done >= published[0] + every:
            published[0] = done
            progress.publish(Float64(data=clocks[done] * 1e-9))

    def heartbeat() -> None:
        if not clocks:
            progress.publish(Float64(data=0.0))
        elif min(counts):
            progress.publish(Float64(data=clocks[min(counts) - 1] * 1e-9))

    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    for index, topic in enumerate(SOURCE_TOPICS):
        msg_class = LockstepSource._msg_class(topic)
        connection = writer.add_connection(node.resolve_topic_name(topic.name), topic.type,
                                           typestore=typestore)
        node.create_subscription(
            msg_class, topic.name,
            lambda data, index=index, connection=connection: callback(index, connection, data),
            qos, raw=True)
    node.create_timer(0.1, heartbeat)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        writer.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _recorder_command(kind: str, bag: Path) -> list[str]:
    if kind == 'naive':
        return [sys.executable, str(Path(__file__).resolve()), '--naive-recorder', str(bag)]
    storage = kind.split(':')[1]
    return [sys.executable, '-m', 'piezo_force_control.nodes.recorder_node', '--ros-args',
            '-p', f'bag_path:={bag}', '-p', f'storage:={storage}', '--disable-rosout-logs']


def bag_message_count(bag: Path) -> int:
    """Return the number of messages in a closed bag (rosbags)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        return sum(c.msgcount for c in reader.connections)


def _cpu_seconds(pid: int) -> float:
    """Return user + system CPU time (s) of a live process (Linux /proc)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def measure(kind: str, steps: int, window: int, workdir: Path,
            depth: int | None = None, rate: float = 0.0) -> dict[str, Any]:
    """Run the source against one recorder; return rate, completeness and CPU use."""
    bag = workdir / kind.replace(':', '_')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    process = None
    if kind != 'source only':
        process = subprocess.Popen(_recorder_command(kind, bag), env=env,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    source = LockstepSource(window=window if process else 0, depth=depth)
    try:
        if process:
            source.wait_ready()
        else:
            time.sleep(0.5)
        cpu0 = time.process_time()
        recorder0 = _cpu_seconds(process.pid) if process else math.nan
        start = time.monotonic()
        source.run(steps, rate=rate)
        if process:
            source.wait_recorded(steps - 1, timeout=120.0)
        wall = time.monotonic() - start
        cpu = time.process_time() - cpu0
        recorder_cpu = _cpu_seconds(process.pid) - recorder0 if process else math.nan
        progress = source.progress_messages
    finally:
        source.close()
        if process:
            process.send_signal(signal.SIGINT)
            _, err = process.communicate(timeout=60)
            if process.returncode != 0:
                print(err.decode(errors='replace'), file=sys.stderr)
    expected = steps * len(SOURCE_TOPICS)
    count = bag_message_count(bag) if process else expected
    return {'recorder': kind, 'steps_per_s': steps / wall, 'msgs_per_s': expected / wall,
            'complete': f'{count}/{expected}', 'source_cpu_pct': 100 * cpu / wall,
            'recorder_cpu_pct': 100 * recorder_cpu / wall,
            'recorder_us_per_msg': 1e6 * recorder_cpu / expected,
            'progress_msgs': progress}


def main(argv: list[str] | None = None) -> int:
    """Measure every recorder once and print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--steps', type=int, default=20000, help='lockstep steps per run')
    parser.add_argument('--window', type=int, default=40,
                        help="steps the source may lead the recorder (plant's recorder_window)")
    parser.add_argument('--recorders', default='source only,naive,bag_recorder:mcap,'
                        'bag_recorder:sqlite3', help='comma-separated list')
    parser.add_argument('--rate', type=float, default=0.0,
                        help='pace the source at this many steps/s (0: as fast as allowed)')
    parser.add_argument('--naive-recorder', metavar='BAG', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.naive_recorder:
        return naive_recorder(args.naive_recorder)
    print(f'{args.steps} steps x {len(SOURCE_TOPICS)} topics, window {args.window} steps, '
          f'ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")}, {os.cpu_count()} CPUs')
    rows = []
    with tempfile.TemporaryDirectory(prefix='bench-recorder-') as workdir:
        for kind in args.recorders.split(','):
            row = measure(kind.strip(), args.steps, args.window, Path(workdir), rate=args.rate)
            rows.append(row)
            print(f"  {row['recorder']:22s} {row['steps_per_s']:8.0f} steps/s "
                  f"{row['msgs_per_s']:8.0f} msg/s  bag {row['complete']}", flush=True)
    print()
    print(f'| recorder | steps/s ({len(SOURCE_TOPICS)} msgs/step) | messages/s | in the bag '
          '| recorder CPU % '
          '| recorder CPU us/msg | source CPU % |')
    print('| --- | --- | --- | --- | --- | --- | --- |')
    for row in rows:
        print(f"| {row['recorder']} | {row['steps_per_s']:.0f} | {row['msgs_per_s']:.0f} | "
              f"{row['complete']} | {row['recorder_cpu_pct']:.0f} | "
              f"{row['recorder_us_per_msg']:.0f} | {row['source_cpu_pct']:.0f} |")
    print('\n"source only": the source publishing with no recorder to wait for (no subscriber).')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
