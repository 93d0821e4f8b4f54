"""
Stops: SIGINT ends every node cleanly, however often and whenever it comes; bringup says so.

The nodes are started as ``bringup`` starts them (``processes.start_node``). A run either waits
for the plant's ``lockstep starts`` line (the loop is busy from then on: every node is inside
its callbacks at full rate) and then sends SIGINT, once as ``processes.stop`` does or twice as
a Ctrl-C in a terminal does (the terminal's to the whole process group, then ``bringup``'s to
each node), or sends it at once, while the nodes still start. A clean stop is exit code 0
within the stop timeout and nothing alarming in the output: no traceback, no ``FATAL`` (a
callback that published after the context was shut down under it), no ``terminate called``
(an exception raised inside a callback that the C++ executor runs, which aborts the
process).
"""

import ast
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

from piezo_force_control import params
from piezo_force_control.evaluation.bag import read_trace
from piezo_force_control.supervision.safety import SafetyConfig
from piezo_force_control.supervision.watchdog import watchdog_tick
from piezo_sim.bringup import launch_plan
from piezo_sim.bringup.processes import process_command, start_node, stop
from piezo_sim.bringup.run_result import RUN_STATUS
import pytest

pytest.importorskip('rclpy')
from ros_helpers import Probe  # noqa: E402, I100

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PROBLEMS = re.compile(r'Traceback|FATAL|terminate called|context is invalid|Aborted')
STARTED = 'lockstep starts'
START_TIMEOUT = 120.0  # wall time (s) for the nodes to connect on a loaded machine


def wait_for_line(path: Path, text: str, procs, timeout: float = START_TIMEOUT) -> None:
    """Wait until ``text`` is in the log at ``path``; fail if a process exits first."""
    deadline = time.monotonic() + timeout
    while text not in (path.read_text(errors='replace') if path.is_file() else ''):
        dead = {p.args[-1]: p.returncode for p in procs if p.poll() is not None}
        assert not dead, f'exited before {text!r}: {dead}'
        assert time.monotonic() < deadline, f'no {text!r} in {path} within {timeout:g} s'
        time.sleep(0.02)


def problems(folder: Path) -> dict[str, list[str]]:
    """Return the alarming lines of every log in ``folder``."""
    found = {}
    for log in sorted(folder.glob('*.log')):
        lines = [line for line in log.read_text(errors='replace').splitlines()
                 if PROBLEMS.search(line)]
        if lines:
            found[log.name] = lines
    return found


@pytest.mark.parametrize('cycle', range(4))
def test_the_nodes_stop_cleanly_on_sigint_while_the_loop_runs(tmp_path, cycle):
    processes = launch_plan.plan('nominal', 'proposed', 0.0)  # no end: only SIGINT ends it
    procs = {}
    try:
        for process in processes:
            with open(tmp_path / f'{process.name}.log', 'w', encoding='utf-8') as out:
                procs[process.name] = start_node(process_command(process), out)
        wait_for_line(tmp_path / f'{params.NODE_PLANT}.log', STARTED, procs.values())
        if cycle % 2:  # a Ctrl-C: once from the terminal, then once more from bringup
            for proc in procs.values():
                proc.send_signal(signal.SIGINT)
        codes = stop(procs)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert codes == {name: 0 for name in procs}, problems(tmp_path)
    assert problems(tmp_path) == {}


@pytest.mark.parametrize('cycle', range(3))
def test_a_node_stopped_while_it_starts_leaves_cleanly(tmp_path, cycle):
    # SIGINT right after the start, while the nodes still import: bringup's stop must not be
    # lost (a lost one left the node spinning until SIGKILL, exit code -9).
    procs = {}
    try:
        for process in launch_plan.plan('nominal', 'proposed', 0.0, bag=str(tmp_path / 'bag')):
            with open(tmp_path / f'{process.name}.log', 'w', encoding='utf-8') as out:
                procs[process.name] = start_node(process_command(process), out)
        codes = stop(procs)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert codes == {name: 0 for name in procs}, problems(tmp_path)
    assert problems(tmp_path) == {}


@pytest.mark.parametrize('layout', [(), ('--compose',)], ids=['separate', 'composed'])
def test_ctrl_c_of_bringup_exits_130_and_reports_the_sim_time_the_plant_reached(tmp_path,
                                                                                layout):
    logs = tmp_path / 'logs'
    # The plant starts once the probe listens too (bringup's listener, the controller, the
    # probe): the probe hears the plant's run reports from the first one on. Composed, the
    # observer and the recorder run in the controller's process, which closes the bag.
    command = [sys.executable, '-m', 'piezo_sim.bringup', '--duration', '1000',
               '--log-dir', str(logs), '--bag', str(tmp_path / 'bag'),
               f'--set={params.NODE_PLANT}:end_of_run_subscribers:=3', *layout]
    probe = Probe(record=('command',), run_listener=True)
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        # the loop has run 10 ms of sim time: the controller answered a step that late
        probe.wait(lambda: any(stamp >= 10_000_000 for stamp, _ in probe.records('command')),
                   START_TIMEOUT, 'a command stamped 10 ms')
        seen = max(stamp for stamp, _ in probe.records('command')) * 1e-9
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: bringup and every node get it
        out, _ = proc.communicate(timeout=120)

        def stopped():  # the plant's last report, as this probe heard it
            return [{v.key: v.value for v in status.values}
                    for status in probe.statuses(RUN_STATUS)
                    if {v.key: v.value for v in status.values}['state'] == 'stopped']

        probe.wait(stopped, 20.0, "the plant's report that it stopped")
        reached = float(stopped()[0]['sim_time_s'])
    finally:
        probe.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 128 + signal.SIGINT, out
    summary = out.strip().splitlines()[-1]
    assert reached >= seen  # the plant had sent the step answered (applying it races the stop)
    assert f'stopped by SIGINT after {reached:.4f} s of sim time' in summary
    assert 'ERROR' not in summary
    codes = ast.literal_eval(summary.split('exit codes ', 1)[1])
    processes = ((params.NODE_CONTROLLER, params.NODE_PLANT) if layout else
                 (params.NODE_RECORDER, params.NODE_OBSERVER, params.NODE_CONTROLLER,
                  params.NODE_PLANT))
    assert codes == {name: 0 for name in processes}
    assert not PROBLEMS.search(out), out
    assert problems(logs) == {}
    assert (tmp_path / 'bag' / 'metadata.yaml').is_file()  # the bag survives the stop
    # ... with every step the plant reached up to its stop (the recorder took them)
    trace = read_trace(tmp_path / 'bag')
    assert len(trace) >= 100 and trace.time[-1] >= seen - 1e-9


def test_the_silence_after_the_stage_ended_the_run_is_no_fault(tmp_path):
    # Real time (realtime.yaml): the plant ends after 0.3 s and leaves; the controller stays
    # up. Its periodic report that the force has been silent for longer than the watchdog
    # timeout plus one tick proves the watchdog has judged that silence: it must not say fault.
    processes = launch_plan.plan('nominal', None, 0.3, realtime=True)
    values = params.load_params(params.NODE_CONTROLLER, list(processes[0].files))
    timeout = SafetyConfig.from_params(values).watchdog_timeout
    judged = timeout + watchdog_tick(timeout)
    probe = Probe()
    procs = {}
    try:
        for process in processes:
            with open(tmp_path / f'{process.name}.log', 'w', encoding='utf-8') as out:
                procs[process.name] = start_node(process_command(process), out)
        assert procs[params.NODE_PLANT].wait(START_TIMEOUT) == 0  # it ended the run
        name = f'{params.NODE_CONTROLLER}: safety'

        def silent_long_enough():
            return [s for s in probe.statuses(name) if float(
                {v.key: v.value for v in s.values}.get('age_force_ms', 0)) > judged * 1e3]

        probe.wait(silent_long_enough, 60.0, f'force silent for {judged:g} s')
        report = {v.key: v.value for v in silent_long_enough()[0].values}
        codes = stop(procs)
    finally:
        probe.close()
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert report['fault'] == 'false', report
    assert codes == {name: 0 for name in procs}
    assert problems(tmp_path) == {}
