"""A short run of the main job: ROS nodes, bags, evaluation and the report."""

import json
import math
from pathlib import Path

from piezo_force_control.resources import config_path
from piezo_sim.bringup.launch_plan import resolved_mode
from piezo_sim.offline.runner import params_files
from piezo_sim.reports import demo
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
    # The default real-time law (what config/realtime.yaml gives) and PI, each with finite
    # figures of the measured force and the bridge's rate, and the figure of both.
    default = resolved_mode(params_files('nominal', [str(config_path('realtime.yaml'))]))
    section = index.split('## Through the device emulator (real time)', 1)[1]
    assert f'| {default} | measured |' in section and '| pi | measured |' in section
    assert 'nan' not in section
    summary = json.loads((out / 'emulator' / 'summary.json').read_text(encoding='utf-8'))
    assert [run['controller'] for run in summary] == [default, 'pi']
    for run in summary:
        assert math.isfinite(run['rate_Hz']) and math.isfinite(run['rms_force_error_N'])
        assert run['evaluate']['force_source'] == 'measured'
    both = out / 'emulator' / 'figures' / 'compare_nominal.png'
    assert both.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert f'({both.relative_to(out).as_posix()})' in section
    # A second run replaces the folder cleanly.
    (out / 'stale.txt').write_text('old')
    assert demo.main(['--out', str(out), '--duration', '0.05', '--scenario', 'nominal',
                      '--controller', 'pi', '--no-sweep', '--no-identify', '--robustness-runs',
                      '0', '--no-tasks', '--no-emulator']) == 0
    assert not (out / 'stale.txt').exists()
    assert [p.name for p in Path(out, 'bags').iterdir()] == ['nominal_pi']
