"""
The recorder's parts (``piezo_force_control.recording``) without the node.

Expected values come from brute-force oracles of the stamp rules, from the topic table, and
from reading the written bags back with rosbags and the independent ``mcap`` reader. The
``test_flush_*`` and ``test_rclpy_*`` tests pin the private rosbags and rclpy APIs that
``recording.storage`` and ``recording.executor`` use: each fails if such an API changes.
"""

import math
import random
import sqlite3
import time

from piezo_force_control.evaluation import bag as bagio
from piezo_force_control.messages import cdr, topics
from piezo_force_control.recording import qos, stamping
from piezo_force_control.recording.selection import RecordedTopic, select, topic_spec
from piezo_force_control.recording.storage import BagStorage
from piezo_force_control.recording.writer import BagWriterThread
import pytest

FLOAT64 = 'std_msgs/msg/Float64'


def _stamp_before_oracle(sources, stamps, source):
    """Return the BEFORE stamp by its definition: newest at or before, else first, else own."""
    if not sources:
        return source
    before = [k for k, s in enumerate(sources) if s <= source]
    return stamps[before[-1] if before else 0]


# -- stamping ------------------------------------------------------------------------------

def test_rules_follow_the_topic_table():
    for topic in topics.documented():
        expected = stamping.OWN if topic.stamped or topic is topics.CLOCK else stamping.BEFORE
        assert stamping.rule(topic) == expected, topic.name
    assert stamping.rule(None) == stamping.BEFORE
    assert stamping.rule(topics.VOLTAGE_COMMAND) == stamping.BEFORE


def test_reference_is_force_then_clock_then_none():
    assert stamping.reference([topics.CLOCK, None, topics.FORCE]) == 2
    assert stamping.reference([topics.COMMAND, topics.CLOCK]) == 1
    assert stamping.reference([topics.COMMAND, None]) is None


def test_stamp_before_matches_its_oracle():
    rng = random.Random(12)
    refs = stamping.References()
    sources, stamps = [], []
    for step in range(200):
        for _ in range(20):
            source = rng.randrange(-50, 10 * step + 60)
            assert refs.stamp_before(source) == _stamp_before_oracle(sources, stamps, source)
        source = 10 * step + rng.randrange(0, 3)  # non-decreasing, repeats (re-sent steps)
        sources.append(source)
        stamps.append(1000 * step)
        refs.add(source, 1000 * step)
    assert len(refs) == 200


def _progress(rules, latched, reference):
    refs = stamping.References()
    return stamping.Progress(rules, latched, reference, refs, every=3), refs


def test_progress_tracks_every_unlatched_topic_but_the_skipped():
    own, before = stamping.OWN, stamping.BEFORE
    progress, _ = _progress([own, own, before, before], [False, False, False, True], 1)
    assert progress.tracked == [0, 1, 2]
    refs = stamping.References()
    skipping = stamping.Progress([own, own, before], [False] * 3, 1, refs, 3, skip=[0])
    assert skipping.tracked == [1, 2]


def test_a_stamped_topic_counts_for_its_own_step_whenever_it_was_published():
    # Topic 1 (the observer's terms of step k) is published after the reference of step
    # k+1: by publication time it would count for k+1, by its stamp it counts for k.
    own = stamping.OWN
    progress, refs = _progress([own, own], [False, False], 0)
    for step in range(5):
        refs.add(100 * step, 1000 * step)
    progress.newest[0] = 400                   # the reference of step 4 is in
    progress.newest[1] = 450                   # published after it...
    progress.newest_stamp[1] = 3000            # ...but it is the terms of step 3
    assert progress.current() == (3000 * 1e-9, 3)
    progress.newest_stamp[1] = 4000
    assert progress.current() == (4000 * 1e-9, 4)


def test_progress_is_the_oldest_step_of_the_tracked_topics():
    rng = random.Random(3)
    own, before = stamping.OWN, stamping.BEFORE
    progress, refs = _progress([own, before, before], [False, False, False], 0)
    assert progress.current() is None
    sources = []
    for step in range(100):
        source = 100 * step
        refs.add(source, 5000 * step)
        sources.append(source)
        progress.newest[0] = source
        for index in (1, 2):
            if rng.random() < 0.7:
                progress.newest[index] = source + rng.randrange(1, 99)
        seen = [progress.newest[i] for i in (1, 2) if progress.newest[i] != float('inf')]
        position = min([step] + [max(k for k, s in enumerate(sources) if s <= newest)
                                 for newest in seen])
        assert progress.current() == (5000 * position * 1e-9, position)


def test_progress_without_reference_is_the_oldest_publication_time():
    progress, _ = _progress([stamping.BEFORE] * 2, [False, False], None)
    assert progress.current() is None
    progress.newest[0] = 3_000_000_000
    assert progress.current() == (3.0, None)
    progress.newest[1] = 2_000_000_000
    assert progress.current() == (2.0, None)


def test_progress_is_due_every_steps_and_published_monotone():
    progress, refs = _progress([stamping.OWN], [False], 0)
    due = []
    for step in range(10):
        refs.add(step, step)
        progress.newest[0] = step
        if progress.due() is not None:
            due.append(step)
            progress.publish(*progress.due())
    assert due == [2, 5, 8]  # first at index -1 + every, then every `every` steps
    assert progress.publish(1e-9) == 8e-9  # lower values (a late topic) do not go back


# -- selection -----------------------------------------------------------------------------

def test_select_resolves_deduplicates_and_gives_rules():
    def resolve(name):
        return name if name.startswith('/') else '/rig/' + name

    recorded, reference = select(['clock', 'force', 'force', 'command',
                                  'voltage_command:std_msgs/msg/Float64', '/command'],
                                 resolve, str)
    assert [t.name for t in recorded] == ['/clock', '/rig/force', '/rig/command',
                                          '/rig/voltage_command', '/command']
    assert [t.rule for t in recorded] == [stamping.OWN] * 3 + [stamping.BEFORE, stamping.OWN]
    assert reference == 1 and recorded[3].system is None and recorded[3].msg_class == FLOAT64
    assert topic_spec('force_setpoint')[2] is topics.FORCE_SETPOINT


# -- qos -----------------------------------------------------------------------------------

def test_qos_time_converts_ns_and_infinity():
    assert qos.qos_time(1_500_000_000) == qos.QosTime(1, 500_000_000)
    assert qos.qos_time(-1) == qos.INFINITE == qos.qos_time(2 ** 63 - 1)


def test_for_topic_is_what_the_nodes_offer():
    from piezo_force_control.nodes.qos import qos as node_qos
    for topic in topics.documented():
        ours, theirs = qos.for_topic(topic), qos.from_profile(node_qos(topic))
        # Not liveliness and durations: the nodes ask for the system default, which the
        # publishers then offer as automatic and infinite (rosbag2 stores what is offered).
        for field in ('history', 'depth', 'reliability', 'durability',
                      'avoid_ros_namespace_conventions'):
            assert getattr(ours, field) == getattr(theirs, field), (topic.name, field)


# -- storage: the private rosbags API of flush() ---------------------------------------------

def _write(bag, count, start=0):
    connection = bag.add_connection('/x', FLOAT64, [qos.for_topic(topics.VOLTAGE_COMMAND)])
    for k in range(start, start + count):
        bag.write(connection, k * 1000, cdr.float64(float(k)))


def test_flush_mcap_makes_messages_readable_before_close(tmp_path):
    from mcap.records import Message
    from mcap.stream_reader import StreamReader
    bag = BagStorage(tmp_path / 'bag', 'mcap')
    bag.open()
    _write(bag, 3)
    bag.flush()
    (path,) = (tmp_path / 'bag').glob('*.mcap')
    with open(path, 'rb') as stream:  # no summary yet: the stream reader stops at the end
        records = []
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                records.append(record)
        except Exception:  # the unfinished file ends mid-record or without footer
            pass
    assert [r.data for r in records if isinstance(r, Message)] == \
        [cdr.float64(float(k)) for k in range(3)]
    bag.flush()  # an empty chunk is not closed again
    bag.close()


def _wrench_bag(path, compression, steps=4000, level=3):
    """Write ``steps`` force samples of a slow oscillation (a run's worth), flushed twice."""
    bag = BagStorage(path, 'mcap', compression, level)
    bag.open()
    connection = bag.add_connection('/force', topics.FORCE.type, [qos.for_topic(topics.FORCE)])
    sent = []
    for k in range(steps):
        data = cdr.wrench(k * 100_000, b'piezo_tip', 2, 0.05 + 1e-3 * math.sin(k * 1e-3))
        bag.write(connection, k * 100_000, data)
        sent.append(data)
        if k == steps // 2:
            bag.flush()
    bag.close()
    (mcap_file,) = path.glob('*.mcap')
    return sent, mcap_file


@pytest.mark.parametrize('compression', ['zstd', 'none'])
def test_compressed_chunks_hold_every_message_for_every_reader(tmp_path, compression):
    """The mcap package's reader (not rosbags, not ours) and rosbags read every message."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    sent, mcap_file = _wrench_bag(tmp_path / 'bag', compression)
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream)
        chunks = {index.compression for index in reader.get_summary().chunk_indexes}
        assert chunks == {'' if compression == 'none' else 'zstd'}
        assert [message.data for _, _, message in reader.iter_messages()] == sent
    with AnyReader([tmp_path / 'bag']) as reader:
        assert [raw for _, _, raw in reader.messages()] == sent


def test_zstd_chunks_make_a_smaller_bag(tmp_path):
    _, compressed = _wrench_bag(tmp_path / 'zstd', 'zstd')
    _, plain = _wrench_bag(tmp_path / 'none', 'none')
    assert compressed.stat().st_size < 0.5 * plain.stat().st_size


def test_a_higher_zstd_level_makes_a_smaller_bag_that_every_reader_reads(tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    sent, fast = _wrench_bag(tmp_path / 'fast', 'zstd', level=1)
    _, small = _wrench_bag(tmp_path / 'small', 'zstd', level=19)
    assert small.stat().st_size < fast.stat().st_size
    with open(small, 'rb') as stream:
        assert [m.data for _, _, m in make_reader(stream).iter_messages()] == sent
    with AnyReader([tmp_path / 'small']) as reader:
        assert [raw for _, _, raw in reader.messages()] == sent
    with pytest.raises(ValueError, match='compression_level'):
        BagStorage(tmp_path / 'other', 'mcap', 'zstd', 20)


def test_a_sqlite3_bag_is_not_compressed_and_a_bad_compression_is_refused(tmp_path):
    assert BagStorage(tmp_path / 'bag', 'sqlite3', 'zstd').compression == 'none'
    with pytest.raises(ValueError, match='compression'):
        BagStorage(tmp_path / 'other', 'mcap', 'lz5')


def test_flush_sqlite3_commits(tmp_path):
    bag = BagStorage(tmp_path / 'bag', 'sqlite3')
    bag.open()
    _write(bag, 4)
    bag.flush()
    (path,) = (tmp_path / 'bag').glob('*.db3')
    other = sqlite3.connect(path)
    try:
        assert other.execute('SELECT COUNT(*) FROM messages').fetchone()[0] == 4
    finally:
        other.close()
    bag.close()


def test_storage_rejects_unknown_plugins(tmp_path):
    with pytest.raises(ValueError, match='storage'):
        BagStorage(tmp_path / 'bag', 'hdf5')


# -- writer thread -------------------------------------------------------------------------

@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_writer_stamps_orders_and_closes(tmp_path, storage):
    from rosbags.highlevel import AnyReader
    rng = random.Random(5)
    recorded = [RecordedTopic('/force', topics.FORCE.type, None, False, topics.FORCE,
                              stamping.OWN),
                RecordedTopic('/v', FLOAT64, None, False, None, stamping.BEFORE)]
    bag = BagStorage(tmp_path / 'bag', storage)
    bag.set_custom_data('scenario', 'x')
    refs = stamping.References()
    writer = BagWriterThread(bag, recorded, refs, flush_period=0.0)
    sources, stamps, expected = [], [], []
    for step in range(50):  # a voltage before the first force, then one after each force
        if step == 0:
            writer.inbox.append((5, 1, cdr.float64(-1.0), None))
            expected.append(('/v', 5, -1.0))
        source = 100 * step + 10
        data = cdr.wrench(7000 * step, b'f', 2, float(step))
        refs.add(source, cdr.stamp(data))
        sources.append(source)
        stamps.append(7000 * step)
        writer.inbox.append((source, 0, data, cdr.stamp(data)))
        expected.append(('/force', source, float(step)))
        later = source + rng.randrange(0, 100)
        writer.inbox.append((later, 1, cdr.float64(float(step)), None))
        expected.append(('/v', later, float(step)))
    writer.start()
    assert writer.opened.wait(10.0) and writer.error is None
    writer.stop()
    writer.join(30.0)
    assert writer.error is None and writer.counts == [50, 51]
    oracle = sorted((stamps[sources.index(s)] if name == '/force'
                     else _stamp_before_oracle(sources, stamps, s), s, name, value)
                    for name, s, value in expected)
    with AnyReader([tmp_path / 'bag']) as reader:
        got = [(stamp, con.topic) for con, stamp, _ in reader.messages()]
    assert got == [(stamp, name) for stamp, _, name, _ in oracle]
    assert bagio.custom_data(tmp_path / 'bag')['scenario'] == 'x'


# -- executor: the private rclpy API -------------------------------------------------------

@pytest.mark.ros
def test_rclpy_wait_set_and_take_message():
    import rclpy
    from rclpy.context import Context
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64
    from piezo_force_control.recording.executor import (RecorderExecutor, SubscriptionWaitSet,
                                                        taker)
    context = Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('test_recording_take', context=context)
        profile = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        subscriptions = [node.create_subscription(Float64, f'take_{i}', lambda *_: None,
                                                  profile, raw=True) for i in range(2)]
        publisher = node.create_publisher(Float64, 'take_1', profile)
        deadline = time.monotonic() + 20.0
        while publisher.get_subscription_count() < 1:  # discovery: a positive condition
            assert time.monotonic() < deadline, 'subscription never matched'
            time.sleep(0.01)
        waits = SubscriptionWaitSet(subscriptions, context)
        assert waits.wait(0.0) == []
        publisher.publish(cdr.float64(1.5))
        publisher.publish(cdr.float64(2.5))
        ready = []
        while not ready:
            assert time.monotonic() < deadline, 'no message became ready'
            ready = waits.wait(1.0)
        assert ready == [1]
        take = taker(subscriptions[1])
        first, second = take(), None
        while second is None:  # the second sample may still be on its way
            assert time.monotonic() < deadline, 'second message never arrived'
            second = take()
        assert (first[0], second[0]) == (cdr.float64(1.5), cdr.float64(2.5))
        for key in ('source_timestamp', 'publication_sequence_number'):
            assert isinstance(first[1][key], int), key
        assert second[1]['publication_sequence_number'] == \
            first[1]['publication_sequence_number'] + 1
        assert second[1]['source_timestamp'] >= first[1]['source_timestamp']
        assert take() is None and taker(subscriptions[0])() is None

        class Recorder:
            recording_subscriptions = subscriptions
            batch_delay = 0.0
            pumped = []

            def pump(self, indices=None):
                self.pumped.append(indices)
                return 0

        recorder = Recorder()
        recorder.context = context
        executor = RecorderExecutor(recorder, full_period=60.0)
        executor.add_node(node)
        executor.spin_once(timeout_sec=0.0)  # the first one is a full spin
        publisher.publish(cdr.float64(3.5))
        while len(recorder.pumped) < 2:
            assert time.monotonic() < deadline, 'the executor never woke up'
            executor.spin_once(timeout_sec=1.0)
        assert recorder.pumped == [None, [1]]
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
