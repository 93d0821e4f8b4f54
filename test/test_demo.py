"""A short run of the main job: ROS nodes, bags, evaluation and the report."""

from pathlib import Path

from piezo_sim import demo
import pytest

pytestmark = pytest.mark.ros


def test_short_main_job_writes_a_report_with_table_and_20hz_comparison(tmp_path):
    out = tmp_path / 'report'
    code = demo.main(['--out', str(out), '--duration', '0.3', '--scenario', 'disturbance_20hz',
                      '--no-sweep', '--robustness-runs', '2', '--robustness-duration', '0.1',
                      '--no-tasks'])  # the task section: test_task_report.py
    assert code == 0
    index = (out / 'index.md').read_text(encoding='utf-8')
    assert '| disturbance_20hz | proposed |' in index and '| disturbance_20hz | pi |' in index
    assert 'largest relative difference' in index
    figure = out / 'figures' / 'compare_disturbance_20hz.png'
    assert figure.is_file() and figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert f'({figure.relative_to(out).as_posix()})' in index
    assert len(list((out / 'bags').iterdir())) == len(demo.CONTROLLERS)
    assert '## Through the device emulator (real time)' in index   # the emulator leg ran
    assert 'The run failed' not in index
    # A second run replaces the folder cleanly.
    (out / 'stale.txt').write_text('old')
    assert demo.main(['--out', str(out), '--duration', '0.05', '--scenario', 'nominal',
                      '--controller', 'pi', '--no-sweep', '--no-identify', '--robustness-runs',
                      '0', '--no-tasks', '--no-emulator']) == 0
    assert not (out / 'stale.txt').exists()
    assert [p.name for p in Path(out, 'bags').iterdir()] == ['nominal_pi']
