"""
Start the simulated system as separate processes, run it for a sim duration, stop it.

``bringup`` is the package's stand-in for ``ros2 launch`` where launch is not installed: it
starts the processes of :func:`piezo_sim.bringup.launch_plan.plan`, the list the launch file
(``launch/force_control.launch.py``) starts too: ``plant_sim``, ``disturbance_observer``,
``force_controller`` (and ``bag_recorder`` with ``--bag``), each its own process with the
params files of a scenario (:mod:`piezo_sim.bringup.processes`). The plant ends the run: it
leaves when ``end_time`` is reached (exit code 0; with a recorder once the recorder has every
sample) or when the nodes do not connect within ``startup_timeout`` (exit code 3); then
``bringup`` stops every other node with SIGINT, the recorder last. With ``--compose`` the
observer and the controller (in lockstep with ``--bag`` the recorder too; with ``--excite``
``excite`` and the recorder) run in one process
(:func:`piezo_sim.bringup.launch_plan.composed_nodes`), which destroys the recorder last.

Exit code: 0 when the run reached its end, every node stopped cleanly and no fault latched;
1 otherwise; 130 (SIGINT, Ctrl-C) or 143 (SIGTERM) when it was stopped before its end and
everything stopped cleanly. The summary line says which, and the sim time reached (the
plant's own figure).

Processes: SIGINT or SIGTERM to ``bringup`` stop every node (SIGINT to each, SIGKILL after
the stop timeout) before it exits; a node never outlives ``bringup``, even one killed with
SIGKILL (``PR_SET_PDEATHSIG``).

Faults and the run's state: ``bringup`` runs a node of its own (``bringup``,
:class:`piezo_sim.bringup.monitor.RunMonitor`) that listens to ``/diagnostics`` and
``end_of_run``: a run during which the controller reported a latched fault before the run
ended reports the reason and fails (exit code 1) unless ``--expect-fault``; the sim time
reached is the plant's last report (:mod:`piezo_sim.bringup.run_result`). No log is read.

Stages (``--stage``): ``sim`` (the above), ``emulator`` (``stage_emulator`` + ``stage_bridge``
instead of ``plant_sim``) and ``pi_gcs`` (``stage_bridge`` on a real PI controller at
``--host``/``--port``); both run in real time for ``--duration`` s of wall time from the
first accepted command (:mod:`piezo_sim.bringup.stage_run`).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from piezo_force_control import fastdds_profile
from piezo_force_control import params
from piezo_force_control.laws.chain import MODES
from piezo_force_control.resources import config_path
from piezo_sim.bringup import launch_plan
from piezo_sim.bringup.launch_plan import resolved_mode, STAGES
from piezo_sim.bringup.monitor import LAST_REPORT_TIMEOUT, RunMonitor
from piezo_sim.bringup.processes import (composed_command, NODES, process_command,
                                         signals_deferred, start_node, Stop, stop,
                                         stop_on_signals, typed_overrides)
from piezo_sim.bringup.run_result import Result, RunRecord
from piezo_sim.bringup.scheduling import emulator_args_for, realtime_guard, realtime_overrides
from piezo_sim.bringup.stage_run import run_stage
from piezo_sim.offline.runner import ALL_SCENARIOS, params_files


def run(scenario: str = 'nominal', mode: str | None = 'proposed', duration: float = 2.0,
        extra_files: Sequence[str] = (), bag: str | None = None,
        log_dir: str | None = None, startup_timeout: float = 60.0,
        run_timeout: float | None = None, progress: bool = False,
        overrides: dict[str, Sequence[str]] | None = None, realtime: bool = False,
        expect_fault: bool = False, excite: bool = False, contact: bool = False,
        stage: str = 'sim', host: str | None = None, port: int | None = None,
        emulator_args: Sequence[str] = (), compose: bool = False,
        domain_id: int | None = None) -> Result:
    """
    Run the system once; see the module docstring.

    Parameters
    ----------
    scenario, mode : str
        Paper scenario id and control law (None: what the params files say).
    duration : float
        Sim time to run (s).
    extra_files : sequence of str
        Params files loaded after the scenario's.
    bag : str, optional
        Record a bag there (needs ``bag_recorder``).
    log_dir : str, optional
        Where each node's output goes (``<node>.log``); default: inherited streams.
    startup_timeout, run_timeout : float
        Wall-time limits (s) for lockstep to start and for the whole run.
    progress : bool
        Print progress to stderr.
    overrides : dict, optional
        ``{node: ['name:=value', ...]}`` extra ``-p`` arguments per node.
    realtime : bool
        Real-time mode (``config/realtime.yaml``: 1 kHz wall-clock loop, no sim time).
    expect_fault : bool
        A latched controller fault does not fail the run (it is still reported).
    excite : bool
        Identification run: ``plant_sim`` + ``excite`` (no observer, no controller), with the
        object out of reach (``environment.contact_position`` 1 m) unless ``contact``.
    contact : bool
        With ``excite``: keep the scenario's object (a contact excitation for k, k_e, c_e).
    stage : str
        ``sim`` (``plant_sim``), ``emulator`` or ``pi_gcs``: the latter two run
        :func:`piezo_sim.bringup.stage_run.run_stage` (real time, ``duration`` in wall time).
    host, port, emulator_args
        ``pi_gcs``: the controller's address; ``emulator``: extra ``stage_emulator``
        arguments.
    compose : bool
        Run ``disturbance_observer`` in ``force_controller``'s process, in lockstep with a bag
        ``bag_recorder`` too; with ``excite`` (lockstep, a bag) ``bag_recorder`` in
        ``excite``'s (:func:`piezo_sim.bringup.launch_plan.composed_nodes`;
        :data:`piezo_sim.bringup.processes.COMPOSED_MODULE`: one executor, the per-step
        messages in process; the output goes to the first node's log).
    domain_id : int, optional
        ROS domain of the run's nodes (default: the environment's ``ROS_DOMAIN_ID``), so that
        runs in parallel do not see each other; simulator only.

    """
    if stage != 'sim':
        if domain_id is not None:
            raise ValueError(f'domain_id is for the simulator, not stage {stage!r}')
        if excite:
            raise ValueError(f'excite runs on the simulator only, not on stage {stage!r}')
        return run_stage(stage, scenario, mode, duration, extra_files, bag, log_dir,
                         startup_timeout, run_timeout, progress, overrides, expect_fault,
                         host, port, emulator_args, compose)
    typed = typed_overrides(overrides or {})
    processes = launch_plan.plan(scenario, mode, duration, realtime=realtime, bag=bag,
                                 extra_files=extra_files, startup_timeout=startup_timeout,
                                 excite=excite, contact=contact, compose=compose,
                                 monitor=True, overrides=typed)
    files = list(processes[0].files)
    controller = next((p.parameters for p in processes if p.name == params.NODE_CONTROLLER),
                      {})
    result = Result(expect_fault=expect_fault)
    procs: dict[str, subprocess.Popen] = {}
    monitor: RunMonitor | None = None
    record = RunRecord()
    logs = []
    start = time.monotonic()
    env = None if domain_id is None else dict(os.environ, ROS_DOMAIN_ID=str(int(domain_id)))
    try:
        commands = {p.name: process_command(p) for p in processes}
        together = launch_plan.composed_nodes(compose, bag is not None, realtime, excite)
        if together:  # one process, named after its first node (controller or excite)
            commands[together[0]] = composed_command({n: commands[n] for n in together})
            for name in together[1:]:
                del commands[name]
        for node, command in commands.items():
            out = None
            if log_dir is not None:
                Path(log_dir).mkdir(parents=True, exist_ok=True)
                out = open(Path(log_dir) / f'{node}.log', 'w', encoding='utf-8')
                logs.append(out)
            procs[node] = start_node(command, out, env)
        monitor = RunMonitor(domain_id)  # after the forks (RunMonitor)
        record = monitor.record
        plant = procs[params.NODE_PLANT]
        while plant.poll() is None:
            time.sleep(0.05)
            dead = {n: p.returncode for n, p in procs.items()
                    if n != params.NODE_PLANT and p.poll() is not None}
            if dead:
                result.error = f'node(s) died: {dead}'
                break
            if run_timeout is not None and time.monotonic() - start > run_timeout:
                result.error = f'run did not finish within {run_timeout:g} s'
                break
        record.end()
        if plant.returncode == 3:
            result.error = f'the nodes did not connect within {startup_timeout:g} s'
        elif plant.returncode not in (None, 0):
            result.error = f'plant_sim exited with {plant.returncode}'
        elif plant.returncode == 0:
            result.sim_time = float(duration)
            if params.NODE_CONTROLLER in procs and not monitor.settle():
                result.error = ('force_controller sent no /diagnostics report after the run '
                                'ended: its faults are unknown')
    except Stop as stopped:
        result.stopped = str(stopped)
    finally:
        result.wall_time = time.monotonic() - start
        record.close()
        with signals_deferred():
            result.returncodes = stop(procs)
            if monitor is not None:  # a plant that exited cleanly sent its last report
                monitor.close(LAST_REPORT_TIMEOUT
                              if result.returncodes.get(params.NODE_PLANT) == 0 else 0.0)
        for out in logs:
            out.close()
    if record.sim_time is not None:
        result.sim_time = record.sim_time
    result.faults = list(record.faults)
    if progress:
        label = 'excite' if excite else f'{scenario} / {resolved_mode(files, controller)}'
        print(f'  {label}: {result.sim_time:g} s of sim time in {result.wall_time:.1f} s',
              file=sys.stderr)
    return result


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point of ``bringup``."""
    parser = argparse.ArgumentParser(prog='bringup', description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='nominal', choices=ALL_SCENARIOS)
    parser.add_argument('--mode', default=None, choices=MODES,
                        help='control law (default: proposed; with --realtime or a stage the '
                        'params files\' (realtime.yaml: proposed_discrete))')
    parser.add_argument('--duration', type=float, default=2.0,
                        help='sim time to run (s; on a stage: wall time)')
    parser.add_argument('--params', action='append', default=[], metavar='FILE',
                        help='extra ROS params file, loaded last (repeatable)')
    parser.add_argument('--set', action='append', default=[], metavar='NODE:NAME:=VALUE',
                        help='one parameter of one node, e.g. plant_sim:seed:=3 (repeatable)')
    parser.add_argument('--bag', metavar='PATH', help='record a bag at PATH (bag_recorder)')
    parser.add_argument('--log-dir', metavar='DIR', help="write each node's output there")
    parser.add_argument('--realtime', action='store_true',
                        help='real-time mode (config/realtime.yaml: 1 kHz, no lockstep)')
    parser.add_argument('--timeout', type=float, default=None,
                        help='wall-time limit of the whole run (s)')
    parser.add_argument('--expect-fault', action='store_true',
                        help='a fault latched by the controller does not fail the run')
    parser.add_argument('--excite', action='store_true',
                        help='identification run: plant + excite (free space), see identify')
    parser.add_argument('--contact', action='store_true',
                        help='with --excite: keep the object (a contact excitation)')
    parser.add_argument('--stage', default='sim', choices=STAGES,
                        help='sim: plant_sim; emulator: stage_emulator + stage_bridge; '
                        'pi_gcs: stage_bridge on a PI controller (both real time, '
                        '--duration in wall time from the first command)')
    parser.add_argument('--host', help='--stage pi_gcs: address of the controller')
    parser.add_argument('--port', type=int, help='--stage pi_gcs: its TCP port (50000)')
    parser.add_argument('--realtime-priority', type=int, default=0, metavar='P',
                        help='real time: SCHED_FIFO priority 1-99 of the stage (plant_sim or '
                        'stage_bridge), P-1 for force_controller, P-2 for disturbance_observer '
                        '(parameter realtime_priority; 0: the default policy), with a guard '
                        'that demotes a process holding a core')
    parser.add_argument('--lock-memory', action='store_true',
                        help='real time: the loop\'s nodes lock their memory (lock_memory)')
    parser.add_argument('--gc-freeze', action='store_true',
                        help='real time: the loop\'s nodes freeze the garbage collector after '
                        'start-up (gc_freeze)')
    parser.add_argument('--compose', action='store_true',
                        help='run disturbance_observer in force_controller\'s process (in '
                        'lockstep with --bag bag_recorder too; with --excite --bag: '
                        'bag_recorder in excite\'s)')
    parser.add_argument('--emulator-arg', action='append', default=[], metavar='ARG',
                        help='--stage emulator: one stage_emulator argument, e.g. '
                        '--emulator-arg=--fault=error@1:10 (repeatable)')
    args = parser.parse_args(argv)
    fastdds_profile.use_here()
    if args.stage != 'sim' and args.excite:
        parser.error(f'--excite runs on the simulator only, not with --stage {args.stage}')
    if args.stage != 'pi_gcs' and (args.host or args.port):
        parser.error('--host and --port go with --stage pi_gcs')
    if args.stage != 'emulator' and args.emulator_arg:
        parser.error('--emulator-arg goes with --stage emulator')
    if args.bag and os.path.exists(args.bag):
        parser.error(f'--bag {args.bag} exists; choose a new path')
    if not 0 <= args.realtime_priority <= 99:
        parser.error(f'--realtime-priority {args.realtime_priority}: must be in 0..99')
    if (args.realtime_priority or args.lock_memory or args.gc_freeze) and not (
            args.realtime or args.stage != 'sim'):
        parser.error('--realtime-priority, --lock-memory and --gc-freeze act in real time: '
                     'add --realtime (or a --stage)')
    overrides: dict[str, list[str]] = realtime_overrides(args.realtime_priority,
                                                         args.lock_memory, args.gc_freeze)
    if args.excite:  # plant + excite: only the plant is a loop node
        overrides = {n: a for n, a in overrides.items() if n == params.NODE_PLANT}
    emulator_args = list(args.emulator_arg)
    if args.stage == 'emulator':  # the emulator is the stage: the plant's options
        emulator_args = emulator_args_for(overrides.get(params.NODE_PLANT, [])) + emulator_args
    for item in args.set:
        node, _, assignment = item.partition(':')
        if node not in NODES or ':=' not in assignment:
            parser.error(f'--set {item}: expected NODE:NAME:=VALUE with NODE one of '
                         f'{", ".join(NODES)}')
        overrides.setdefault(node, []).append(assignment)
    realtime = args.realtime or args.stage != 'sim'  # a stage only runs in real time
    mode = args.mode
    log_dir = args.log_dir
    temporary = None
    if log_dir is None:  # the nodes' output stays off the terminal
        temporary = tempfile.TemporaryDirectory(prefix='bringup-')
        log_dir = temporary.name
    with stop_on_signals(), realtime_guard(args.realtime_priority, log_dir):
        result = run(args.scenario, mode, args.duration, args.params, args.bag, log_dir,
                     run_timeout=args.timeout, progress=True, overrides=overrides,
                     realtime=realtime, expect_fault=args.expect_fault,
                     excite=args.excite, contact=args.contact, stage=args.stage,
                     host=args.host, port=args.port, emulator_args=emulator_args,
                     compose=args.compose)
    if mode is not None or args.excite:
        label = mode or 'excite'
    else:  # the law the params files give, as the controller resolves it
        label = resolved_mode(params_files(args.scenario, [
            *([str(config_path('realtime.yaml'))] if realtime else []), *args.params]),
            typed_overrides(overrides).get(params.NODE_CONTROLLER))
    what = 'sim time' if args.stage == 'sim' else f'closed loop on stage {args.stage}'
    print(f'{args.scenario} / {label}: '
          + (f'stopped by {result.stopped} after ' if result.stopped else '')
          + f'{result.sim_time:.4f} s of {what} in {result.wall_time:.1f} s wall; '
          f'exit codes {result.returncodes}'
          + (f'; ERROR: {result.error}' if result.error else ''), file=sys.stderr)
    for reason in result.faults:
        print(f'controller fault latched: {reason}'
              + (' (expected)' if args.expect_fault else ''), file=sys.stderr)
    if temporary is not None:
        temporary.cleanup()
    return result.exit_code


if __name__ == '__main__':
    raise SystemExit(main())
