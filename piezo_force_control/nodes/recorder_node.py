"""
ROS 2 node ``bag_recorder``: lossless rosbag2 recording of the lockstep control loop.

Writes the system's topics (default: every topic of :mod:`piezo_force_control.topics`) into a
rosbag2 bag with ``rosbags`` (MCAP by default, sqlite3 selectable), with message definitions
and rihs01 hashes of the ROS 2 Jazzy typestore and the publishers' offered QoS, so that
``ros2 bag info`` / ``ros2 bag play`` on Jazzy and Foxglove open it. Messages are taken as
serialized CDR (``raw=True``) and written as they are; only the 8-byte stamps of ``/clock``
and of the ``force`` header are read.

Throughput
    rclpy's ``SingleThreadedExecutor`` rebuilds its wait set from every entity of the node on
    each wake-up and dispatches one callback per message: 55-80 us of CPU per message here,
    about 2,000 lockstep steps/s of 9 messages at most, with no CPU left. :class:`RecorderExecutor`
    (passed to ``rclpy.spin``) waits on a wait set of just the recorded subscriptions and takes
    every queued message of the ready ones (``Subscription.handle.take_message``); timers and
    parameter services get a full ``spin_once`` every 20 ms. The ``rosbags`` writer runs in
    its own thread. Measured (``benchmarks/bench_recorder.py``): about 4,000 steps/s (36 k
    msg/s, limited by the Python source), 22 us of CPU per message; at 1,000 steps/s it uses
    35-40 % of a core, of which about 20 % is Fast DDS receiving (a recorder that never takes
    costs that much).

Timestamps (parameter ``stamp``)
    ``step`` (default): the sim time of the lockstep step a message belongs to, found from
    DDS publication (source) timestamps, which order the messages of all publishers on one
    host. The time references are the ``force`` header stamps (one per step; ``/clock`` may be
    decimated):

    * ``force``: its header stamp; ``/clock``: its value;
    * other topics published by the plant (``sim/*``, ``position``, ``velocity``): the stamp
      of the next ``force`` published (the plant publishes a step as one batch with ``force``
      last: an interface rule of ``plant_sim``);
    * everything else (``disturbance_estimate``, ``control_effort``, ``voltage_command``,
      ``force_setpoint``, ...): the stamp of the newest ``force`` published before it (they
      are computed from it; a message published only after the plant's next ``force``, e.g.
      ``control_effort`` when the controller is preempted between ``voltage_command`` and it,
      gets the next step's stamp).

    Without ``force`` among the topics, ``/clock`` is the reference (newest before); with
    neither, the publication time (system clock). Messages published before the first
    reference get its stamp. So every message of step k is stamped t_k whatever the
    recorder's lag, and the bag is ordered by step and, within a step, by publication. A
    message is written once a later reference has arrived (its stamp is then certain), or
    after 0.1 s.

    ``receipt``: the node's clock when the message is taken, as ``ros2 bag record`` does (with
    ``use_sim_time`` sim time as far as ``/clock`` has arrived; lags by the recorder's delay).

Flow control: ``recorder/recorded_time`` (std_msgs/Float64, s; reliable, transient local,
depth 1)
    Value r: for every recorded topic that has sent a message, except latched ones
    (``force_setpoint``) and ``/clock`` when ``force`` is the reference, every message stamped
    <= r has been received (topics are reliable and ordered, so it suffices that each topic's
    newest message belongs to a step >= the one stamped r); the recorder writes all of them
    before it closes the bag, and they are on disk after the next flush. In lockstep: every
    message of every step with t_k <= r. It is published when it has advanced by
    ``progress_every`` reference steps, and as a heartbeat every ``progress_period``. Before
    any reference message the heartbeat carries 0.0, and only once every recorded topic with
    publishers in the graph is matched by the recorder's subscription ("ready").

    The plant (``wait_for_recorder``) starts step k only when r >= t_{k-W}, W its
    ``recorder_window``. No deadlock needs W > ``progress_every``. No loss needs the
    in-flight messages bounded: the per-step publishers keep ``CONTROL_DEPTH`` (100) samples
    for retransmission, and Fast DDS shared memory drops samples when much more than about
    500 messages are in flight to one process, so W + ``progress_every`` should stay below
    about 50 steps of 9 messages (measured with the recorder as the bottleneck: W = 40
    lossless and fastest; W = 60 half as fast; W = 200 loses 0.2-0.6 % of the messages).

Stop and crash
    SIGINT and SIGTERM: rclpy's handler ends the spin (no ``KeyboardInterrupt``: ``main``
    installs a no-op Python SIGINT handler, so no message is dropped between being taken and
    queued); the recorder then takes what is still queued in its subscriptions, writes every
    message and closes the bag (MCAP summary and metadata.yaml). Every ``flush_period`` the
    writer closes the current MCAP chunk and flushes the file (sqlite3: commits). After
    SIGKILL the folder holds no metadata.yaml and an MCAP file without summary (rosbags
    refuses it) whose chunks up to the last flush are readable with the ``mcap`` stream reader
    (or a .db3 whose committed messages sqlite3 reads); what arrived in the last
    ``flush_period`` is lost. :func:`piezo_force_control.evaluation.bag.salvage` rewrites such
    a file into a closed bag (``evaluate`` does it by itself).
"""

from __future__ import annotations

from array import array
from bisect import bisect_left, bisect_right
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
import importlib
import json
import math
from pathlib import Path
import signal
import struct
import sys
import threading
import time
from typing import Any

from piezo_force_control import params, topics
from piezo_force_control.nodes.common import ParameterBinding
from piezo_force_control.nodes.common import qos as topic_qos
from piezo_force_control.profiles import PARAMETERS as PROFILE
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
import rclpy.logging
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from std_msgs.msg import Float64

NODE_NAME = 'bag_recorder'
RECORDED_TIME = topics.RECORDED_TIME.name
"""Progress topic (std_msgs/Float64, s): see the module docstring for its exact meaning."""

RECORDED_TIME_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""QoS of ``recorder/recorded_time`` (matches reliable volatile and transient subscribers)."""

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
STAMPS = ('step', 'receipt')
HOLD_TIMEOUT = 0.1
"""Wall time (s) after which a message still waiting for a later reference is written."""
WRITE_PERIOD = 0.02
"""Wall time (s) between two batches of the writer thread."""
DRAIN_LIMIT = 5000
"""Messages one :meth:`BagRecorder.drain` takes at most before other work runs."""

# How a topic's messages are stamped (module docstring, "Timestamps").
OWN = 'own'          # the stamp in the message: force header, /clock value
NEXT = 'next'        # the next reference published: the plant's batch, force last
BEFORE = 'before'    # the newest reference published before: computed from it

_INFINITE = QosTime(2147483647, 4294967295)  # rmw's "infinite" duration as rosbag2 writes it
_FAR = 2 ** 63 - 1


@dataclass
class RecordedTopic:
    """One recorded topic: resolved name, type, message class, QoS role and stamp rule."""

    name: str
    type: str
    msg_class: Any
    latched: bool
    system: topics.Topic | None
    rule: str = BEFORE


def topic_spec(entry: str) -> tuple[str, str, topics.Topic | None]:
    """
    Return ``(name, type, system topic or None)`` of an entry of parameter ``topics``.

    An entry is a topic of :data:`piezo_force_control.topics.ALL` by name (``force``,
    ``/clock``), or ``name:package/msg/Type`` for any other topic (reliable, volatile).
    """
    name, _, msgtype = entry.partition(':')
    if not msgtype:
        for topic in topics.ALL:
            if topic.name.lstrip('/') == name.lstrip('/'):
                return name if name.startswith('/') else topic.name, topic.type, topic
        known = ', '.join(topic.name for topic in topics.ALL)
        raise ValueError(f"topics entry {entry!r} is not a system topic ({known}); write "
                         "'name:package/msg/Type' for another one")
    return name, msgtype, None


def message_class(msgtype: str) -> Any:
    """Return the Python message class of ``package/msg/Type``."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def stamp_of(data: bytes) -> int:
    """
    Return the ``builtin_interfaces/Time`` at the start of a CDR message, in ns.

    That is the whole of ``rosgraph_msgs/Clock`` and the header stamp of stamped messages.
    """
    fmt = '<iI' if data[1] & 1 else '>iI'
    sec, nanosec = struct.unpack_from(fmt, data, 4)
    return sec * 1_000_000_000 + nanosec


def _qos_time(duration: Duration) -> QosTime:
    ns = duration.nanoseconds
    if ns >= _FAR or ns < 0:
        return _INFINITE
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def bag_qos(profile: QoSProfile) -> Qos:
    """Return a rosbags ``Qos`` from an rclpy QoS profile (an offered one from the graph)."""
    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               _qos_time(profile.deadline), _qos_time(profile.lifespan),
               QosLiveliness(int(profile.liveliness)),
               _qos_time(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


class References:
    """
    The time references taken so far: publication time (source timestamp) and stamp, in ns.

    Appended by the executor thread, read by the writer thread (int64 arrays: appends and
    lookups are atomic under the GIL; 16 bytes per step).
    """

    def __init__(self) -> None:
        self.source = array('q')
        self.stamp = array('q')

    def add(self, source_ns: int, stamp_ns: int) -> None:
        """Append one reference message."""
        self.source.append(source_ns)
        self.stamp.append(stamp_ns)

    def before(self, source_ns: int) -> int:
        """Return the index of the newest reference published at or before ``source_ns``."""
        return bisect_right(self.source, source_ns) - 1

    def after(self, source_ns: int) -> int:
        """Return the index of the oldest reference published at or after ``source_ns``."""
        return bisect_left(self.source, source_ns)

    def __len__(self) -> int:
        """Return the number of references."""
        return len(self.stamp)


class BagWriterThread(threading.Thread):
    """
    The thread that owns the ``rosbags`` writer: stamps, orders, writes and flushes.

    The executor thread appends ``(source_ns, topic index, bytes, stamp or None)`` to
    :attr:`inbox`; this thread takes them every :data:`WRITE_PERIOD`, stamps those without
    a stamp by the rule of their topic (module docstring), writes them in (stamp,
    publication) order, and every ``flush_period`` closes the MCAP chunk and flushes the file
    (sqlite3: commits).
    """

    def __init__(self, writer: Writer, recorded: list[RecordedTopic], references: References,
                 flush_period: float, typestore: Any) -> None:
        super().__init__(name='bag_writer', daemon=True)
        self.writer = writer
        self.topics = recorded
        self.references = references
        self.flush_period = flush_period
        self.typestore = typestore
        self.inbox: deque[tuple[int, int, bytes, int | None]] = deque()
        self.offered: dict[int, list[Qos]] = {}
        self.counts = [0] * len(recorded)
        self.error: BaseException | None = None
        self.opened = threading.Event()
        self._rules = [topic.rule for topic in recorded]
        self._connections: dict[int, Any] = {}
        self._pending: list[tuple[int, int, bytes, int | None, float]] = []
        self._stop_event = threading.Event()
        self._last_flush = time.monotonic()

    def stop(self) -> None:
        """Ask the thread to write everything, close the bag and end."""
        self._stop_event.set()

    def run(self) -> None:
        """Open the bag, write batches until stopped, then the rest, then close the bag."""
        try:
            self.writer.open()  # here: sqlite3 objects belong to the thread that made them
        except BaseException as error:
            self.error = error
            self.opened.set()
            return
        self.opened.set()
        try:
            while not self._stop_event.wait(WRITE_PERIOD):
                self._batch(final=False)
                if self.flush_period > 0.0 and \
                        time.monotonic() - self._last_flush >= self.flush_period:
                    self.flush()
            self._batch(final=True)
            self.writer.close()
        except BaseException as error:  # reported by the node, which then stops
            self.error = error

    def _batch(self, final: bool) -> None:
        inbox, pending, now = self.inbox, self._pending, time.monotonic()
        while inbox:
            pending.append(inbox.popleft() + (now,))
        if not pending:
            return
        refs = self.references
        if final:
            ready, self._pending = pending, []
        else:
            newest = refs.source[-1] if len(refs) else -1
            ready, self._pending = [], []
            for item in pending:
                if item[3] is not None or item[0] < newest or now - item[4] > HOLD_TIMEOUT:
                    ready.append(item)
                else:
                    self._pending.append(item)
        rows = []
        rules, have_refs = self._rules, len(refs) > 0
        for source, index, data, stamp, _ in ready:
            if stamp is None:
                if not have_refs:
                    stamp = source
                elif rules[index] == NEXT:
                    stamp = refs.stamp[min(refs.after(source), len(refs) - 1)]
                else:
                    stamp = refs.stamp[max(refs.before(source), 0)]
            rows.append((stamp, source, index, data))
        rows.sort(key=lambda row: (row[0], row[1]))
        write, counts, connections = self.writer.write, self.counts, self._connections
        for stamp, _, index, data in rows:
            connection = connections.get(index)
            if connection is None:
                connection = self._connect(index)
            write(connection, stamp, data)
            counts[index] += 1

    def _connect(self, index: int) -> Any:
        topic = self.topics[index]
        connection = self.writer.add_connection(
            topic.name, topic.type, typestore=self.typestore,
            offered_qos_profiles=self.offered.get(index, []))
        self._connections[index] = connection
        return connection

    def flush(self) -> None:
        """Put what is written so far on disk (MCAP: close the chunk; sqlite3: commit)."""
        self._last_flush = time.monotonic()
        storage = self.writer.storage
        if storage is None:
            return
        if hasattr(storage, 'close_chunk'):  # rosbags McapWriter
            if storage.chunk.msgs:
                storage.close_chunk()
            storage.bio.flush()
        elif hasattr(storage, 'conn'):  # rosbags Sqlite3Writer
            storage.conn.commit()


class BagRecorder(Node):
    """
    Record topics into a rosbag2 bag and report progress on ``recorder/recorded_time``.

    ROS parameters (all read-only)
    ------------------------------
    bag_path : str
        Output folder (required; must not exist).
    storage : str
        ``mcap`` (default) or ``sqlite3``.
    topics : list of str
        Topics to record (default: every topic of ``topics.ALL``); relative names are resolved
        in the node's namespace.
    qos_depth : int
        History depth of the recorder's subscriptions (messages).
    progress_every : int
        Reference steps between two progress messages while recording.
    progress_period : float
        Heartbeat period of the progress topic (s, wall time).
    flush_period : float
        Wall time (s) between two flushes to disk (0: only at close).
    stamp : str
        Timestamp rule: ``step`` or ``receipt`` (module docstring).
    scenario, controller : str
        Written into the bag's custom metadata (read back by ``evaluate``).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._declare_parameters()
        value = self._value
        bag_path = value('bag_path')
        if not bag_path:
            raise ValueError('bag_path is required: the output bag folder (-p bag_path:=DIR)')
        storage = value('storage')
        if storage not in STORAGES:
            raise ValueError(f'storage = {storage!r} must be one of {", ".join(STORAGES)}')
        self.stamp_rule = value('stamp')
        if self.stamp_rule not in STAMPS:
            raise ValueError(f'stamp = {self.stamp_rule!r} must be one of {", ".join(STAMPS)}')
        entries = list(value('topics') or [])
        if not entries:
            raise ValueError('topics = [] : give at least one topic to record')
        self.depth = value('qos_depth')
        self.progress_every = value('progress_every')
        self.bag_path = Path(bag_path)
        if self.bag_path.exists():
            raise ValueError(f'bag_path = {bag_path!r} exists already; choose a new folder')
        self.recorded = self._topics(entries)
        typestore = get_typestore(Stores.ROS2_JAZZY)
        for topic in self.recorded:
            if topic.type not in typestore.fielddefs:
                raise ValueError(f'topic {topic.name}: type {topic.type} is not in the ROS 2 '
                                 'Jazzy typestore of rosbags')

        writer = Writer(self.bag_path, version=9, storage_plugin=STORAGES[storage])
        for key in ('scenario', 'controller'):
            if value(key):
                writer.set_custom_data(key, value(key))
        writer.set_custom_data('recorder.stamp', self.stamp_rule)
        self.references = References()
        self.writer = BagWriterThread(writer, self.recorded, self.references,
                                      value('flush_period'), typestore)
        self._inbox = self.writer.inbox

        # Progress: newest source timestamp per topic (inf until its first one), over every
        # topic but latched ones and /clock when force is the reference (it may be decimated).
        self._steps = [i for i, t in enumerate(self.recorded) if not t.latched
                       and (t.rule != OWN or i == self._reference)]
        self._newest = [math.inf] * len(self.recorded)
        self._received = [0] * len(self.recorded)
        self._last_sequence = [0] * len(self.recorded)
        self.lost = [0] * len(self.recorded)
        self._published_index = -1
        self._published_value: float | None = None
        self._ready = False
        self._warned = False
        self._closed = False
        self._started = time.monotonic()
        self._cpu_start = time.process_time()
        self._progress_msg = Float64()
        self._progress_pub = self.create_publisher(Float64, RECORDED_TIME, RECORDED_TIME_QOS)

        self.recording_subscriptions: list[Any] = []
        for index, topic in enumerate(self.recorded):
            self.recording_subscriptions.append(self.create_subscription(
                topic.msg_class, topic.name,
                lambda data, info, index=index: self._on_message(index, data, info),
                self._subscription_qos(topic), raw=True))
        # The controller's mode and initial setpoint go into the bag's metadata, so that
        # evaluate needs no --setpoint (parameter changes during the run are not recorded).
        self._controller = AsyncParameterClient(self, params.NODE_CONTROLLER)
        self._controller_asked = False
        self._sine: dict[str, float] = {}
        self.writer.start()
        if not self.writer.opened.wait(10.0) or self.writer.error is not None:
            raise ValueError(f'cannot open bag {self.bag_path}: {self.writer.error!r}')
        # Wall time: with use_sim_time the ROS clock stands still until /clock arrives.
        self.create_timer(value('progress_period'), self._on_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        reference = (self.recorded[self._reference].name if self._reference is not None
                     else 'publication time')
        self.get_logger().info(
            f'recording {len(self.recorded)} topics into {self.bag_path} ({storage}; stamps: '
            f'{self.stamp_rule}, reference {reference}): '
            + ', '.join(t.name for t in self.recorded))

    def _declare_parameters(self) -> None:
        self.parameters = ParameterBinding(self, params.NODE_RECORDER)  # the one table
        self.batch_delay = self._value('batch_delay')

    def _value(self, name: str) -> Any:
        return self.parameters.values[name]

    def _topics(self, entries: list[str]) -> list[RecordedTopic]:
        """Resolve the topic entries and give each its stamp rule."""
        recorded: list[RecordedTopic] = []
        for entry in entries:
            name, msgtype, system = topic_spec(entry)
            resolved = self.resolve_topic_name(name)
            if all(t.name != resolved for t in recorded):
                recorded.append(RecordedTopic(resolved, msgtype, message_class(msgtype),
                                              bool(system and system.latched), system))
        force = next((i for i, t in enumerate(recorded) if t.system is topics.FORCE), None)
        clock = next((i for i, t in enumerate(recorded) if t.system is topics.CLOCK), None)
        self._reference = force if force is not None else clock
        for index, topic in enumerate(recorded):
            if index == clock or (topic.system is not None and topic.system.stamped):
                topic.rule = OWN
        return recorded

    def _subscription_qos(self, topic: RecordedTopic) -> QoSProfile:
        base = (topic_qos(topic.system) if topic.system is not None
                else QoSProfile(depth=self.depth, reliability=ReliabilityPolicy.RELIABLE))
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(self.depth, base.depth),
                          reliability=base.reliability, durability=base.durability)

    # -- taking messages ---------------------------------------------------------------------

    def _take(self, index: int, data: bytes, info: dict) -> None:
        source = info['source_timestamp']
        if not self._received[index]:
            self._first_message(index)
        self._received[index] += 1
        sequence = info.get('publication_sequence_number') or 0
        last = self._last_sequence[index]
        if last and sequence > last + 1:
            self.lost[index] += sequence - last - 1
        self._last_sequence[index] = sequence
        stamp = None
        if self.recorded[index].rule == OWN:
            stamp = stamp_of(data)
            if index == self._reference:
                self.references.add(source, stamp)
        if self.stamp_rule == 'receipt':
            stamp = self.get_clock().now().nanoseconds
        if not self.recorded[index].latched:
            self._newest[index] = source
        self._inbox.append((source, index, data, stamp))

    def _first_message(self, index: int) -> None:
        topic = self.recorded[index]
        try:
            offered = [bag_qos(info.qos_profile)
                       for info in self.get_publishers_info_by_topic(topic.name)]
        except Exception:  # graph not ready: rosbag2 then stores no profile either
            offered = []
        self.writer.offered[index] = offered

    def drain(self, limit: int = DRAIN_LIMIT, indices: Sequence[int] | None = None) -> int:
        """
        Take every queued message of the subscriptions (at most ``limit``); return the count.

        ``indices`` limits it to those subscriptions (the ones a wait set found ready).
        """
        subscriptions = self.recording_subscriptions
        taken = 0
        # No `with handle`: the subscriptions live until close(), after the spin has ended.
        for index in range(len(subscriptions)) if indices is None else indices:
            subscription = subscriptions[index]
            take, msg_type = subscription.handle.take_message, subscription.msg_type
            while taken < limit:
                result = take(msg_type, True)
                if result is None:
                    break
                self._take(index, result[0], result[1])
                taken += 1
        return taken

    def _on_message(self, index: int, data: bytes, info: dict) -> None:
        self._take(index, data, info)
        self.pump()

    def pump(self, indices: Sequence[int] | None = None) -> int:
        """Take queued messages, publish progress when due; return how many were taken."""
        taken = self.drain(indices=indices)
        if taken:
            self._update_progress()
        return taken

    # -- progress --------------------------------------------------------------------------

    def _progress(self) -> tuple[float, int | None] | None:
        """Return (recorded time in s, index of its reference) or None before any data."""
        newest = self._newest
        if self._reference is None:
            oldest = min((newest[i] for i in self._steps), default=math.inf)
            return None if oldest == math.inf else (oldest * 1e-9, None)
        refs = self.references
        if not len(refs):
            return None
        position = _FAR
        for index in self._steps:
            source = newest[index]
            if source == math.inf:
                continue
            step = (min(refs.after(source), len(refs) - 1)
                    if self.recorded[index].rule == NEXT else refs.before(source))
            position = min(position, step)
        if position < 0 or position == _FAR:
            return None
        return refs.stamp[position] * 1e-9, position

    def recorded_time(self) -> float | None:
        """Return the current ``recorder/recorded_time`` value (s), None before any message."""
        progress = self._progress()
        return None if progress is None else progress[0]

    def _update_progress(self) -> None:
        progress = self._progress()
        if progress is not None and progress[1] is not None \
                and progress[1] >= self._published_index + self.progress_every:
            self._publish_progress(*progress)

    def _publish_progress(self, value: float, position: int | None = None) -> None:
        if self._published_value is not None and value < self._published_value:
            value = self._published_value  # monotone, even when a late topic joins
        if position is not None:
            self._published_index = position
        self._published_value = value
        self._progress_msg.data = value
        self._progress_pub.publish(self._progress_msg)

    def unmatched(self) -> list[str]:
        """Return 'topic matched/graph' for topics with publishers not yet matched."""
        out = []
        for topic, subscription in zip(self.recorded, self.recording_subscriptions):
            matched, graph = subscription.get_publisher_count(), self.count_publishers(topic.name)
            if matched < graph:
                out.append(f'{topic.name} {matched}/{graph}')
        return out

    def _ask_controller(self) -> None:
        if self._controller_asked or not self._controller.services_are_ready():
            return
        self._controller_asked = True
        future = self._controller.get_parameters(['mode', 'force_setpoint', *PROFILE[2:]])
        future.add_done_callback(self._on_controller_parameters)

    def _on_controller_parameters(self, future: Any) -> None:
        try:
            mode, setpoint, *sine = future.result().values
        except Exception as error:  # an older controller, or gone: nothing to note
            self.get_logger().debug(f'controller parameters not read: {error!r}')
            return
        writer = self.writer.writer
        if mode.type == ParameterType.PARAMETER_STRING and 'controller' not in \
                writer.custom_data:
            writer.set_custom_data('controller', mode.string_value)
        if setpoint.type == ParameterType.PARAMETER_DOUBLE:
            writer.set_custom_data('force_setpoint', repr(setpoint.double_value))
        # The breakpoint arrays apart: an unset (empty) array makes the whole request fail.
        self._sine = {name: value.double_value for name, value in zip(PROFILE[2:], sine)}
        self._controller.get_parameters(list(PROFILE[:2])).add_done_callback(self._on_profile)

    def _on_profile(self, future: Any) -> None:
        try:
            arrays = future.result().values
        except Exception as error:  # gone: nothing to note
            self.get_logger().debug(f'controller profile not read: {error!r}')
            return
        shape = dict(self._sine, **{name: list(value.double_array_value)
                                    for name, value in zip(PROFILE[:2], arrays)})
        if shape.get('profile.times') or shape.get('profile.sine_amplitude'):
            # The setpoint profile the controller plays (read_trace evaluates it by stamp).
            self.writer.writer.set_custom_data('profile', json.dumps(shape))

    def _on_timer(self) -> None:
        if self.writer.error is not None:
            raise RuntimeError(f'bag writer failed: {self.writer.error!r}')
        self._ask_controller()
        self.pump()
        progress = self._progress()
        if progress is None:
            if len(self.references):
                return
            unmatched = self.unmatched()
            if unmatched:
                if not self._warned and time.monotonic() - self._started > 5.0:
                    self._warned = True
                    self.get_logger().warning(
                        'not ready after 5 s: publishers not matched (matched/in graph; '
                        'incompatible QoS?): ' + ', '.join(unmatched))
                return
            if not self._ready:
                self._ready = True
                self.get_logger().info('subscriptions matched: ready (recorded_time = 0)')
            progress = (0.0, None)
        self._publish_progress(*progress)

    # -- closing ---------------------------------------------------------------------------

    def close(self) -> None:
        """Take what is still queued, write everything, close the bag; log a summary."""
        if self._closed:
            return
        self._closed = True
        try:
            while self.drain():
                pass
        except Exception as error:  # a subscription already gone: nothing more to take
            self.get_logger().debug(f'final drain stopped: {error!r}')
        writer = self.writer
        lost = sum(self.lost)
        writer.writer.set_custom_data('recorder.sequence_gaps', str(lost))
        writer.stop()
        writer.join()
        if writer.error is not None:
            raise RuntimeError(f'bag writer failed: {writer.error!r}')
        counts = ', '.join(f'{t.name} {n}' for t, n in zip(self.recorded, writer.counts) if n)
        logger = rclpy.logging.get_logger(f'{NODE_NAME}.close')  # the context may be gone
        total = sum(writer.counts)
        cpu = time.process_time() - self._cpu_start
        message = (f'closed {self.bag_path}: {total} messages ({counts or "none"}); CPU '
                   f'{cpu:.2f} s' + (f' ({cpu / total * 1e6:.0f} us/message)' if total else '')
                   + (f'; {lost} messages missing (publication sequence gaps: lower the '
                      "plant's recorder_window)" if lost else ''))
        (logger.warning if lost else logger.info)(message)


class RecorderExecutor(SingleThreadedExecutor):
    """
    A ``SingleThreadedExecutor`` that spends its time on the recorder's subscriptions.

    rclpy's executor rebuilds its wait set from every entity of the node (subscriptions, their
    QoS event handlers, parameter services, timers) on each wake-up: about 0.25 ms of CPU
    here, more than recording a whole step. This one runs a full ``spin_once`` (timers,
    services, callbacks) only every ``full_period`` seconds; in between it takes what the
    recorder's subscriptions hold and, when they are empty, waits on a wait set of just those
    subscriptions (at most until the next full spin, so a shutdown is seen within
    ``full_period``). ``rclpy.spin(node, executor=RecorderExecutor(node))`` runs it.

    Parameters
    ----------
    recorder : BagRecorder
        The node whose subscriptions the fast path serves.
    full_period : float
        Wall time (s) between two full ``spin_once`` calls.

    """

    def __init__(self, recorder: BagRecorder, full_period: float = 0.02) -> None:
        super().__init__(context=recorder.context)
        self._recorder = recorder
        self._full_period = full_period
        self._next_full = 0.0
        self._subscriptions = list(recorder.recording_subscriptions)
        self._pointers = {s.handle.pointer: i for i, s in enumerate(self._subscriptions)}
        self._wait_set = _rclpy.WaitSet(len(self._subscriptions), 0, 0, 0, 0, 0,
                                        recorder.context.handle)

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Run one full spin when it is due; otherwise wait for messages and take them."""
        now = time.monotonic()
        recorder = self._recorder
        if now >= self._next_full:
            self._next_full = now + self._full_period
            super().spin_once(timeout_sec=0.0)
            recorder.pump()  # whatever the full spin left
            return
        wait = self._next_full - now
        if timeout_sec is not None and timeout_sec >= 0.0:
            wait = min(wait, timeout_sec)
        wait_set = self._wait_set
        wait_set.clear_entities()
        for subscription in self._subscriptions:  # alive until close(): no `with handle`
            wait_set.add_subscription(subscription.handle)
        wait_set.wait(int(wait * 1e9))
        ready = wait_set.get_ready_entities('subscription')
        if not ready:
            return
        if recorder.batch_delay > 0.0 and time.monotonic() < self._next_full:
            time.sleep(recorder.batch_delay)  # the rest of the step: one wake-up for all
            recorder.pump()
        else:
            pointers = self._pointers
            recorder.pump(sorted(pointers[p] for p in ready if p in pointers))


def _no_keyboard_interrupt(signum: int, frame: Any) -> None:
    """Python-level SIGINT handler: nothing (rclpy's handler, which runs first, stops the spin)."""


def main(args: list[str] | None = None) -> int:
    """Run ``bag_recorder`` until SIGINT/SIGTERM; close the bag; return the exit code."""
    # rclpy's signal handler shuts the context down (the spin ends) and then calls the Python
    # handler; with this one SIGINT raises no KeyboardInterrupt that could land between taking
    # a message and queueing it for the bag. A second SIGINT while closing is ignored too.
    signal.signal(signal.SIGINT, _no_keyboard_interrupt)
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = BagRecorder()
        rclpy.spin(node, executor=RecorderExecutor(node))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as error:
        print(f'[FATAL] [{NODE_NAME}]: {error}', file=sys.stderr)
        code = 2
    except RuntimeError as error:
        # The spin racing the shutdown ("failed to initialize wait set: the given context is
        # not valid") is a normal stop; a writer failure is checked again by close() below.
        if rclpy.ok():
            print(f'[FATAL] [{NODE_NAME}]: {error}', file=sys.stderr)
            code = 1
    finally:
        if node is not None:
            try:
                node.close()
            except RuntimeError as error:
                print(f'[FATAL] [{NODE_NAME}]: {error}', file=sys.stderr)
                code = 1
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    raise SystemExit(main())
