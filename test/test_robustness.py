"""The robustness study: validation before any run, common random numbers, schedulers, resume."""

import json
import os

from piezo_force_control import params
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_sim.offline.runner import load_system_params, simulate, System
from piezo_sim.studies.robustness.cli import main
from piezo_sim.studies.robustness.execute import Checkpoint, execute, run_one, Task
from piezo_sim.studies.robustness.study import DEFAULT_STUDY, HYSTERESIS_ERROR, Study, StudyError
from piezo_sim.studies.robustness.summary import best_shares, save_worst_cases
import pytest
import yaml

CONTROLLERS = ('proposed', 'adrc')
DURATION = 0.04


def _study(seed=3):
    return Study.from_mapping(DEFAULT_STUDY, seed)


@pytest.mark.parametrize('entry, words', [
    ({'parameters': {'deviation.mas': {'distribution': 'uniform', 'low': 0.0, 'high': 0.1}}},
     'unknown parameter'),
    ({'parameters': {'deviation.mass': {'distribution': 'uniform', 'low': 0.1, 'high': 0.0}}},
     'must be below'),
    ({'parameters': {'deviation.mass': {'distribution': 'uniform', 'low': -0.95, 'high': 0.1}}},
     'must be >= -0.9'),
    ({'parameters': {'environment.stiffness': {'distribution': 'loguniform', 'low': 0.0,
                                               'high': 10.0}}}, 'must be > 0'),
    ({'parameters': {'deviation.mass': {'distribution': 'normal', 'low': 0.0, 'high': 0.1}}},
     'distribution'),
    ({'parameters': {HYSTERESIS_ERROR: {'distribution': 'uniform', 'low': -0.9, 'high': 0.1}}},
     HYSTERESIS_ERROR),
    ({'fixed': {'substeps': 3}}, 'not a double'),
    ({'sampled': {}}, 'unknown study key'),
])
def test_invalid_study_is_rejected_before_any_run(tmp_path, capsys, entry, words):
    study = tmp_path / 'study.yaml'
    study.write_text(yaml.safe_dump(entry))
    out = tmp_path / 'records.json'
    assert main(['--runs', '2', '--json', str(out), '--study', str(study)]) == 2
    assert words in capsys.readouterr().err
    assert not out.exists() and not os.path.exists(str(out) + '.partial.jsonl')


def test_unknown_scheduler_is_rejected_before_any_run(tmp_path, capsys):
    out = tmp_path / 'records.json'
    assert main(['--runs', '1', '--json', str(out), '--scheduler', 'cluster']) == 2
    assert 'scheduler' in capsys.readouterr().err
    assert not os.path.exists(str(out) + '.partial.jsonl')


def test_cases_are_common_random_numbers_inside_the_ranges():
    study = _study()
    assert study.case(7) == _study().case(7)  # a case depends on (seed, index) only
    assert study.case(7) != study.case(8)
    assert Study.from_mapping(DEFAULT_STUDY, 4).case(7) != study.case(7)
    for index in range(50):
        values = study.case(index)
        for dimension in study.dimensions:
            assert dimension.low <= values[dimension.name] <= dimension.high
    # k_e spans more than a decade in the default study.
    k_e = next(d for d in study.dimensions if d.name == 'environment.stiffness')
    assert k_e.high / k_e.low >= 10.0


def test_every_controller_sees_the_same_case():
    records = execute(_study(), 2, CONTROLLERS, DURATION)
    assert [(r['case'], r['controller']) for r in records] == [
        (0, 'proposed'), (0, 'adrc'), (1, 'proposed'), (1, 'adrc')]
    assert records[0]['parameters'] == records[1]['parameters']
    assert records[0]['parameters'] != records[2]['parameters']


def test_a_failing_run_is_recorded_with_its_case():
    study = _study()
    crashed = run_one(study, Task(1, 'no-such-mode'), DURATION)
    assert crashed['stable'] is False and 'mode' in crashed['failure']
    assert crashed['parameters'] == study.case(1)
    # A stage driven far past the setpoint by a huge disturbance is unstable, not dropped.
    wild = Study.from_mapping({'parameters': {}, 'fixed': {'disturbance.amplitude': 50.0,
                                                           'disturbance.frequency': 50.0}})
    record = run_one(wild, Task(0, 'pi'), 0.05)
    assert record['stable'] is False and record['failure'].startswith('unstable')


def test_processes_give_the_serial_records():
    serial = execute(_study(), 2, CONTROLLERS, DURATION)
    assert execute(_study(), 2, CONTROLLERS, DURATION, 'processes', workers=2) == serial


@pytest.mark.slow
def test_a_real_local_dask_cluster_gives_the_serial_records():
    from distributed import LocalCluster
    serial = execute(_study(), 2, CONTROLLERS, DURATION)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                      dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith('tcp://127.0.0.1:')
        records = execute(_study(), 2, CONTROLLERS, DURATION, cluster.scheduler_address)
    assert records == serial


def test_an_interrupted_study_resumes_with_only_the_missing_runs(tmp_path):
    path = str(tmp_path / 'study.partial.jsonl')
    header = {'fingerprint': _study().fingerprint(duration=DURATION)}
    seen = []

    def interrupt(record):
        seen.append(record)
        if len(seen) == 3:
            raise KeyboardInterrupt

    checkpoint = Checkpoint(path, header)
    with pytest.raises(KeyboardInterrupt):
        execute(_study(), 3, CONTROLLERS, DURATION, checkpoint=checkpoint, on_record=interrupt)
    checkpoint.close()
    with open(path, 'a', encoding='utf-8') as stream:
        stream.write('{"case": 2, "contr')  # a line cut by the interruption
    resumed, rerun = Checkpoint(path, header), []
    records = execute(_study(), 3, CONTROLLERS, DURATION, checkpoint=resumed,
                      on_record=rerun.append)
    resumed.close()
    assert len(rerun) == 6 - 3
    assert records == execute(_study(), 3, CONTROLLERS, DURATION)
    with pytest.raises(StudyError):
        Checkpoint(path, {'fingerprint': 'another study'})


def test_worst_case_files_rerun_to_the_same_record(tmp_path):
    study = _study()
    records = execute(study, 3, ('adrc',), DURATION)
    paths = save_worst_cases(records, ('adrc',), study, str(tmp_path), count=1)
    failed = [r for r in records if not r['stable']]  # failures rank first, then RMS
    worst = failed[0] if failed else max(records, key=lambda r: r['rms_force_error_N'])
    assert paths[0].endswith(f'case{worst["case"]}.yaml')
    values = load_system_params('nominal', 'adrc', files=paths)
    trace = simulate(System.from_params(values), DURATION)
    assert compute_metrics(trace).rms_force_error_N == worst['rms_force_error_N']
    assert values[params.NODE_PLANT]['environment.stiffness'] == (
        worst['parameters']['environment.stiffness'])


def test_best_share_counts_only_stable_winners():
    def rec(case, name, rms, stable=True):
        return {'case': case, 'controller': name, 'rms_force_error_N': rms, 'stable': stable}
    records = [rec(0, 'a', 1.0), rec(0, 'b', 2.0), rec(1, 'a', 0.1, False), rec(1, 'b', 3.0),
               rec(2, 'a', 1.0, False), rec(2, 'b', 1.0, False), rec(3, 'a', 1.0)]
    assert best_shares(records, ('a', 'b')) == {'a': 1 / 3, 'b': 1 / 3}


def test_command_writes_records_and_removes_the_checkpoint(tmp_path):
    out = tmp_path / 'r.json'
    assert main(['--runs', '2', '--seed', '5', '--json', str(out), '--duration', str(DURATION),
                 '--controller', 'pi', '--no-progress', '--worst', '1']) == 0
    records = json.loads(out.read_text())
    assert [(r['case'], r['controller']) for r in records] == [(0, 'pi'), (1, 'pi')]
    assert {'case', 'controller', 'rms_force_error_N', 'stable', 'overshoot_pct'} <= set(
        records[0])
    assert not os.path.exists(str(out) + '.partial.jsonl')
    assert len(os.listdir(tmp_path / 'r_worst')) == 1
