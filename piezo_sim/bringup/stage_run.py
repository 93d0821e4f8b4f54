"""
``bringup --stage emulator|pi_gcs``: the control loop on a stage through ``stage_bridge``.

Processes, each started like ``bringup``'s nodes (``PR_SET_PDEATHSIG``, one log per process
in the log folder): ``stage_emulator`` (stage ``emulator`` only: the scenario's plant in real
time behind a GCS server on a free loopback port, which its ready line names),
``bag_recorder`` (with a bag; it also records ``/diagnostics``), ``disturbance_observer``,
``force_controller`` and ``stage_bridge`` (driver ``pi_gcs``, pointed at the emulator or at
``host``/``port``); with ``compose`` the observer and the controller share one process
(:data:`piezo_sim.bringup.processes.COMPOSED_MODULE`), as with the simulator. A stage runs in
real time: ``config/realtime.yaml`` is loaded after the
scenario's files, before the extra ones. The bridge waits until the nodes subscribed.

The run's clock starts when the bridge reports on ``/diagnostics`` that the loop closed
(``loop_closed``: it accepted the first command other than the safe voltage; the controller
controls, every input of it arrived), as ``bringup``'s node
(:class:`piezo_sim.bringup.monitor.RunMonitor`) hears it; after ``duration`` s of wall time
``bringup`` ends the run: the bridge is stopped first (it commands the safe voltage), then the
observer, the controller and the emulator, the recorder last. Faults the controller reported
latched before the end fail the run, as with the simulator.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

from piezo_force_control import params
from piezo_sim.bringup import launch_plan
from piezo_sim.bringup.monitor import RunMonitor
from piezo_sim.bringup.processes import (composed_command, die_with_parent, process_command,
                                         signals_deferred, start_node, Stop, stop,
                                         typed_overrides)
from piezo_sim.bringup.run_result import Result

EMULATOR = launch_plan.EMULATOR
_READY = re.compile(r'stage_emulator ready: gcs (\S+):(\d+)')


def _wait_for_ready(path: Path, proc: subprocess.Popen, timeout: float) -> re.Match[str] | None:
    """Return the emulator's ready line (its GCS address) in its output; None on exit/timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        match = _READY.search(path.read_text(encoding='utf-8', errors='replace'))
        if match is not None or proc.poll() is not None:
            return match
        time.sleep(0.02)
    return None


def run_stage(stage: str, scenario: str = 'nominal', mode: str | None = None,
              duration: float = 2.0, extra_files: Sequence[str] = (), bag: str | None = None,
              log_dir: str | None = None, startup_timeout: float = 60.0,
              run_timeout: float | None = None, progress: bool = False,
              overrides: dict[str, Sequence[str]] | None = None, expect_fault: bool = False,
              host: str | None = None, port: int | None = None,
              emulator_args: Sequence[str] = (), compose: bool = False) -> Result:
    """
    Run the loop on ``stage`` (``emulator`` or ``pi_gcs``) once; see the module docstring.

    Parameters
    ----------
    stage : str
        ``emulator`` (start ``stage_emulator``) or ``pi_gcs`` (a real controller).
    scenario, mode, extra_files, bag, overrides, expect_fault, progress
        As :func:`piezo_sim.bringup.cli.run`.
    duration : float
        Wall time (s) to run from the first accepted command on.
    log_dir : str, optional
        Where each process's output goes (default: a temporary folder, removed after).
    startup_timeout : float
        Wall time (s) for the emulator to listen and for the loop to close.
    run_timeout : float, optional
        Wall-time limit (s) of the whole run.
    host, port : str, int, optional
        ``pi_gcs``: the controller's address (default: what the params files say).
    emulator_args : sequence of str
        Extra ``stage_emulator`` arguments, e.g. ``--fault=error@0.5:10``.
    compose : bool
        Run ``disturbance_observer`` in ``force_controller``'s process (its output goes to
        the controller's log).

    """
    stages = launch_plan.STAGES[1:]
    if stage not in stages:
        raise ValueError(f'stage = {stage!r} must be one of {", ".join(stages)}')
    temporary = None
    if log_dir is None:  # the emulator's output names its port
        temporary = tempfile.TemporaryDirectory(prefix='bringup-stage-')
        log_dir = temporary.name
    logs_path = Path(log_dir)
    logs_path.mkdir(parents=True, exist_ok=True)
    # duration 0: the run is timed here, from the moment the loop closes
    processes = {p.name: p for p in launch_plan.plan(
        scenario, mode, 0.0, stage=stage, bag=bag, extra_files=extra_files, host=host,
        port=port, emulator_args=emulator_args, compose=compose,
        overrides=typed_overrides(overrides or {}))}
    controller = processes[params.NODE_CONTROLLER]
    files = list(controller.files)
    result = Result(expect_fault=expect_fault)
    procs: dict[str, subprocess.Popen] = {}
    monitor: RunMonitor | None = None
    outs = []
    closed = None  # monotonic time (s) at which the loop closed
    start = time.monotonic()

    def launch(process: launch_plan.Process, command: list[str] | None = None
               ) -> subprocess.Popen:
        out = open(logs_path / f'{process.name}.log', 'w', encoding='utf-8')
        outs.append(out)
        command = command or process_command(process)
        env = dict(os.environ, PYTHONUNBUFFERED='1')
        procs[process.name] = (start_node(command, out, env) if process.ros else
                               subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT,
                                                env=env, preexec_fn=die_with_parent))
        return procs[process.name]

    try:
        if stage == 'emulator':
            emulator = launch(processes.pop(EMULATOR))
            ready = _wait_for_ready(logs_path / f'{EMULATOR}.log', emulator, startup_timeout)
            if ready is None:
                raise _Failed(f'{EMULATOR} did not get ready within {startup_timeout:g} s '
                              f'(exit code {emulator.poll()})')
            bridge = processes[params.NODE_BRIDGE]
            processes[params.NODE_BRIDGE] = replace(bridge, parameters={
                **bridge.parameters, 'host': ready.group(1), 'port': int(ready.group(2))})
        if compose:  # the controller first: it reads each sample first (composed)
            observer = processes.pop(params.NODE_OBSERVER)
            launch(processes.pop(params.NODE_CONTROLLER), composed_command(
                {p.name: process_command(p) for p in (controller, observer)}))
        for process in processes.values():
            launch(process)
        monitor = RunMonitor()  # after the forks (RunMonitor)
        bridge = procs[params.NODE_BRIDGE]
        deadline = time.monotonic() + startup_timeout
        while not monitor.record.loop_closed:
            if bridge.poll() is not None:
                raise _Failed(f'{params.NODE_BRIDGE} exited with {bridge.returncode}')
            if time.monotonic() > deadline:
                raise _Failed(f'the loop did not close within {startup_timeout:g} s')
            time.sleep(0.02)
        closed = time.monotonic()
        while time.monotonic() - closed < duration:
            time.sleep(0.02)
            dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
            if dead:
                raise _Failed(f'process(es) died: {dead}')
            if run_timeout is not None and time.monotonic() - start > run_timeout:
                raise _Failed(f'run did not finish within {run_timeout:g} s')
        monitor.record.close()
        result.sim_time = float(duration)
        if progress:
            label = launch_plan.resolved_mode(files, controller.parameters)
            print(f'  {stage} {scenario} / {label}: {duration:g} s closed loop in '
                  f'{time.monotonic() - start:.1f} s', file=sys.stderr)
    except _Failed as failed:
        result.error = str(failed)
    except Stop as stopped:
        if monitor is not None:
            monitor.record.close()
        result.stopped = str(stopped)
        if closed is not None:
            result.sim_time = time.monotonic() - closed
    finally:
        result.wall_time = time.monotonic() - start
        with signals_deferred():
            result.returncodes = _stop(procs)
            if monitor is not None:
                result.faults = list(monitor.close().faults)
        for out in outs:
            out.close()
    if temporary is not None:
        temporary.cleanup()
    return result


class _Failed(Exception):
    """The run cannot go on: the reason."""


def _stop(procs: dict[str, subprocess.Popen]) -> dict[str, int | None]:
    """Stop the bridge first (safe voltage), then the nodes and the emulator, the recorder last."""
    codes = {}
    first = {n: p for n, p in procs.items() if n == params.NODE_BRIDGE}
    codes.update(stop(first))
    codes.update(stop({n: p for n, p in procs.items() if n not in first}))
    return codes
