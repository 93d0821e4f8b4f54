"""
How ``bringup`` learns a run's faults and end state: from ``/diagnostics``, never from a log.

The record (:class:`piezo_sim.bringup.run_result.RunRecord`) is fed statuses as the nodes
publish them: what it keeps follows from the values fed. The runs start ``bringup`` as a
process with the nodes' console format changed so that no log line carries a message at all
(``RCUTILS_CONSOLE_OUTPUT_FORMAT`` without ``{message}``): the fault is still found, with the
reason the offline twin of the same run latches.
"""

import os
import subprocess
import sys

from piezo_force_control import params
from piezo_sim.bringup.run_result import RUN_STATUS, RunRecord, SAFETY_STATUS, STAGE_STATUS
from piezo_sim.offline.runner import ideal_sensors, run_scenario
import pytest

LATCHED = {'fault': 'true', 'faults': '1', 'reason': 'force 0.08 N above force_limit 0.07 N'}
CLEAR = {'fault': 'false', 'faults': '1', 'reason': ''}


def test_a_latch_is_one_fault_however_often_the_controller_repeats_it():
    record = RunRecord()
    record.on_status(SAFETY_STATUS, {'fault': 'false', 'faults': '0', 'reason': ''})
    for _ in range(3):  # the periodic reports while it stays latched
        record.on_status(SAFETY_STATUS, LATCHED)
    record.on_status(SAFETY_STATUS, CLEAR)  # reset_fault
    record.on_status(SAFETY_STATUS, {'fault': 'true', 'faults': '2', 'reason': 'stale force'})
    assert record.faults == [LATCHED['reason'], 'stale force']


def test_a_fault_first_heard_in_a_periodic_report_is_recorded():
    # the monitor matched the controller after the latch: the repeat carries it
    record = RunRecord()
    record.on_status(SAFETY_STATUS, LATCHED)
    assert record.faults == [LATCHED['reason']]


def test_a_latch_while_bringup_stops_the_nodes_is_not_the_runs():
    record = RunRecord()
    record.on_status(SAFETY_STATUS, LATCHED)
    record.end()
    record.close()
    record.on_status(SAFETY_STATUS, {'fault': 'true', 'faults': '2', 'reason': 'stale force'})
    assert record.faults == [LATCHED['reason']]


def test_a_latch_first_heard_after_the_end_is_the_runs():
    # a short run: the monitor matched the controller only after the stage ended the run;
    # the report bringup waits for (reports_after_end) carries the run's count
    record = RunRecord()
    record.on_status(SAFETY_STATUS, {'fault': 'false', 'faults': '0', 'reason': ''})
    record.end()
    assert record.reports_after_end == 0
    record.on_status(SAFETY_STATUS, LATCHED)
    assert record.faults == [LATCHED['reason']] and record.reports_after_end == 1


def test_other_statuses_and_other_nodes_faults_are_not_controller_faults():
    record = RunRecord()
    record.on_status(f'{params.NODE_OBSERVER}: estimate', LATCHED)
    record.on_status(STAGE_STATUS, {'state': 'device error', 'loop_closed': 'false'})
    assert record.faults == [] and not record.loop_closed
    record.on_status(STAGE_STATUS, {'state': 'command', 'loop_closed': 'true'})
    assert record.loop_closed


def test_the_sim_time_is_the_plants_last_report_also_after_the_end():
    record = RunRecord()
    assert record.sim_time is None
    record.on_status(RUN_STATUS, {'state': 'running', 'sim_time_s': '0.000000000'})
    assert not record.plant_left  # bringup's monitor waits for the last report
    record.end()
    record.on_status(RUN_STATUS, {'state': 'stopped', 'sim_time_s': '0.012300000'})
    assert record.sim_time == 0.0123
    assert record.plant_left


# -- through the processes --------------------------------------------------------------------

DURATION = 0.05  # s of sim time: the approach trips the limit after 5.2 ms
OVERSHOOT = {'desired_damping': 1.0, 'force_limit': 0.07}
"""Desired damping 1 N s/m: the approach overshoots through the 0.07 N limit (test_faults)."""


def bringup(tmp_path, *extra):
    """Run bringup with the overshoot, no message in any log line; return (code, stderr)."""
    logs = tmp_path / 'logs'
    done = subprocess.run(
        [sys.executable, '-m', 'piezo_sim.bringup', '--mode', 'proposed',
         '--duration', str(DURATION), '--params', ideal_sensors(), '--log-dir', str(logs),
         '--timeout', '300',
         *(f'--set={params.NODE_CONTROLLER}:{name}:={value!r}'
           for name, value in OVERSHOOT.items()), *extra],
        capture_output=True, text=True,
        env=dict(os.environ, RCUTILS_CONSOLE_OUTPUT_FORMAT='[{severity}] [{name}]'))
    controller_log = (logs / f'{params.NODE_CONTROLLER}.log').read_text()
    assert 'force_limit' not in controller_log  # no log line says why
    return done.returncode, done.stderr


@pytest.fixture(scope='module')
def twin_fault():
    """Return the reason of the fault the offline twin of the run latches (it latches one)."""
    trace = run_scenario('nominal', 'proposed', DURATION, [ideal_sensors()],
                         overrides={params.NODE_CONTROLLER: OVERSHOOT})
    assert trace.meta['faults'] == 1
    return trace.meta['fault']


@pytest.mark.ros
@pytest.mark.slow
def test_a_fault_no_log_line_names_fails_the_run_with_its_reason(tmp_path, twin_fault):
    code, stderr = bringup(tmp_path)
    assert code == 1, stderr
    lines = stderr.strip().splitlines()
    assert f'{DURATION:.4f} s of sim time' in lines[-2] and 'ERROR' not in lines[-2], stderr
    assert lines[-1] == f'controller fault latched: {twin_fault}', stderr


@pytest.mark.ros
@pytest.mark.slow
def test_an_expected_fault_is_reported_and_the_run_passes(tmp_path, twin_fault):
    code, stderr = bringup(tmp_path, '--expect-fault')
    assert code == 0, stderr
    assert stderr.strip().splitlines()[-1] == (
        f'controller fault latched: {twin_fault} (expected)'), stderr
