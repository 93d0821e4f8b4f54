"""
``bag_recorder`` as a real process on real DDS (loopback), fed by a lockstep-like source.

The source (``benchmarks/bench_recorder.py``: :class:`LockstepSource`) runs in this process and
publishes the system's per-step topics like the lockstep loop, waiting for
``recorder/recorded_time`` as ``plant_sim`` does with ``wait_for_recorder``. The bag is read
back with rosbags and with the independent ``mcap`` / ``mcap_ros2`` readers.
"""

import collections
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

# The session's conftest sets these; stand-alone runs get their own domain.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 101))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

from benchmarks.bench_recorder import LockstepSource, PERIOD_NS, SOURCE_TOPICS, value_of  # noqa
from piezo_force_control.evaluation import bag as bagio  # noqa: E402
from piezo_force_control.messages import topics  # noqa: E402
import pytest  # noqa: E402

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parent.parent
NAMES = [t.name if t.name.startswith('/') else '/' + t.name for t in SOURCE_TOPICS]


def start_recorder(bag: Path, *assignments: str, namespace: str = '') -> subprocess.Popen:
    """Start bag_recorder as its own process, as bringup and ros2 run do."""
    command = [sys.executable, '-m', 'piezo_force_control.nodes.recorder_node', '--ros-args',
               '-p', f'bag_path:={bag}']
    for assignment in assignments:
        command += ['-p', assignment]
    if namespace:
        command += ['-r', f'__ns:=/{namespace}']
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    return subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def stop(process: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 20.0) -> str:
    """Send ``sig``, wait for the exit; return the output."""
    process.send_signal(sig)
    try:
        out, _ = process.communicate(timeout=timeout)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    return out.decode(errors='replace')


def record(bag: Path, steps: int, *assignments: str, decimation: int = 10,
           namespace: str = '', sig: int = signal.SIGINT,
           resend: tuple[int, ...] = ()) -> tuple[LockstepSource, str, int]:
    """Publish ``steps`` lockstep steps to a fresh recorder, stop it; return source, output, rc."""
    process = start_recorder(bag, *assignments, namespace=namespace)
    source = None
    try:
        source = LockstepSource(window=40, namespace=namespace, clock_decimation=decimation)
        source.wait_ready(timeout=30.0)
        assert source.recorded == 0.0  # ready heartbeat before any data
        source.run(steps, resend=resend)
        source.wait_recorded(steps - 1)
    finally:
        if source is not None:
            source.close()
        out = stop(process, sig)
    return source, out, process.returncode


def expected_counts(steps: int, decimation: int, namespace: str = '') -> dict[str, int]:
    """Return the message count per topic of a run of the source."""
    prefix = f'/{namespace}' if namespace else ''
    return {(name if name == '/clock' else prefix + name):
            (len(range(0, steps, decimation)) if name == '/clock' else steps)
            for name in NAMES}


def source_index(topic: str) -> int:
    """Return the index in SOURCE_TOPICS of a recorded topic (in any namespace)."""
    return next(i for i, name in enumerate(NAMES) if topic.endswith(name))


def step_of(topic: str, msg) -> int:
    """Return the step a message of the source belongs to, from its content and its stamp."""
    if topic == '/clock':
        return (msg.clock.sec * 10**9 + msg.clock.nanosec) // PERIOD_NS
    kind = SOURCE_TOPICS[source_index(topic)].type
    if kind == 'geometry_msgs/msg/WrenchStamped':
        value = msg.wrench.force.z
    elif kind == 'sensor_msgs/msg/JointState':
        value = msg.position[0]
        assert list(msg.velocity) == [value], topic
    else:
        value = msg.vector.x
        assert msg.vector.y == msg.vector.z == value, topic
    k = int(value)
    assert value == value_of(k, source_index(topic)), topic
    assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == k * PERIOD_NS, topic
    return k


def check_with_rosbags(bag: Path, counts: dict[str, int]) -> None:
    """Every message, with its type, content and bag timestamp = its step's sim time."""
    from rosbags.highlevel import AnyReader
    seen = collections.Counter()
    last: dict[str, int] = {}
    with AnyReader([bag], default_typestore=bagio.typestore()) as reader:
        for connection in reader.connections:
            assert connection.msgtype == SOURCE_TOPICS[source_index(connection.topic)].type
            assert connection.digest.startswith('RIHS01_')
        for connection, timestamp, raw in reader.messages():
            k = step_of(connection.topic, reader.deserialize(raw, connection.msgtype))
            assert timestamp == k * PERIOD_NS, (connection.topic, k, timestamp)
            assert k > last.get(connection.topic, -1), connection.topic  # no duplicates
            last[connection.topic] = k
            seen[connection.topic] += 1
    assert dict(seen) == counts


def check_with_mcap(bag: Path, counts: dict[str, int]) -> None:
    """Check the same with the mcap library and its ROS 2 decoder (no rosbags involved)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    seen = collections.Counter()
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None  # a closed file: summary and index
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.name == SOURCE_TOPICS[source_index(channel.topic)].type
            k = step_of(channel.topic, decoded)
            assert message.log_time == k * PERIOD_NS
            seen[channel.topic] += 1
    assert dict(seen) == counts


def test_sigint_mcap_every_message_twice_readable(tmp_path):
    bag = tmp_path / 'nominal_proposed'
    steps = 400
    _, out, code = record(bag, steps, 'flush_period:=0.2', 'scenario:=nominal')
    assert code == 0, out
    assert (bag / 'metadata.yaml').is_file(), out
    counts = expected_counts(steps, 10)
    check_with_rosbags(bag, counts)
    check_with_mcap(bag, counts)
    assert 'messages missing' not in out
    meta = (bag / 'metadata.yaml').read_text()
    assert 'offered_qos_profiles' in meta and 'reliability: reliable' in meta
    assert bagio.custom_data(bag)['scenario'] == 'nominal'
    assert bagio.custom_data(bag)['recorder.sequence_gaps'] == '0'
    # evaluate's reader takes it too (the source publishes no setpoint).
    trace = bagio.read_trace(bag, setpoint=0.05)
    assert len(trace) == steps and trace.meta['scenario'] == 'nominal'
    assert trace.voltage[7] == value_of(7, NAMES.index('/command'))
    assert trace.position[7] == value_of(7, NAMES.index('/sim/joint_states'))  # the truth


def test_sigterm_sqlite3_in_a_namespace(tmp_path):
    bag = tmp_path / 'bag'
    steps = 300
    _, out, code = record(bag, steps, 'storage:=sqlite3', decimation=1, namespace='rig1',
                          sig=signal.SIGTERM)
    assert code == 0, out
    assert (bag / 'bag.db3').is_file() and (bag / 'metadata.yaml').is_file()
    counts = expected_counts(steps, 1, namespace='rig1')
    assert bagio.bag_topics(bag) == counts
    check_with_rosbags(bag, counts)
    trace = bagio.read_trace(bag, setpoint=0.05, namespace='rig1')
    assert len(trace) == steps


def test_a_re_sent_step_is_recorded_as_sent_and_read_back_once(tmp_path):
    bag = tmp_path / 'bag'
    steps, resent = 200, 120
    _, out, code = record(bag, steps, decimation=1, resend=(resent,))
    assert code == 0, out
    counts = expected_counts(steps, 1)
    counts = {name: count + (name != '/clock') for name, count in counts.items()}
    assert bagio.bag_topics(bag) == counts  # both copies, each stamped by its header
    trace = bagio.read_trace(bag, setpoint=0.05)
    assert len(trace) == steps and trace.meta['samples_dropped'] == 1
    assert trace.time[resent] == resent * PERIOD_NS * 1e-9
    assert trace.effort[resent] == value_of(resent, NAMES.index('/command'))
    assert trace.contact_force[resent] == value_of(resent, NAMES.index('/sim/contact_force'))


def _flushed_messages(path):
    """Count the messages per channel in the complete chunks of a (possibly cut) MCAP file."""
    from mcap.exceptions import McapError
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    seen = collections.Counter()
    with open(path, 'rb') as stream:
        try:
            for rec in StreamReader(stream).records:
                if isinstance(rec, Message):
                    seen[rec.channel_id] += 1
        except (McapError, EOFError, ValueError):
            pass  # the file ends where the recorder stopped writing
    return seen


def test_sigkill_leaves_the_flushed_chunks(tmp_path):
    from rosbags.highlevel import AnyReader

    bag = tmp_path / 'bag'
    steps = 300
    total = sum(expected_counts(steps, 10).values())
    process = start_recorder(bag, 'flush_period:=0.2')
    source = LockstepSource(window=40, clock_decimation=10)
    try:
        source.wait_ready(timeout=30.0)
        source.run(steps)
        source.wait_recorded(steps - 1)
        # the event: every message of the run is in a flushed chunk (flush_period 0.2 s)
        deadline = time.monotonic() + 30.0
        while sum(_flushed_messages(bag / 'bag.mcap').values()) < total:
            assert time.monotonic() < deadline, 'the recorder never flushed the last chunk'
            time.sleep(0.05)
        process.kill()
        process.communicate(timeout=10)
    finally:
        source.close()
        if process.poll() is None:
            process.kill()
            process.communicate()
    # What remains: an MCAP file without summary and no metadata.yaml ...
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(FileNotFoundError, match='metadata'):
        with AnyReader([bag]):
            pass
    # ... whose flushed chunks hold every message recorded up to the last flush.
    seen = _flushed_messages(bag / 'bag.mcap')
    assert sum(seen.values()) == sum(expected_counts(steps, 10).values())
    assert bagio.salvage(bag, tmp_path / 'salvaged') == sum(seen.values())
    check_with_rosbags(tmp_path / 'salvaged', expected_counts(steps, 10))


@pytest.mark.parametrize('assignments, reason', [
    ((), 'bag_path is required'),
    (('bag_path:=EXISTING',), 'exists already'),
    (('storage:=hdf5',), 'storage'),
    (('topics:=[force, nonsense]',), 'nonsense'),
])
def test_bad_parameters_exit_2_with_a_reason(tmp_path, assignments, reason):
    command = [sys.executable, '-m', 'piezo_force_control.nodes.recorder_node', '--ros-args']
    if not any(a.startswith('bag_path') for a in assignments) and assignments:
        command += ['-p', f'bag_path:={tmp_path / "new"}']
    for assignment in assignments:
        command += ['-p', assignment.replace('EXISTING', str(tmp_path))]
    result = subprocess.run(command, capture_output=True, text=True, timeout=60,
                            env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert result.returncode == 2, result.stdout + result.stderr
    assert reason in result.stderr
    assert not (tmp_path / 'new').exists()


def test_topic_entries_resolve():
    from piezo_force_control.messages.cdr import stamp as stamp_of
    from piezo_force_control.recording.selection import topic_spec
    assert topic_spec('force') == ('force', topics.FORCE.type, topics.FORCE)
    assert topic_spec('clock')[0] == '/clock' and topic_spec('/force')[0] == '/force'
    assert topic_spec('/tf:tf2_msgs/msg/TFMessage') == ('/tf', 'tf2_msgs/msg/TFMessage', None)
    with pytest.raises(ValueError, match='not a system topic'):
        topic_spec('forces')
    assert stamp_of(b'\x00\x01\x00\x00' + (3).to_bytes(4, 'little')
                    + (25).to_bytes(4, 'little')) == 3_000_000_025
