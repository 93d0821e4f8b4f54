"""
ROS 2 node ``bag_recorder``: lossless rosbag2 recording of the lockstep control loop.

Writes the system's topics (default: every topic of :mod:`piezo_force_control.messages.topics`;
with ``truth_from_measured`` not the ground truth that repeats the measured topics) into a
rosbag2 bag with ``rosbags`` (MCAP by default, sqlite3 selectable), with message definitions
and rihs01 hashes of the ROS 2 Jazzy typestore and the publishers' offered QoS, so that
``ros2 bag info`` / ``ros2 bag play`` on Jazzy and Foxglove open it. Messages are taken as
serialized CDR (``raw=True``) and written as they are; only the 8-byte stamp at the start of
``/clock`` and of the stamped topics' headers is read
(:func:`piezo_force_control.messages.cdr.stamp`).

Throughput
    :class:`~piezo_force_control.recording.executor.RecorderExecutor` (passed to
    ``rclpy.spin``; its module says why rclpy's executor is too slow for it) takes every queued
    message of the recorded subscriptions without callbacks; the ``rosbags`` writer runs in
    its own thread (:mod:`piezo_force_control.recording.writer`). Measured
    (``benchmarks/bench_recorder.py``): about 4,000 steps/s (36 k msg/s, limited by the Python
    source), 22 us of CPU per message; at 1,000 steps/s it uses 35-40 % of a core, of which
    about 20 % is Fast DDS receiving (a recorder that never takes costs that much).

Composed (``bringup --compose`` in lockstep: ``piezo_force_control.nodes.process.composed``)
    Built after the controller and the observer in their process, the recorder takes the
    topics they publish or read (``force``, ``joint_states``, ``command``,
    ``estimate_terms``) from them by a direct call
    (:mod:`piezo_force_control.nodes.process.intra_process`), and the rest from the
    middleware in the process's executor. That executor (rclpy's ``EventsExecutor``) passes
    no message info, so a message's publication time below is its arrival in the process
    (a local message's: its publication), and no sequence gaps are counted (the bag then has
    no ``recorder.sequence_gaps``); the bag's completeness is checked by stamps.

Timestamps (parameter ``stamp``)
    ``step`` (default): the sim time of the lockstep step a message belongs to, found from
    DDS publication (source) timestamps, which order the messages of all publishers on one
    host. The time references are the ``force`` header stamps (one per step; ``/clock`` may be
    decimated):

    * ``force`` and every other stamped system topic (``joint_states``, ``command``,
      ``estimate_terms``, ``sim/*``): its header stamp, which is the stamp of its step
      (``piezo_force_control.loop.protocol``); ``/clock``: its value;
    * everything else (``voltage_command``, ``force_setpoint``, topics given as
      ``name:type``): the stamp of the newest ``force`` published before it (they are
      computed from it).

    Without ``force`` among the topics, ``/clock`` is the reference (newest before); with
    neither, the publication time (system clock). Messages published before the first
    reference get its stamp. So every message of step k is stamped t_k whatever the
    recorder's lag, and the bag is ordered by step and, within a step, by publication. A
    message without a stamp of its own is written once a later reference has arrived (its
    stamp is then certain), or after 0.1 s (:mod:`piezo_force_control.recording.stamping`).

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

from collections.abc import Callable, Sequence
import functools
from pathlib import Path
import signal
import sys
import time
from typing import Any, cast

from piezo_force_control import params
from piezo_force_control.messages import topics
from piezo_force_control.messages.cdr import stamp as stamp_of
from piezo_force_control.nodes.controller_notes import ControllerNotes
from piezo_force_control.nodes.parameters import ParameterBinding
from piezo_force_control.nodes.process.intra_process import IntraProcess
from piezo_force_control.nodes.process.spin import accept_stop_signals, ignore_stop_signals
from piezo_force_control.nodes.qos import qos as topic_qos
from piezo_force_control.recording import qos as bag_qos
from piezo_force_control.recording.executor import RecorderExecutor, taker
from piezo_force_control.recording.selection import (message_class, RecordedTopic, select,
                                                     topic_spec)
from piezo_force_control.recording.stamping import OWN, Progress, References
from piezo_force_control.recording.storage import BagStorage, STORAGES
from piezo_force_control.recording.writer import BagWriterThread
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
import rclpy.logging
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from std_msgs.msg import Float64

NODE_NAME = 'bag_recorder'
RECORDED_TIME = topics.RECORDED_TIME.name
"""Progress topic (std_msgs/Float64, s): see the module docstring for its exact meaning."""

RECORDED_TIME_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""QoS of ``recorder/recorded_time`` (matches reliable volatile and transient subscribers)."""

STAMPS = ('step', 'receipt')
DRAIN_LIMIT = 5000
"""Messages one :meth:`BagRecorder.drain` takes at most before other work runs."""


class BagRecorder(Node):
    """
    Record topics into a rosbag2 bag and report progress on ``recorder/recorded_time``.

    Its ROS parameters (all read-only), with units, defaults and ranges, are declared from the
    one table, ``piezo_force_control.params.NODE_RECORDER`` (docs/parameters.md).
    """

    stops_last = True
    """In a process of several nodes it is destroyed last: it records what they send then."""

    def __init__(self, intra_process: IntraProcess | None = None, **kwargs: Any) -> None:
        # intra_process: composed with the nodes that publish or read the per-step topics,
        # it takes those from them by a direct call (nodes.process.intra_process).
        super().__init__(NODE_NAME, **kwargs)
        self._bus = intra_process
        self.parameters = ParameterBinding(self, params.NODE_RECORDER)  # the one table
        values = self.parameters.values
        self.batch_delay = values['batch_delay']
        bag_path = values['bag_path']
        if not bag_path:
            raise ValueError('bag_path is required: the output bag folder (-p bag_path:=DIR)')
        storage = values['storage']
        if storage not in STORAGES:
            raise ValueError(f'storage = {storage!r} must be one of {", ".join(STORAGES)}')
        self.stamp_rule = values['stamp']
        if self.stamp_rule not in STAMPS:
            raise ValueError(f'stamp = {self.stamp_rule!r} must be one of {", ".join(STAMPS)}')
        entries = list(values['topics'] or [])
        left_out = []
        if values['truth_from_measured']:  # exact sensors: that truth repeats force, joint_states
            repeated = {self.resolve_topic_name(name) for name in topics.repeated_truth()}
            left_out = [entry for entry in entries
                        if self.resolve_topic_name(topic_spec(entry)[0]) in repeated]
            entries = [entry for entry in entries if entry not in left_out]
        if not entries:
            raise ValueError('topics = [] : give at least one topic to record'
                             + (f' (truth_from_measured left out {", ".join(left_out)})'
                                if left_out else ''))
        self.depth = values['qos_depth']
        self.bag_path = Path(bag_path)
        if self.bag_path.exists():
            raise ValueError(f'bag_path = {bag_path!r} exists already; choose a new folder')
        self.recorded, self._reference = select(entries, self.resolve_topic_name, message_class)
        self.bag = BagStorage(self.bag_path, storage, values['compression'],
                              values['compression_level'])
        for topic in self.recorded:
            if not self.bag.knows(topic.type):
                raise ValueError(f'topic {topic.name}: type {topic.type} is not in the ROS 2 '
                                 'Jazzy typestore of rosbags')
        for key in ('scenario', 'controller'):
            if values[key]:
                self.bag.set_custom_data(key, values[key])
        self.bag.set_custom_data('recorder.stamp', self.stamp_rule)
        if values['truth_from_measured']:
            self.bag.set_custom_data('ground_truth', 'measured')
        # The clock of the stamps: evaluate counts a system-clock run from its first sample.
        sim_time = self.get_parameter('use_sim_time').value
        self.bag.set_custom_data('clock', 'sim' if sim_time else 'system')

        self.references = References()
        self.writer = BagWriterThread(self.bag, self.recorded, self.references,
                                      values['flush_period'])
        self._inbox = self.writer.inbox
        self._own = [t.rule == OWN for t in self.recorded]
        clock = [i for i, t in enumerate(self.recorded)
                 if t.system is topics.CLOCK and i != self._reference]  # decimated
        self.progress = Progress([t.rule for t in self.recorded],
                                 [t.latched for t in self.recorded], self._reference,
                                 self.references, values['progress_every'], skip=clock)
        self._newest = self.progress.newest
        self._newest_stamp = self.progress.newest_stamp
        self._received = [0] * len(self.recorded)
        self._last_sequence = [0] * len(self.recorded)
        self.lost = [0] * len(self.recorded)
        self._ready = False
        self._warned = False
        self._closed = False
        self._started = time.monotonic()
        self._cpu_start = time.process_time()
        self._progress_msg = Float64()
        self._progress_pub = self.create_publisher(Float64, RECORDED_TIME, RECORDED_TIME_QOS)

        self.recording_subscriptions: list[Subscription] = []
        """The middleware subscriptions of the recorded topics the bus does not carry."""
        self._takers: list[tuple[int, Callable[[], tuple[bytes, dict] | None]]] = []
        bus = self._bus
        for index, topic in enumerate(self.recorded):
            if bus is not None and (bus.carries(topic.name) or bus.is_local(topic.name)):
                # The nodes built before this one publish or read it: from them, at once.
                bus.subscribe(self, topic.msg_class, topic.name,
                              functools.partial(self._on_in_process, index),
                              self._subscription_qos(topic), info=True)
                continue
            # rclpy passes (message, info) to a callback of two parameters; its annotation
            # names the one-parameter form only. Composed, the process's EventsExecutor
            # cannot pass the info: the arrival time stands for the publication time.
            callback = (functools.partial(self._on_arrival, index) if bus is not None else
                        lambda data, info, index=index: self._on_message(index, data, info))
            subscription = self.create_subscription(
                topic.msg_class, topic.name, cast(Callable[[Any], None], callback),
                self._subscription_qos(topic), raw=True)
            self.recording_subscriptions.append(subscription)
            self._takers.append((index, taker(subscription)))
        self.controller_notes = ControllerNotes(self, self.bag)  # what ran, into the metadata
        self.writer.start()
        if not self.writer.opened.wait(10.0) or self.writer.error is not None:
            raise ValueError(f'cannot open bag {self.bag_path}: {self.writer.error!r}')
        # Wall time: with use_sim_time the ROS clock stands still until /clock arrives.
        self.create_timer(values['progress_period'], self._on_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        reference = (self.recorded[self._reference].name if self._reference is not None
                     else 'publication time')
        self.get_logger().info(
            f'recording {len(self.recorded)} topics into {self.bag_path} ({storage}; stamps: '
            f'{self.stamp_rule}, reference {reference}): '
            + ', '.join(t.name for t in self.recorded)
            + (f'; left out (truth_from_measured: exact sensors): {", ".join(left_out)}'
               if left_out else ''))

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
        if self._own[index]:
            stamp = stamp_of(data)
            if index == self._reference:
                self.references.add(source, stamp)
            else:
                self._newest_stamp[index] = stamp
        if self.stamp_rule == 'receipt':
            stamp = self.get_clock().now().nanoseconds
        self._newest[index] = source
        self._inbox.append((source, index, data, stamp))

    def _first_message(self, index: int) -> None:
        try:
            offered = [bag_qos.from_profile(info.qos_profile)
                       for info in self.get_publishers_info_by_topic(self.recorded[index].name)]
        except Exception:  # graph not ready: rosbag2 then stores no profile either
            offered = []
        self.writer.offered[index] = offered

    def drain(self, limit: int = DRAIN_LIMIT, indices: Sequence[int] | None = None) -> int:
        """
        Take every queued message of the subscriptions (at most ``limit``); return the count.

        ``indices`` limits it to those of :attr:`recording_subscriptions` (the ones a wait set
        found ready).
        """
        takers, take_one = self._takers, self._take
        taken = 0
        for position in range(len(takers)) if indices is None else indices:
            index, take = takers[position]
            while taken < limit:
                result = take()
                if result is None:
                    break
                take_one(index, result[0], result[1])
                taken += 1
        return taken

    def _on_message(self, index: int, data: bytes, info: dict) -> None:
        self._take(index, data, info)
        self.pump()

    def _on_arrival(self, index: int, data: bytes) -> None:
        self._on_in_process(index, data, {'source_timestamp': time.time_ns(),
                                          'publication_sequence_number': 0})

    def _on_in_process(self, index: int, data: bytes, info: dict) -> None:
        self._take(index, data, info)
        due = self.progress.due()
        if due is not None:
            self._publish_progress(*due)

    def pump(self, indices: Sequence[int] | None = None) -> int:
        """Take queued messages, publish progress when due; return how many were taken."""
        taken = self.drain(indices=indices)
        if taken:
            due = self.progress.due()
            if due is not None:
                self._publish_progress(*due)
        return taken

    # -- progress --------------------------------------------------------------------------

    def recorded_time(self) -> float | None:
        """Return the current ``recorder/recorded_time`` value (s), None before any message."""
        progress = self.progress.current()
        return None if progress is None else progress[0]

    def _publish_progress(self, value: float, position: int | None = None) -> None:
        self._progress_msg.data = self.progress.publish(value, position)
        self._progress_pub.publish(self._progress_msg)

    def unmatched(self) -> list[str]:
        """Return 'topic matched/graph' for topics with publishers not yet matched."""
        out = []
        bus = self._bus
        subscriptions = dict(zip((index for index, _ in self._takers),
                                 self.recording_subscriptions))
        for index, topic in enumerate(self.recorded):
            subscription = subscriptions.get(index)
            if subscription is None and bus is not None:  # a local publisher needs no match
                subscription = bus.subscription(topic.name)
            if subscription is None:
                continue
            matched, graph = subscription.get_publisher_count(), self.count_publishers(topic.name)
            if matched < graph:
                out.append(f'{topic.name} {matched}/{graph}')
        return out

    def _on_timer(self) -> None:
        if self.writer.error is not None:
            raise RuntimeError(f'bag writer failed: {self.writer.error!r}')
        self.controller_notes.ask()
        self.pump()
        progress = self.progress.current()
        if progress is None:
            if len(self.references):
                return
            unmatched = self.unmatched()
            if (self.parameters.values['wait_for_controller'] and not self.controller_notes.noted
                    and time.monotonic() - self._started < 10.0):
                # Ready once the controller's setpoint is in the metadata, so that a short
                # run cannot end before (the plant waits for this readiness).
                return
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
        if self._bus is None:  # composed, no sequence numbers are seen
            self.bag.set_custom_data('recorder.sequence_gaps', str(lost))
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

    def destroy_node(self) -> None:
        """Close the bag (:meth:`close`), then destroy the node."""
        try:
            self.close()
        finally:
            super().destroy_node()


def _no_keyboard_interrupt(signum: int, frame: Any) -> None:
    """Python-level SIGINT handler: nothing (rclpy's handler, which runs first, stops the spin)."""


def main(args: list[str] | None = None) -> int:
    """Run ``bag_recorder`` until SIGINT/SIGTERM; close the bag; return the exit code."""
    # rclpy's signal handler shuts the context down (the spin ends) and then calls the Python
    # handler; with this one SIGINT raises no KeyboardInterrupt that could land between taking
    # a message and queueing it for the bag. Once the spin ends, further ones are ignored.
    signal.signal(signal.SIGINT, _no_keyboard_interrupt)
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = BagRecorder()
        # The executor before the signals: one that came while it was built shut the context
        # down under its constructor (a half-built executor, a traceback from its __del__).
        executor = RecorderExecutor(node)
        accept_stop_signals()  # rclpy's handler is in place: a SIGINT now closes the bag
        rclpy.spin(node, executor=executor)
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
        ignore_stop_signals()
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
