"""The main job's force-task section, on two scenarios (one also through the nodes)."""

from piezo_force_control.evaluation.task_metrics import task_metrics
from piezo_sim.offline.runner import run_scenario, TASK_CONTROLLERS, TASK_DURATION
from piezo_sim.reports import task_report
import pytest

pytestmark = pytest.mark.ros


def test_the_section_tables_every_law_and_the_node_run_equals_offline(tmp_path):
    lines, ok = task_report.section(tmp_path, scenarios=('approach', 'setpoint_step'),
                                    node_runs=(('approach', 'proposed_2dof'),))
    assert ok
    text = '\n'.join(lines)
    # The table rows are the offline runner's figures (a twin run), in mN.
    for controller in TASK_CONTROLLERS:
        m = task_metrics(run_scenario('setpoint_step', controller, TASK_DURATION))
        assert (f'| setpoint_step | {controller} | {m.rms_force_error_N * 1e3:.4g} | '
                f'{m.overshoot_N * 1e3:.4g} | {m.peak_force_N * 1e3:.4g} |') in text
    assert 'The bags give the offline figures: largest relative difference 0.0e+00.' in text
    figure = tmp_path / 'tasks' / 'tasks.png'
    assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
