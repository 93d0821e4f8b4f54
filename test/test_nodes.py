"""The three nodes as separate processes over real DDS on loopback (lockstep)."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from piezo_force_control import params
from piezo_sim import bringup
from piezo_sim.runner import run_scenario
import pytest

pytest.importorskip('rclpy')
from ros_helpers import Probe  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture
def probe():
    p = Probe()
    yield p
    p.close()


def _run(scenario, mode, duration, **kw):
    overrides = kw.pop('overrides', {})
    overrides.setdefault(params.NODE_PLANT, []).append('startup_subscribers:=3')
    result = bringup.run(scenario, mode, duration, overrides=overrides, startup_timeout=60,
                         run_timeout=120, **kw)
    assert result.ok, result
    return result


def test_lockstep_trace_equals_the_offline_runner(probe, tmp_path):
    duration = 0.15  # 1500 steps: through contact and the first transient
    _run('deviation_20', 'proposed', duration, log_dir=str(tmp_path))
    steps = int(round(duration * 1e4))
    voltage = probe.wait_for('voltage_command', steps)
    force = probe.wait_for('sim/contact_force', steps)
    offline = run_scenario('deviation_20', 'proposed', duration)
    assert len(voltage) == steps, len(voltage)
    assert len(force) >= steps, len(force)
    scale = np.max(np.abs(offline.voltage))
    assert np.max(np.abs(voltage - offline.voltage)) <= 1e-9 * scale
    assert np.max(np.abs(force[:steps] - offline.contact_force)) <= 1e-9 * np.max(
        offline.contact_force)
    assert offline.contact_force[-1] == pytest.approx(0.05, rel=1e-3)  # it reached F_d


def test_two_lockstep_runs_are_identical(probe, tmp_path):
    _run('disturbance_20hz', 'pi', 0.05, log_dir=str(tmp_path / 'a'))
    first = probe.wait_for('voltage_command', 500).copy()
    probe.data['voltage_command'].clear()
    _run('disturbance_20hz', 'pi', 0.05, log_dir=str(tmp_path / 'b'))
    second = probe.wait_for('voltage_command', 500)
    assert len(first) == 500 and np.array_equal(first, second)


def test_a_node_that_dies_makes_bringup_fail(tmp_path):
    with ThreadPoolExecutor(1) as pool:
        future = pool.submit(bringup.run, 'nominal', 'proposed', 5.0,
                             overrides={params.NODE_CONTROLLER: ['desired_mass:=-1.0']},
                             startup_timeout=30, run_timeout=60, log_dir=str(tmp_path))
        result = future.result()
    assert not result.ok
    assert 'died' in result.error
    log = (tmp_path / 'force_controller.log').read_text()
    assert 'desired_mass' in log
