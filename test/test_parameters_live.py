"""Parameters changed on the running nodes through their real parameter services."""

import threading

import numpy as np
from piezo_force_control import params
from piezo_sim.bringup import cli as bringup
from piezo_sim.offline.runner import ideal_sensors
import pytest

pytest.importorskip('rclpy')
from rclpy.parameter import Parameter  # noqa: E402
from ros_helpers import Probe  # noqa: E402

pytestmark = pytest.mark.ros

STEP_TIMEOUT = 120.0  # s: bounds a stalled run only (10000 steps take 10 to 30 s)


def _change_parameters(probe, marks):
    """Talk to the running nodes as `ros2 param` does; file the stamps of each change."""
    controller = probe.parameter_client('/force_controller')
    observer = probe.parameter_client('/disturbance_observer')
    records = probe.records

    got = probe.call(controller.get_parameters(['mode', 'desired_damping']))
    assert [v.string_value for v in got.values[:1]] == ['proposed']

    # Invalid values are rejected with the reason, and nothing changes.
    answer = probe.call(controller.set_parameters([Parameter('desired_mass', value=-1.0)]))
    assert not answer.results[0].successful
    assert 'desired_mass' in answer.results[0].reason
    answer = probe.call(observer.set_parameters([Parameter('observer_gain', value=1e6)]))
    assert not answer.results[0].successful
    assert '2 * control_rate' in answer.results[0].reason, answer.results[0].reason
    answer = probe.call(controller.set_parameters([Parameter('control_rate', value=1.0)]))
    assert not answer.results[0].successful and 'read-only' in answer.results[0].reason
    # What `ros2 param set /force_controller desired_damping 8` sends: an integer.
    answer = probe.call(controller.set_parameters([Parameter('desired_damping', value=8)]))
    assert answer.results[0].successful, answer.results[0].reason
    got = probe.call(controller.get_parameters(['desired_damping']))
    assert got.values[0].type == Parameter.Type.DOUBLE.value
    assert got.values[0].double_value == 8.0

    def at_step(k):
        """Wait until the ground truth of step ``k`` is in; return the newest stamp (ns)."""
        period_ns = marks['period_ns']

        def reached():
            got = records('sim/contact_force')
            return bool(got) and got[-1][0] >= k * period_ns

        probe.wait(lambda: reached() or marks['ended'].is_set(), STEP_TIMEOUT, f'step {k}')
        assert reached(), f'the run ended before step {k}'
        return records('sim/contact_force')[-1][0]

    for name, value, step in (('force_setpoint', 0.03, 3000), ('mode', 'impedance', 5500),
                              ('mode', 'pi', 8000)):
        before = at_step(step)
        answer = probe.call(controller.set_parameters([Parameter(name, value=value)]))
        assert answer.results[0].successful, answer.results[0].reason
        marks[value] = (before, records('sim/contact_force')[-1][0])


def test_gains_setpoint_and_mode_change_at_run_time(tmp_path):
    # The probe plays the recorder's flow control, so that the plant never runs further ahead
    # than the probe's queues hold (without it a loaded machine lost ground-truth samples).
    probe = Probe(record=('sim/contact_force', 'force'), sensors_subscribed=True,
                  flow_control=True)
    probe.start_flow()
    marks = {'period_ns': int(round(1e9 / params.defaults(params.NODE_PLANT)['control_rate'])),
             'ended': threading.Event()}
    failures = []

    def talk():
        try:
            _change_parameters(probe, marks)
        except BaseException as error:  # reported by the test thread
            failures.append(error)

    # bringup in the main thread (it defers signals while it stops the nodes); the probe's
    # conversation with the nodes in a thread while they run.
    worker = threading.Thread(target=talk, daemon=True)
    worker.start()
    try:
        # The paper's ideal sensors: the checks below pin its physics to 0.1 % of F_d, which a
        # force sensor's noise (10 uN rms) would blur.
        result = bringup.run('deviation_20', 'proposed', 1.0, [ideal_sensors()],
                             log_dir=str(tmp_path),
                             startup_timeout=60, run_timeout=180,
                             overrides={params.NODE_PLANT: ['startup_subscribers:=3',
                                                            'wait_for_recorder:=true']})
    finally:
        marks['ended'].set()
        worker.join(STEP_TIMEOUT)
        records = probe.records('sim/contact_force')
        probe.close()
    assert result.ok, (result, failures)
    if failures:
        raise failures[0]
    assert not worker.is_alive(), 'the parameter changes never finished'
    force = dict(records)  # stamp (ns): true contact force (N)
    stamps = sorted(force)
    period = marks['period_ns']
    assert stamps == list(range(stamps[0], stamps[-1] + period, period)), 'a step was lost'

    def last_before(change):
        """Return the force of the last step run under the setting before ``change``."""
        return force[marks[change][0]]

    # The new setpoint was reached under the proposed law (any step after ~0.05 s settles).
    assert last_before('impedance') == pytest.approx(0.03, rel=1e-3)
    # Impedance-only under 20 % deviation: a visible steady-state error (paper Figure 6).
    assert abs(last_before('pi') - 0.03) > 0.03 * 0.03
    # PI removes it again.
    assert force[stamps[-1]] == pytest.approx(0.03, rel=2e-3)
    # No switch kicked the object: it never lost contact nor doubled the force.
    after_contact = np.array([force[s] for s in stamps if s >= 500 * period])
    assert after_contact.min() > 0.0 and after_contact.max() < 2 * 0.05
