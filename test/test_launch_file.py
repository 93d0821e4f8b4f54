"""The launch file (shipped for ROS installs, not runnable here) mirrors bringup's params files."""

from pathlib import Path
import re

from piezo_sim.runner import BASE_FILES

LAUNCH = Path(__file__).resolve().parents[1] / 'launch' / 'force_control.launch.py'


def test_the_launch_file_loads_the_base_files_bringup_loads():
    text = LAUNCH.read_text(encoding='utf-8')
    compile(text, str(LAUNCH), 'exec')  # valid Python
    loaded = set(re.findall(r"os\.path\.join\(config, '([^']+)'\)", text))
    assert loaded == {*BASE_FILES, 'realtime.yaml'}
