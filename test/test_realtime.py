"""
Real-time scheduling of the loop's nodes (``piezo_force_control/guard_scheduling.py``).

The OS calls are injected where a refusal is the case under test (as root the calls succeed);
the node tests start real processes with the options and wait for what they publish, never for
a time.
"""

import errno
import gc
import os
import subprocess

from piezo_force_control import params
from piezo_force_control import scheduling
from piezo_sim.bringup import cli as bringup, processes
from piezo_sim.bringup import scheduling as guard_scheduling
from piezo_sim.offline.runner import ideal_sensors, params_files
import pytest


def _refusing(code=errno.EPERM):
    calls = []

    def setter(tid, policy, param):
        calls.append((tid, policy, param.sched_priority))
        raise PermissionError(code, os.strerror(code))
    return setter, calls


def test_a_refused_fifo_policy_is_a_warning_naming_eperm_and_changes_nothing():
    setter, calls = _refusing()
    report = scheduling.apply(scheduling.Options(priority=10), threads=[11, 12],
                              sched_setscheduler=setter)
    assert report.policy == 'default' and report.threads == 0
    assert len(report.warnings) == 1
    warning = report.warnings[0]
    assert 'realtime_priority 10' in warning and 'EPERM' in warning
    assert 'default scheduling policy' in warning
    assert calls == [(11, os.SCHED_FIFO, 10)]  # stopped at the first refusal


def test_an_accepted_policy_puts_every_listed_thread_under_fifo():
    calls = []
    report = scheduling.apply(scheduling.Options(priority=7), threads=[3, 4, 5],
                              sched_setscheduler=lambda tid, policy, param: calls.append(
                                (tid, policy, param.sched_priority)))
    assert calls == [(3, os.SCHED_FIFO, 7), (4, os.SCHED_FIFO, 7), (5, os.SCHED_FIFO, 7)]
    assert report.policy == 'SCHED_FIFO 7' and report.threads == 3 and not report.warnings


def test_a_refusal_after_some_threads_puts_those_back_under_the_default_policy():
    calls = []

    def setter(tid, policy, param):
        calls.append((tid, policy))
        if tid == 2 and policy == os.SCHED_FIFO:
            raise PermissionError(errno.EPERM, 'Operation not permitted')
    report = scheduling.apply(scheduling.Options(priority=5), threads=[1, 2, 3],
                              sched_setscheduler=setter)
    assert report.policy == 'default' and 'after 1 thread(s)' in report.warnings[0]
    assert calls == [(1, os.SCHED_FIFO), (2, os.SCHED_FIFO), (1, os.SCHED_OTHER)]


def test_a_thread_that_ended_meanwhile_is_skipped_not_a_refusal():
    def setter(tid, policy, param):
        if tid == 2:
            raise ProcessLookupError(errno.ESRCH, 'No such process')
    report = scheduling.apply(scheduling.Options(priority=5), threads=[1, 2, 3],
                              sched_setscheduler=setter)
    assert report.policy == 'SCHED_FIFO 5' and report.threads == 2 and not report.warnings


def test_a_refused_memory_lock_is_a_warning_and_an_accepted_one_locks_on_fault():
    flags = []
    refused = scheduling.apply(scheduling.Options(lock_memory=True),
                               mlockall=lambda f: flags.append(f) or errno.ENOMEM)
    assert not refused.memory_locked
    assert 'ENOMEM' in refused.warnings[0] and 'RLIMIT_MEMLOCK' in refused.warnings[0]
    locked = scheduling.apply(scheduling.Options(lock_memory=True), mlockall=lambda f: 0)
    assert locked.memory_locked and not locked.warnings
    assert flags == [scheduling.MCL_CURRENT | scheduling.MCL_FUTURE | scheduling.MCL_ONFAULT]


def test_gc_freeze_moves_the_live_objects_to_the_permanent_generation():
    gc.unfreeze()
    assert gc.get_freeze_count() == 0
    try:
        report = scheduling.apply(scheduling.Options(freeze_gc=True))
        assert report.gc_frozen > 0 and gc.get_freeze_count() > 0
        assert 'frozen' in report.summary()
    finally:
        gc.unfreeze()


def test_nothing_asked_does_nothing():
    setter, calls = _refusing()
    report = scheduling.apply(scheduling.Options(), sched_setscheduler=setter,
                              mlockall=lambda f: 1 / 0)
    assert calls == [] and report.summary().startswith('scheduling default')


@pytest.mark.parametrize('node', [params.NODE_PLANT, params.NODE_BRIDGE, params.NODE_OBSERVER,
                                  params.NODE_CONTROLLER])
def test_every_loop_node_validates_realtime_priority(node):
    values = params.defaults(node)
    assert values['realtime_priority'] == 0 and values['gc_freeze'] is False
    assert params.validate(node, {**values, 'realtime_priority': 99})['realtime_priority'] == 99
    for bad in (-1, 100, 10.0, 'high', True):
        with pytest.raises(params.ParameterError, match='realtime_priority'):
            params.validate(node, {**values, 'realtime_priority': bad})
    with pytest.raises(params.ParameterError, match='lock_memory'):
        params.validate(node, {**values, 'lock_memory': 1})


def test_the_guard_demotes_a_process_that_holds_a_core_and_only_that_one():
    used = {1: 0.0, 2: 0.0}
    demoted = []
    guard = scheduling.Guard(lambda: [1, 2], limit=0.85, window=1.0,
                             cpu_seconds=lambda pid: used[pid],
                             demote_process=lambda pid: demoted.append(pid) or 3)
    events = []
    for step in range(1, 21):  # 2 s at 0.1 s: process 1 busy 95 %, process 2 at 60 %
        used[1] += 0.095
        used[2] += 0.06
        events += guard.step(step * 0.1)
    assert demoted == [1] and list(guard.demoted) == [1]
    assert len(events) == 1 and 'process 1' in events[0] and 'SCHED_OTHER' in events[0]


def test_the_guard_waits_for_a_full_window_before_judging():
    used = {1: 0.0}
    guard = scheduling.Guard(lambda: [1], window=1.0, cpu_seconds=lambda pid: used[pid],
                             demote_process=lambda pid: 1)
    used[1] = 0.5  # a start-up burst: 0.5 s of CPU in the first 0.5 s
    assert guard.step(0.0) == [] and guard.step(0.5) == []


def test_bringup_realtime_options_reach_every_loop_node():
    overrides = guard_scheduling.realtime_overrides(12, gc_freeze=True)
    assert overrides == {params.NODE_PLANT: ['realtime_priority:=12', 'gc_freeze:=true'],
                         params.NODE_BRIDGE: ['realtime_priority:=12', 'gc_freeze:=true'],
                         params.NODE_CONTROLLER: ['realtime_priority:=11', 'gc_freeze:=true'],
                         params.NODE_OBSERVER: ['realtime_priority:=10', 'gc_freeze:=true']}
    assert guard_scheduling.realtime_overrides(1)[params.NODE_OBSERVER] == ['realtime_priority:=1']
    assert guard_scheduling.realtime_overrides(lock_memory=True)[params.NODE_PLANT] == [
        'lock_memory:=true']
    assert guard_scheduling.realtime_overrides() == {}


def test_the_emulator_gets_the_plants_options():
    overrides = guard_scheduling.realtime_overrides(12, gc_freeze=True)
    assert guard_scheduling.emulator_args_for(overrides[params.NODE_PLANT]) == [
        '--realtime-priority=12', '--gc-freeze']
    assert guard_scheduling.emulator_args_for([]) == []


def test_bringup_refuses_the_options_in_lockstep_and_a_bad_priority(capsys):
    for argv in (['--realtime-priority', '10'], ['--realtime', '--realtime-priority', '100'],
                 ['--gc-freeze']):
        with pytest.raises(SystemExit) as stopped:
            bringup.main(argv)
        assert stopped.value.code == 2, argv
    assert 'realtime-priority' in capsys.readouterr().err


def test_composed_arguments_keep_each_nodes_own():
    from piezo_force_control.nodes.process.composed import split_arguments
    command = processes.composed_command({
        'disturbance_observer': ['python', '-m', 'x', '--ros-args', '-p', 'a:=1'],
        'force_controller': ['python', '-m', 'y', '--ros-args', '-p', 'mode:=pi']})
    groups = split_arguments(command[command.index('--node'):])
    assert groups == [('disturbance_observer', ['--ros-args', '-p', 'a:=1']),
                      ('force_controller', ['--ros-args', '-p', 'mode:=pi'])]
    with pytest.raises(ValueError):
        split_arguments(['force_controller'])


# -- processes --------------------------------------------------------------------------------

RATE = 200.0  # Hz
SAMPLES = 100
TIMEOUT = 60.0  # s: bounds a failure only


@pytest.mark.ros
def test_a_plant_started_with_fifo_and_gc_freeze_runs_its_real_time_loop(tmp_path):
    pytest.importorskip('rclpy')
    from ros_helpers import Probe
    extra = ['lockstep:=false', f'control_rate:={RATE!r}', 'transport_delay:=1',
             'use_sim_time:=false', 'realtime_priority:=10', 'gc_freeze:=true',
             'startup_subscribers:=1']  # the probe: force, joint_states and command
    log_path = tmp_path / 'plant_sim.log'
    with open(log_path, 'w', encoding='utf-8') as log:
        plant = subprocess.Popen(
            processes.node_command(params.NODE_PLANT, params_files('nominal', [ideal_sensors()]),
                                   extra), stdout=log, stderr=subprocess.STDOUT,
            env=dict(os.environ, PYTHONUNBUFFERED='1'))
    probe = Probe(publish=['command'], record=['force', 'joint_states'])
    try:
        answered = 0
        while answered < SAMPLES:
            stamps = probe.stamps['joint_states'][answered:]
            probe.wait(lambda: len(probe.stamps['joint_states']) > answered or
                       plant.poll() is not None, TIMEOUT, 'a joint_states sample')
            assert plant.poll() is None, log_path.read_text()
            for stamp in stamps:
                probe.publish('command', (-20.0, 0.0, 0.0), stamp)
                answered += 1
        # force and joint_states of a sample are two messages: the last force may follow.
        probe.wait(lambda: len(probe.stamps['force']) >= SAMPLES, TIMEOUT, 'the force samples')
    finally:
        probe.close()
        plant.terminate()
        plant.wait(timeout=20)
    text = log_path.read_text()
    assert 'real time: scheduling' in text and 'gc frozen' in text, text
    # Under root the policy is taken; elsewhere it is refused with the reason, and the loop
    # ran all the same (the samples above).
    assert 'scheduling SCHED_FIFO 10' in text or 'SCHED_FIFO refused' in text, text
    assert len(probe.stamps['force']) >= SAMPLES


@pytest.mark.ros
def test_composed_nodes_keep_their_names_and_own_parameters(tmp_path):
    pytest.importorskip('rclpy')
    from ros_helpers import Probe
    files = params_files('nominal', [ideal_sensors()])
    command = processes.composed_command({
        params.NODE_OBSERVER: processes.node_command(params.NODE_OBSERVER, files,
                                                     ['observer_gain:=1234.0',
                                                      'estimator.bandwidth:=1500.0']),
        params.NODE_CONTROLLER: processes.node_command(params.NODE_CONTROLLER, files,
                                                       ['mode:=pi'])})
    log_path = tmp_path / 'composed.log'
    with open(log_path, 'w', encoding='utf-8') as log:
        proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
    probe = Probe()
    try:
        assert probe.get_parameter(params.NODE_CONTROLLER, 'mode').string_value == 'pi'
        assert probe.get_parameter(params.NODE_OBSERVER, 'observer_gain').double_value == 1234.0
        # A parameter both nodes have, set for the observer only, stays the controller's own.
        bandwidth = params.defaults(params.NODE_CONTROLLER)['estimator.bandwidth']
        assert bandwidth != 1500.0
        assert probe.get_parameter(params.NODE_OBSERVER,
                                   'estimator.bandwidth').double_value == 1500.0
        assert probe.get_parameter(params.NODE_CONTROLLER,
                                   'estimator.bandwidth').double_value == bandwidth
        assert proc.poll() is None, log_path.read_text()
    finally:
        probe.close()
        proc.terminate()
        proc.wait(timeout=20)
