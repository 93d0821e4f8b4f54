"""
The launch file: built from ``launch_plan``, and ``ros2 launch`` of it ends a run by itself.

Needs ``launch`` / ``launch_ros`` (not on PyPI: a ROS install or ``shared/tools/ros2cli.sh``)
and, for the ``ros2 launch`` tests, the ``ros2`` command with this package installed where it
finds it (``scripts/env.sh`` in that venv, or a colcon overlay); skipped otherwise.
"""

import importlib.util
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess

from piezo_force_control.evaluation.bag import bag_topics, is_closed_bag
from piezo_sim.bringup import launch_plan
import pytest

launch = pytest.importorskip('launch')
pytest.importorskip('launch_ros')

LAUNCH_FILE = Path(__file__).resolve().parents[1] / 'launch' / 'force_control.launch.py'
PROBLEMS = re.compile(r'Traceback|FATAL|terminate called|stale|context is invalid')


def load_launch_file():
    spec = importlib.util.spec_from_file_location('force_control_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def actions_for(**arguments):
    """Return the actions the launch file's description gives for these launch arguments."""
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    context = launch.LaunchContext()
    for name, value in arguments.items():
        context.launch_configurations[name] = value
    actions = []
    for entity in load_launch_file().generate_launch_description().entities:
        if isinstance(entity, DeclareLaunchArgument):
            entity.visit(context)  # sets the default of an argument not given
        elif isinstance(entity, OpaqueFunction):
            actions += entity.visit(context)
    return actions


@pytest.mark.parametrize('arguments, plan', [
    ({'duration': '0.3', 'record': 'true', 'bag_path': 'b'},
     {'scenario': 'nominal', 'duration': 0.3, 'bag': 'b'}),
    ({'stage': 'emulator', 'mode': 'pi'},
     {'scenario': 'nominal', 'mode': 'pi', 'stage': 'emulator', 'port': 50000}),
])
def test_the_launch_file_starts_the_plan_and_ends_with_the_stage_process(arguments, plan):
    from launch.actions import ExecuteProcess, RegisterEventHandler
    from launch_ros.actions import Node
    actions = actions_for(**arguments)
    processes = launch_plan.plan(**plan)
    started = [a for a in actions if isinstance(a, ExecuteProcess)]
    nodes = [a.node_executable for a in started if isinstance(a, Node)]
    assert nodes == [p.name for p in processes if p.ros]
    assert len(started) == len(processes)
    handlers = [a for a in actions if isinstance(a, RegisterEventHandler)]
    assert len(handlers) == 1  # the stage process's exit shuts the launch down
    stage = started[[p.name for p in processes].index(launch_plan.stage_process(processes).name)]
    assert handlers[0].event_handler.matches(
        launch.events.process.ProcessExited(action=stage, name='x', cmd=['x'], cwd=None,
                                            env=None, pid=1, returncode=0))


ros2 = pytest.mark.skipif(shutil.which('ros2') is None, reason='no ros2 command')


@ros2
def test_ros2_launch_with_a_duration_ends_by_itself_with_a_closed_complete_bag(tmp_path):
    bag = tmp_path / 'bag'
    run = subprocess.run(['ros2', 'launch', 'piezo_force_control', 'force_control.launch.py',
                          'duration:=0.05', 'record:=true', f'bag_path:={bag}'],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stdout
    assert not PROBLEMS.search(run.stdout), run.stdout
    assert is_closed_bag(bag)
    steps = 500  # 0.05 s at the 10 kHz control rate of the nominal scenario
    counts = bag_topics(bag)
    assert counts['/force'] == counts['/command'] == counts['/estimate_terms'] == steps


@ros2
@pytest.mark.parametrize('options', [[], ['--noninteractive']])
def test_ctrl_c_of_ros2_launch_stops_every_node_cleanly(options):
    # A Ctrl-C reaches every process of the terminal's group; non-interactive, ros2 launch
    # sends each node a SIGINT of its own on top.
    process = subprocess.Popen(['ros2', 'launch', *options, 'piezo_force_control',
                                'force_control.launch.py'], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, start_new_session=True)
    lines = []
    try:
        for line in process.stdout:  # readiness: the plant says lockstep runs
            lines.append(line)
            if 'lockstep starts' in line:
                break
        os.killpg(process.pid, signal.SIGINT)
        rest, _ = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    out = ''.join(lines) + rest
    assert 'lockstep starts' in out
    assert process.returncode == 0, out
    assert not PROBLEMS.search(out), out
    assert len(re.findall(r'process has finished cleanly', out)) == 3, out
