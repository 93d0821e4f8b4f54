"""``evaluate`` and the bag I/O of the evaluation package, on bags written in the test (no ROS)."""

import json
import math
import os
from pathlib import Path

import numpy as np
from piezo_force_control.evaluation import bag as bagio
from piezo_force_control.evaluation import cli
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_force_control.evaluation.table import record
from piezo_force_control.evaluation.trace import Trace
from piezo_force_control.messages import topics
from piezo_sim.plant import topics as sim_topics
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

STORE = get_typestore(Stores.ROS2_JAZZY)
PNG = b'\x89PNG\r\n\x1a\n'

# The synthetic run: 2 s at 1 kHz, F_d = 50 mN; no contact until 0.3 s, then the contact force
# is F_d + A sin(2 pi 10 t): 10 whole periods in the steady window [1, 2) s.
RATE = 1000
N = 2 * RATE
SETPOINT = 0.05
AMPLITUDE = 2e-4
CONTACT_AT = 0.3
ESTIMATE_OFFSET = 3e-4
PEAK_VOLTAGE = 42.5


def synthetic_signals() -> dict:
    """Return the known signals of the synthetic run (SI units)."""
    t = np.arange(N) / RATE
    contact = np.where(t < CONTACT_AT, 0.0, SETPOINT + AMPLITUDE * np.sin(2 * np.pi * 10 * t))
    disturbance = 0.01 * np.sin(2 * np.pi * 1.0 * t)
    voltage = 10.0 + 30.0 * np.sin(np.pi * t / 2.0) ** 2
    voltage[1500] = PEAK_VOLTAGE
    return {'time': t, 'force': contact + 1e-5 * np.cos(2 * np.pi * 50 * t),
            'contact_force': contact, 'position': 1e-6 * t, 'velocity': np.full(N, 1e-6),
            'disturbance': disturbance, 'disturbance_estimate': disturbance + ESTIMATE_OFFSET,
            'effort': 0.5 * t, 'voltage': voltage}


def write_bag(path: Path, signals: dict, ground_truth: bool = True, setpoint_at=(0.0,),
              custom: dict | None = None, storage=StoragePlugin.MCAP, skip_every: dict = None,
              duplicate_step: int | None = None, logged_late: dict | None = None,
              origin_ns: int = 0) -> Path:
    """
    Write a bag of the system's stamped topics with rosbags alone (independent of write_trace).

    Every per-step message carries its step's header stamp, as the nodes publish them.
    ``skip_every[topic] = n``: that topic has a message only on every n-th step.
    ``duplicate_step``: every message of that step is written twice (the plant's re-send).
    ``logged_late[topic] = n``: that topic's messages are logged n steps after their stamp
    (a subscriber that got them late: the bag's time order is not the steps' order).
    ``origin_ns``: added to every stamp (a wall-clock run: system time of its first sample).
    """
    types = STORE.types
    Float64, Time = types['std_msgs/msg/Float64'], types['builtin_interfaces/msg/Time']
    Header, Vector3 = types['std_msgs/msg/Header'], types['geometry_msgs/msg/Vector3']
    Wrench, WrenchStamped = types['geometry_msgs/msg/Wrench'], types[
        'geometry_msgs/msg/WrenchStamped']
    JointState = types['sensor_msgs/msg/JointState']
    Vector3Stamped = types['geometry_msgs/msg/Vector3Stamped']

    def header(k: int) -> object:
        ns = origin_ns + int(round(signals['time'][k] * 1e9))
        return Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id='tip')

    def wrench(k: int, name: str) -> object:
        return WrenchStamped(header=header(k), wrench=Wrench(
            force=Vector3(x=0.0, y=0.0, z=float(signals[name][k])),
            torque=Vector3(x=0.0, y=0.0, z=0.0)))

    def joint_state(k: int) -> object:
        return JointState(header=header(k), name=['piezo_z'],
                          position=np.array([signals['position'][k]]),
                          velocity=np.array([signals['velocity'][k]]), effort=np.array([]))

    def command(k: int) -> object:
        return Vector3Stamped(header=header(k), vector=Vector3(
            x=float(signals['voltage'][k]), y=float(signals['effort'][k]),
            z=float(signals['disturbance_estimate'][k])))

    messages = {topics.FORCE: lambda k: wrench(k, 'force'), topics.JOINT_STATES: joint_state,
                topics.COMMAND: command}
    if ground_truth:
        messages.update({sim_topics.SIM_DISTURBANCE: lambda k: wrench(k, 'disturbance'),
                         sim_topics.SIM_CONTACT_FORCE: lambda k: wrench(k, 'contact_force')})
    skip_every = skip_every or {}
    logged_late = logged_late or {}
    writer = Writer(path, version=9, storage_plugin=storage)
    for key, value in (custom or {}).items():
        writer.set_custom_data(key, value)
    writer.open()
    setpoint = writer.add_connection('/force_setpoint', topics.FORCE_SETPOINT.type,
                                     typestore=STORE)
    connections = {topic: writer.add_connection('/' + topic.name, topic.type, typestore=STORE)
                   for topic in messages}
    steps = list(range(len(signals['time'])))
    if duplicate_step is not None:
        steps.insert(duplicate_step, duplicate_step)
    period_ns = int(round(1e9 / RATE))
    for k in steps:
        ns = origin_ns + int(round(signals['time'][k] * 1e9))
        for at in setpoint_at:
            if ns == origin_ns + int(round(at * 1e9)):
                writer.write(setpoint, ns, STORE.serialize_cdr(
                    Float64(data=SETPOINT), Float64.__msgtype__))
        for topic, connection in connections.items():
            if k % skip_every.get(topic, 1):
                continue
            msg = messages[topic](k)
            writer.write(connection, ns + logged_late.get(topic, 0) * period_ns,
                         STORE.serialize_cdr(msg, msg.__msgtype__))
    writer.close()
    return path


def _record(out: Path) -> dict:
    records = json.loads((out / 'metrics.json').read_text())
    assert len(records) == 1
    return records[0]


def test_known_signals_give_known_metrics(tmp_path, capsys):
    signals = synthetic_signals()
    bag = write_bag(tmp_path / 'bag', signals,
                    custom={'scenario': 'disturbance_1hz', 'controller': 'proposed'})
    out = tmp_path / 'out'
    assert cli.main([str(bag), '--out', str(out)]) == 0
    rec = _record(out)
    assert rec['bag'] == str(bag)
    assert rec['scenario'] == 'disturbance_1hz' and rec['controller'] == 'proposed'
    assert rec['rms_force_error_N'] == pytest.approx(AMPLITUDE / math.sqrt(2), rel=1e-9)
    assert rec['max_force_error_N'] == pytest.approx(AMPLITUDE, rel=1e-9)
    assert abs(rec['mean_force_error_N']) < 1e-15
    assert rec['settling_time_s'] == pytest.approx(CONTACT_AT, abs=1e-12)
    assert rec['overshoot_pct'] == pytest.approx(AMPLITUDE / SETPOINT * 100, rel=1e-6)
    assert rec['rms_disturbance_error_N'] == pytest.approx(ESTIMATE_OFFSET, rel=1e-9)
    assert rec['peak_voltage_V'] == PEAK_VOLTAGE
    printed = capsys.readouterr().out
    assert '| disturbance_1hz | proposed | 0.1414 | 0.2 |' in printed
    assert str(out / 'metrics.json') in printed
    figure = out / 'bag.png'
    assert figure.read_bytes()[:8] == PNG and str(figure) in printed


def test_bag_without_ground_truth_gives_none(tmp_path):
    signals = synthetic_signals()
    bag = write_bag(tmp_path / 'nominal_pi', signals, ground_truth=False)
    out = tmp_path / 'out'
    assert cli.main([str(bag), '--out', str(out)]) == 0
    rec = _record(out)
    assert rec['rms_disturbance_error_N'] is None
    assert (rec['scenario'], rec['controller']) == ('nominal', 'pi')  # from the folder name
    # Without the true contact force the measured one (with its 50 Hz ripple) is judged.
    measured = signals['force'][1000:2000] - SETPOINT
    assert rec['rms_force_error_N'] == pytest.approx(np.sqrt(np.mean(measured ** 2)), rel=1e-9)
    assert (out / 'nominal_pi.png').read_bytes()[:8] == PNG


EPOCH_NS = 1_797_765_854_123_456_789
"""A system-clock stamp (ns) of a real-time run's first sample (late 2026)."""
STEP_AT, STEP = 2.5, 1e-4
"""The long synthetic run's contact force steps up by STEP (N) at STEP_AT (s)."""


def long_signals(seconds: float = 3.0) -> dict:
    """Return the synthetic run lengthened to ``seconds`` with a force step at STEP_AT."""
    signals = synthetic_signals()
    n = int(round(seconds * RATE))
    t = np.arange(n) / RATE
    contact = np.where(t < CONTACT_AT, 0.0, SETPOINT + AMPLITUDE * np.sin(2 * np.pi * 10 * t))
    contact += np.where(t >= STEP_AT, STEP, 0.0)
    out = {name: np.resize(values, n) for name, values in signals.items()}
    out.update(time=t, contact_force=contact, force=contact + 1e-5 * np.cos(2 * np.pi * 50 * t),
               voltage=np.full(n, 20.0))
    return out


@pytest.mark.parametrize('noted', [True, False])
def test_a_wall_clock_bag_counts_from_its_first_sample_and_its_window_runs_to_the_end(
        tmp_path, noted):
    signals = long_signals()
    bag = write_bag(tmp_path / 'bag', signals, origin_ns=EPOCH_NS,
                    custom={'clock': 'system'} if noted else None)
    trace = bagio.read_trace(bag)
    assert trace.meta['clock'] == 'system'  # noted by bag_recorder, or told by the stamps
    assert trace.meta['time_origin_s'] == EPOCH_NS / 1e9
    assert trace.time[0] == 0.0 and trace.time[-1] == pytest.approx(2.999, abs=1e-12)
    out = tmp_path / 'out'
    assert cli.main([str(bag), '--out', str(out), '--no-figures']) == 0
    rec = _record(out)
    assert rec['clock'] == 'system' and rec['force_source'] == 'ground_truth'
    assert rec['steady_window_s'] == [1.0, pytest.approx(3.0, abs=1e-12)]
    # Over [1, 3) s: A sin(2 pi 10 t) (20 whole periods) plus STEP over the last quarter of
    # the window: mean STEP / 4, mean square A^2 / 2 + STEP^2 / 4 (the cross term is a sine
    # over 5 whole periods: 0); the largest error is STEP + A (at t = 2.525 s).
    assert rec['mean_force_error_N'] == pytest.approx(STEP / 4, rel=1e-9)
    assert rec['rms_force_error_N'] == pytest.approx(
        math.sqrt(AMPLITUDE ** 2 / 2 + STEP ** 2 / 4), rel=1e-9)
    assert rec['max_force_error_N'] == pytest.approx(AMPLITUDE + STEP, rel=1e-9)
    # Settling: the last sample outside 2 % of F_d is the last one before contact.
    assert rec['settling_time_s'] == pytest.approx(CONTACT_AT, abs=1e-12)
    # The same signals in sim time keep the paper's window [1, 2) s: the step is outside.
    sim = write_bag(tmp_path / 'sim', signals)
    sim_trace = bagio.read_trace(sim)
    assert sim_trace.meta['clock'] == 'sim' and sim_trace.meta['time_origin_s'] == 0.0
    assert compute_metrics(sim_trace).rms_force_error_N == pytest.approx(
        AMPLITUDE / math.sqrt(2), rel=1e-9)


def test_ground_truth_recorded_for_some_samples_is_judged_where_it_is(tmp_path):
    signals = long_signals()
    bag = write_bag(tmp_path / 'bag', signals, origin_ns=EPOCH_NS,
                    skip_every={sim_topics.SIM_CONTACT_FORCE: 3, sim_topics.SIM_DISTURBANCE: 3})
    rec = record(bagio.read_trace(bag))
    assert rec['force_source'] == 'ground_truth'
    t = signals['time']
    have = (np.arange(t.size) % 3 == 0) & (t >= 1.0)
    error = signals['contact_force'][have] - SETPOINT
    assert rec['rms_force_error_N'] == pytest.approx(np.sqrt(np.mean(error ** 2)), rel=1e-12)
    assert rec['max_force_error_N'] == pytest.approx(np.max(np.abs(error)), rel=1e-12)
    assert rec['rms_disturbance_error_N'] == pytest.approx(ESTIMATE_OFFSET, rel=1e-9)


def test_a_stage_bag_without_ground_truth_is_judged_on_the_measured_force(tmp_path, capsys):
    signals = synthetic_signals()
    bag = write_bag(tmp_path / 'bag', signals, ground_truth=False, origin_ns=EPOCH_NS,
                    custom={'clock': 'system', 'controller': 'pi',
                            'controller.mode': 'proposed_discrete'})
    out = tmp_path / 'out'
    assert cli.main([str(bag), '--out', str(out)]) == 0
    rec = _record(out)
    # The controller's own report of its mode wins over the recorder's label.
    assert (rec['controller'], rec['controller_source']) == ('proposed_discrete',
                                                             'force_controller')
    assert rec['force_source'] == 'measured' and rec['steady_window_s'] == [1.0, 2.0]
    # Over [1, 2) s the measured error is A sin(2 pi 10 t) + B cos(2 pi 50 t), B = 10 uN,
    # both over whole periods: mean square (A^2 + B^2) / 2.
    assert rec['rms_force_error_N'] == pytest.approx(math.sqrt((AMPLITUDE ** 2 + 1e-10) / 2),
                                                     rel=1e-9)
    assert rec['rms_disturbance_error_N'] is None
    printed = capsys.readouterr().out
    assert 'of the measured force over t in [1, 2) s' in printed
    assert 'wall-clock runs, t from the first sample' in printed


def test_setpoint_needed_before_first_message(tmp_path):
    signals = synthetic_signals()
    bag = write_bag(tmp_path / 'bag', signals, setpoint_at=(1.0,))
    with pytest.raises(bagio.BagError, match='precede the first /force_setpoint'):
        bagio.read_trace(bag)
    assert cli.main([str(bag), '--out', str(tmp_path / 'a')]) == 1
    trace = bagio.read_trace(bag, setpoint=0.02)
    assert trace.setpoint[999] == 0.02 and trace.setpoint[1000] == SETPOINT
    assert cli.main([str(bag), '--out', str(tmp_path / 'b'), '--setpoint', '0.02']) == 0


def test_a_topic_missing_samples_gives_nan_there(tmp_path):
    signals = synthetic_signals()
    bag = write_bag(tmp_path / 'bag', signals, skip_every={topics.COMMAND: 3},
                    storage=StoragePlugin.SQLITE3)
    trace = bagio.read_trace(bag)
    have = np.arange(N) % 3 == 0
    for name in ('voltage', 'effort', 'disturbance_estimate'):
        values = getattr(trace, name)
        np.testing.assert_array_equal(values[have], signals[name][have], err_msg=name)
        assert np.isnan(values[~have]).all(), name  # no sample and hold: NaN
    np.testing.assert_array_equal(trace.position, signals['position'])
    np.testing.assert_array_equal(trace.velocity, signals['velocity'])


def test_signals_are_matched_by_stamp_not_by_arrival(tmp_path):
    signals = synthetic_signals()
    bag = write_bag(tmp_path / 'bag', signals,
                    logged_late={topics.COMMAND: 2, topics.JOINT_STATES: 1})
    trace = bagio.read_trace(bag)
    assert len(trace) == N
    for name in ('voltage', 'effort', 'disturbance_estimate', 'position', 'velocity', 'force',
                 'contact_force', 'disturbance'):
        np.testing.assert_array_equal(getattr(trace, name), signals[name], err_msg=name)


def test_resent_step_is_kept_once(tmp_path):
    signals = synthetic_signals()
    bag = write_bag(tmp_path / 'bag', signals, duplicate_step=700)
    trace = bagio.read_trace(bag)
    assert len(trace) == N and trace.meta['samples_dropped'] == 1
    np.testing.assert_array_equal(trace.time, signals['time'])
    for name in ('force', 'position', 'velocity', 'effort', 'voltage', 'contact_force'):
        np.testing.assert_array_equal(getattr(trace, name), signals[name], err_msg=name)


def _scenario_trace(scenario: str, mode: str, duration: float = 2.0) -> Trace:
    from piezo_sim.offline.runner import run_scenario
    return run_scenario(scenario, mode, duration)


@pytest.mark.slow
def test_bag_of_a_run_gives_the_runs_metrics(tmp_path):
    trace = _scenario_trace('disturbance_1hz', 'proposed')
    bag = bagio.write_trace(trace, tmp_path / 'run')
    back = bagio.read_trace(bag)
    for name in ('setpoint', 'force', 'contact_force', 'position', 'velocity', 'disturbance',
                 'disturbance_estimate', 'effort', 'voltage'):
        np.testing.assert_array_equal(getattr(back, name), getattr(trace, name), err_msg=name)
    np.testing.assert_allclose(back.time, trace.time, rtol=0, atol=1e-15)
    direct, via_bag = compute_metrics(trace).as_record(), compute_metrics(back).as_record()
    assert via_bag.keys() == direct.keys()
    for key, value in direct.items():
        assert via_bag[key] == pytest.approx(value, rel=1e-12, abs=1e-18), key
    out = tmp_path / 'out'
    assert cli.main([str(bag), '--out', str(out), '--no-figures']) == 0
    rec = _record(out)
    # The bag adds what a trace of the offline runner does not carry: its clock, and that
    # the controller's name came from the metadata write_trace wrote.
    expected = record(trace, bag=str(bag), clock='sim', controller_source='metadata')
    assert rec.keys() == expected.keys()
    for key, value in expected.items():
        assert rec[key] == (pytest.approx(value, rel=1e-12) if isinstance(value, float)
                            else value), key


def test_namespace_axis_and_sqlite3_round_trip(tmp_path):
    trace = _scenario_trace('nominal', 'pi', duration=0.05)
    bag = bagio.write_trace(trace, tmp_path / 'run', storage='sqlite3', namespace='rig1',
                            axis='x')
    assert (tmp_path / 'run' / 'run.db3').is_file()
    names = bagio.bag_topics(bag)
    assert names['/rig1/force'] == len(trace) and names['/clock'] == len(trace)
    assert names['/rig1/force_setpoint'] == 1
    back = bagio.read_trace(bag, namespace='/rig1/', axis='x')
    np.testing.assert_array_equal(back.force, trace.force)
    with pytest.raises(ValueError, match='axis'):
        bagio.read_trace(bag, namespace='rig1', axis='w')
    zeros = bagio.read_trace(bag, namespace='rig1', axis='z')
    assert not zeros.force.any()


def test_wrong_namespace_says_which_topics_the_bag_has(tmp_path):
    trace = _scenario_trace('nominal', 'pi', duration=0.01)
    bag = bagio.write_trace(trace, tmp_path / 'run', namespace='rig1')
    with pytest.raises(bagio.BagError, match='no /force messages.*/rig1/force'):
        bagio.read_trace(bag)


@pytest.mark.slow
def test_comparison_figure_per_shared_scenario(tmp_path, capsys):
    bags = []
    for mode in ('proposed', 'pi', 'impedance'):
        trace = _scenario_trace('disturbance_20hz', mode, duration=0.3)
        bags.append(str(bagio.write_trace(trace, tmp_path / 'bags' / f'run_{mode}')))
    out = tmp_path / 'out'
    assert cli.main(bags + ['--out', str(out)]) == 0
    records = json.loads((out / 'metrics.json').read_text())
    assert [r['controller'] for r in records] == ['proposed', 'pi', 'impedance']
    assert [r['bag'] for r in records] == bags
    for name in ('compare_disturbance_20hz.png', 'run_proposed.png', 'run_pi.png',
                 'run_impedance.png'):
        assert (out / name).read_bytes()[:8] == PNG, name
    printed = capsys.readouterr().out
    assert printed.count('| disturbance_20hz |') == 3


def test_bags_read_and_drawn_in_a_process_pool_give_what_one_process_gives(tmp_path):
    import functools
    from piezo_sim.studies import pool
    bags = [str(bagio.write_trace(_scenario_trace('nominal', mode, duration=0.1),
                                  tmp_path / 'bags' / f'run_{mode}'))
            for mode in ('proposed', 'pi', 'adrc')]
    bags.append(str(tmp_path / 'missing'))  # an error comes back from a worker too
    here = cli.evaluate(bags, str(tmp_path / 'here'))
    pooled = cli.evaluate(bags, str(tmp_path / 'pooled'),
                          mapper=functools.partial(pool.map_jobs, workers=2))
    assert pooled['records'] == here['records'] and len(here['records']) == 3
    assert [p.name for p in pooled['figures']] == [p.name for p in here['figures']]
    assert 'compare_nominal.png' in [p.name for p in pooled['figures']]
    assert len(pooled['errors']) == len(here['errors']) == 1


def test_salvage_recovers_complete_chunks(tmp_path):
    trace = _scenario_trace('nominal', 'proposed', duration=0.3)
    bag = bagio.write_trace(trace, tmp_path / 'run')
    mcap_file = bag / 'run.mcap'
    data = mcap_file.read_bytes()
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'killed.mcap').write_bytes(data[: int(len(data) * 0.7)])  # no summary
    assert not bagio.is_closed_bag(killed)
    count = bagio.salvage(killed, tmp_path / 'salvaged')
    total = sum(bagio.bag_topics(bag).values())
    assert 0 < count < total
    assert sum(bagio.bag_topics(tmp_path / 'salvaged').values()) == count
    out = tmp_path / 'out'
    assert cli.main([str(killed), '--out', str(out), '--no-figures']) == 0
    rec = _record(out)
    assert rec['bag'] == str(killed) and os.path.isdir(out / 'salvaged' / 'killed')
