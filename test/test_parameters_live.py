"""Parameters changed on the running nodes through their real parameter services."""

import threading

import numpy as np
from piezo_force_control import params
from piezo_sim import bringup
import pytest

pytest.importorskip('rclpy')
from rclpy.parameter import Parameter  # noqa: E402
from ros_helpers import Probe  # noqa: E402

pytestmark = pytest.mark.ros

STEP = 1e-4


def test_gains_setpoint_and_mode_change_at_run_time(tmp_path):
    probe = Probe(record=('sim/contact_force',), sensors_subscribed=True)
    results = []
    runner = threading.Thread(target=lambda: results.append(bringup.run(
        'deviation_20', 'proposed', 1.0, log_dir=str(tmp_path), startup_timeout=60,
        run_timeout=180, overrides={params.NODE_PLANT: ['startup_subscribers:=3']})))
    runner.start()
    try:
        controller = probe.parameter_client('/force_controller')
        observer = probe.parameter_client('/disturbance_observer')
        force = probe.data['sim/contact_force']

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

        def wait_steps(n):
            probe.wait_for('sim/contact_force', n, timeout=60)
            return len(force)

        wait_steps(3000)
        answer = probe.call(controller.set_parameters([Parameter('force_setpoint', value=0.03)]))
        assert answer.results[0].successful
        mark_setpoint = wait_steps(5500)
        answer = probe.call(controller.set_parameters([Parameter('mode', value='impedance')]))
        assert answer.results[0].successful
        mark_impedance = wait_steps(8000)
        answer = probe.call(controller.set_parameters([Parameter('mode', value='pi')]))
        assert answer.results[0].successful
        runner.join()
        assert results and results[0].ok, results
        trace = np.array(force)
    finally:
        runner.join()
        probe.close()
    # The new setpoint was reached under the proposed law (any step after ~0.05 s settles).
    assert trace[mark_setpoint - 1] == pytest.approx(0.03, rel=1e-3)
    # Impedance-only under 20 % deviation: a visible steady-state error (paper Figure 6).
    assert abs(trace[mark_impedance - 1] - 0.03) > 0.03 * 0.03
    # PI removes it again.
    assert trace[-1] == pytest.approx(0.03, rel=2e-3)
    # No switch kicked the object: it never lost contact nor doubled the force.
    after_contact = trace[500:]
    assert after_contact.min() > 0.0 and after_contact.max() < 2 * 0.05
