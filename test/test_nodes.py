"""The three nodes as separate processes over real DDS on loopback (lockstep)."""

import concurrent.futures
import os

import numpy as np
from piezo_force_control import params
from piezo_force_control.evaluation.bag import bag_topics, custom_data, read_trace
from piezo_sim.bringup import cli as bringup
from piezo_sim.offline.runner import ideal_sensors, run_scenario
import pytest

pytest.importorskip('rclpy')

pytestmark = pytest.mark.ros

IDEAL = [ideal_sensors()]  # the nodes pass the plant's x and x' through: the ideal sensors

SIGNALS = ('force', 'contact_force', 'position', 'velocity', 'disturbance',
           'disturbance_estimate', 'effort', 'voltage')


def _recorded(tmp_path, name, scenario, mode, duration, compose=False, domain_id=None):
    """Run the nodes with bag_recorder (the plant waits for it: nothing is lost)."""
    bag = tmp_path / name
    result = bringup.run(scenario, mode, duration, IDEAL, bag=str(bag),
                         log_dir=str(tmp_path / 'logs' / name), startup_timeout=60,
                         run_timeout=180, compose=compose, domain_id=domain_id)
    assert result.ok, result
    return read_trace(bag)


@pytest.mark.parametrize('compose', [False, True], ids=['separate', 'composed'])
def test_lockstep_trace_equals_the_offline_runner(tmp_path, compose):
    # composed: the observer and the controller in one process, their messages in process.
    duration = 0.15  # 1500 steps: through contact and the first transient
    ros = _recorded(tmp_path, 'deviation_20_proposed', 'deviation_20', 'proposed', duration,
                    compose)
    # Exact sensors: the bag holds force and joint_states once, and they are the truth
    # (compared with the offline runner's true contact force and state below).
    bag = tmp_path / 'deviation_20_proposed'
    assert custom_data(bag)['ground_truth'] == 'measured'
    recorded = set(bag_topics(bag))
    assert '/sim/disturbance' in recorded and '/force' in recorded
    assert not recorded & {'/sim/contact_force', '/sim/joint_states'}
    # Composed, the recorder runs in the loop's process (lockstep): its log is that one's.
    logs = {path.stem: path.read_text() for path in (tmp_path / 'logs' /
                                                     'deviation_20_proposed').glob('*.log')}
    recorder_log = logs['force_controller' if compose else 'bag_recorder']
    assert 'closed' in recorder_log and ('bag_recorder' in logs) is not compose
    offline = run_scenario('deviation_20', 'proposed', duration, IDEAL)
    assert len(ros) == len(offline) == 1500
    # Bag time is the stamp (integer ns), offline time the plant's float sample time.
    assert np.allclose(ros.time, offline.time, rtol=0.0, atol=1e-12)
    # The nodes run the offline core's own step objects on the same stamped values, and CDR
    # carries every double unchanged: the signals are equal bit for bit, not just close.
    for name in SIGNALS:
        a, b = getattr(ros, name), getattr(offline, name)
        assert np.array_equal(a, b), (name, np.max(np.abs(a - b)))
    assert offline.contact_force[-1] == pytest.approx(0.05, rel=1e-3)  # it reached F_d


@pytest.mark.parametrize('scenario, mode, duration', [
    ('approach', 'proposed_2dof', 0.03),  # servo approach, contact detection, hand-over
    ('setpoint_step', 'pi', 0.36),  # the profile's step at 0.35 s, keyed by the step stamp
])
def test_task_scenarios_play_identically_through_the_nodes(tmp_path, scenario, mode, duration):
    ros = _recorded(tmp_path, f'{scenario}_{mode}', scenario, mode, duration)
    offline = run_scenario(scenario, mode, duration, IDEAL)
    assert len(ros) == len(offline)
    for name in SIGNALS:
        a, b = getattr(ros, name), getattr(offline, name)
        scale = max(np.max(np.abs(b)), 1e-300)
        assert np.max(np.abs(a - b)) <= 1e-9 * scale, name
    assert offline.contact_force.max() > 0.04  # it pressed


def test_two_lockstep_runs_are_identical_also_side_by_side(tmp_path):
    # At the same time, from two threads, each in its own ROS domain (as demo runs them). A
    # run that saw the other's messages (the same stamps and values) would record each step
    # twice, which read_trace notes as samples_dropped.
    base = int(os.environ.get('ROS_DOMAIN_ID') or 0)
    domains = (base, 1 + base % 101)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        first, second = pool.map(
            lambda job: _recorded(tmp_path, f'{job[0]}_disturbance_20hz_pi', 'disturbance_20hz',
                                  'pi', 0.05, domain_id=job[1]), zip('ab', domains))
    assert len(first) == len(second) == 500
    assert 'samples_dropped' not in first.meta and 'samples_dropped' not in second.meta
    for name in SIGNALS:
        assert np.array_equal(getattr(first, name), getattr(second, name)), name


def test_a_node_that_dies_makes_bringup_fail(tmp_path):
    result = bringup.run('nominal', 'proposed', 5.0,
                         overrides={params.NODE_CONTROLLER: ['desired_mass:=-1.0']},
                         startup_timeout=30, run_timeout=60, log_dir=str(tmp_path))
    assert not result.ok
    assert 'died' in result.error
    log = (tmp_path / 'force_controller.log').read_text()
    assert 'desired_mass' in log
