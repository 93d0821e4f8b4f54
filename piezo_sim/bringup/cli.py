"""
Start the simulated system as separate processes, run it for a sim duration, stop it.

``bringup`` is the package's stand-in for ``ros2 launch`` where launch is not installed: it
starts the processes of :func:`piezo_sim.bringup.launch_plan.plan`, the list the launch file
(``launch/force_control.launch.py``) starts too: ``plant_sim``, ``disturbance_observer``,
``force_controller`` (and ``bag_recorder`` with ``--bag``), each its own process with the
params files of a scenario. The plant ends the run: it leaves when ``end_time`` is reached
(exit code 0; with a recorder once the recorder has every sample) or when the nodes do not
connect within ``startup_timeout`` (exit code 3); then ``bringup`` stops every other node with
SIGINT, the recorder last.

Exit code: 0 when the run reached its end, every node stopped cleanly and no fault latched;
1 otherwise; 130 (SIGINT, Ctrl-C) or 143 (SIGTERM) when it was stopped before its end and
everything stopped cleanly. The summary line says which, and the sim time reached (the
plant's own figure).

Processes: SIGINT or SIGTERM to ``bringup`` stop every node (SIGINT to each, SIGKILL after
the stop timeout) before it exits; a node never outlives ``bringup``, even one killed with
SIGKILL: each node is started with ``PR_SET_PDEATHSIG`` (Linux), so the kernel sends it SIGTERM
when ``bringup`` dies.

Faults: the controller's log is read at the end; a run during which it latched a fault
reports the reason and fails (exit code 1) unless ``--expect-fault``.

Stages (``--stage``): ``sim`` (the above), ``emulator`` (``stage_emulator`` + ``stage_bridge``
instead of ``plant_sim``) and ``pi_gcs`` (``stage_bridge`` on a real PI controller at
``--host``/``--port``); both run in real time for ``--duration`` s of wall time from the
first accepted command (:mod:`piezo_sim.bringup.stage_run`).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import ctypes
from dataclasses import dataclass, field
import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time
from typing import Any

from piezo_force_control import params
from piezo_force_control.laws.chain import MODES
from piezo_force_control.loop.guard import FAULT_MARK
from piezo_force_control.resources import config_path
from piezo_sim.bringup import launch_plan
from piezo_sim.bringup.launch_plan import resolved_mode
from piezo_sim.offline.runner import ALL_SCENARIOS, params_files
from piezo_sim.plant.simulator import RUN_TIME_MARK
import yaml

NODES = {name: module for name, module in launch_plan.MODULES.items()
         if name != launch_plan.EMULATOR}
"""Module of each node; the console script of the same name runs the same ``main``."""

STAGES = launch_plan.STAGES

REALTIME_NODES = (params.NODE_PLANT, params.NODE_OBSERVER, params.NODE_CONTROLLER,
                  params.NODE_BRIDGE)
"""The loop's nodes, which take ``realtime_priority``, ``lock_memory`` and ``gc_freeze``."""

COMPOSED_MODULE = 'piezo_force_control.nodes.composed'
"""``--compose``: the process that runs the observer and the controller together."""


RANK = {params.NODE_PLANT: 0, params.NODE_BRIDGE: 0, params.NODE_CONTROLLER: 1,
        params.NODE_OBSERVER: 2}
"""``--realtime-priority P``: node n runs at ``P - RANK[n]`` (at least 1), the critical path first.

The stage (its clock) above the controller (the answer) above the observer (off the critical
path): at one priority for all, ``SCHED_FIFO`` threads of equal priority do not preempt one
another, and the observer and the controller ended up holding a core each (demoted by the
guard in every run of ``benchmarks/bench_latency.py``, configuration ``fifo``).
"""


def realtime_overrides(priority: int = 0, lock_memory: bool = False,
                       gc_freeze: bool = False) -> dict[str, list[str]]:
    """Return the ``-p`` assignments of the loop's nodes for the real-time scheduling options."""
    extra = (['lock_memory:=true'] if lock_memory else []) + (
        ['gc_freeze:=true'] if gc_freeze else [])
    if not (priority or extra):
        return {}
    return {node: ([f'realtime_priority:={max(1, int(priority) - RANK[node])}'] if priority
                   else []) + extra for node in REALTIME_NODES}


def emulator_args_for(plant_assignments: Sequence[str]) -> list[str]:
    """Return the ``stage_emulator`` arguments of the plant's real-time ``-p`` assignments."""
    found = dict(a.split(':=', 1) for a in plant_assignments if ':=' in a)
    return ([f'--realtime-priority={found["realtime_priority"]}']
            if 'realtime_priority' in found else []) + (
        ['--gc-freeze'] if found.get('gc_freeze') == 'true' else [])


class realtime_guard:
    """
    While a run with ``SCHED_FIFO`` nodes goes on: a guard process over this process's children.

    ``python -m piezo_force_control.loop.realtime``
    (:class:`piezo_force_control.loop.realtime.Guard`) at a priority one above the loop's puts a
    child that holds a core back under ``SCHED_OTHER``; its lines go to
    ``<log_dir>/realtime_guard.log`` (or stderr). Nothing is started for priority 0.
    """

    def __init__(self, priority: int, log_dir: str | None = None) -> None:
        self.priority = int(priority)
        self.log_dir = log_dir
        self._proc: subprocess.Popen | None = None
        self._out = None

    def __enter__(self) -> 'realtime_guard':
        if self.priority:
            if self.log_dir is not None:
                Path(self.log_dir).mkdir(parents=True, exist_ok=True)
                self._out = open(Path(self.log_dir) / 'realtime_guard.log', 'w',
                                 encoding='utf-8')
            self._proc = subprocess.Popen(
                [sys.executable, '-m', 'piezo_force_control.loop.realtime',
                 str(min(99, self.priority + 1)), str(os.getpid())],
                stdout=self._out, stderr=subprocess.STDOUT if self._out else None,
                preexec_fn=_die_with_parent)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._proc is not None:
            self._proc.terminate()
            self._proc.wait()
        if self._out is not None:
            self._out.close()


@dataclass
class Result:
    """What a bringup run did."""

    returncodes: dict[str, int | None] = field(default_factory=dict)
    sim_time: float = 0.0
    wall_time: float = 0.0
    error: str = ''
    faults: list[str] = field(default_factory=list)
    expect_fault: bool = False
    stopped: str = ''
    """The signal (``SIGINT``, ``SIGTERM``) that stopped the run before its end, if one did."""

    @property
    def ok(self) -> bool:
        """Return True when no error, every node stopped cleanly and no fault latched."""
        return (not self.error and all(code == 0 for code in self.returncodes.values())
                and (self.expect_fault or not self.faults))

    @property
    def exit_code(self) -> int:
        """Return ``bringup``'s exit code: 0, 1 (not ok), 128 + signal (stopped early, ok)."""
        if not self.ok:
            return 1
        return 128 + signal.Signals[self.stopped] if self.stopped else 0


_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM when the parent dies (Linux prctl)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass  # not Linux: the signal handlers of run() still stop the nodes


def start_node(command: Sequence[str], out=None, env: dict[str, str] | None = None
               ) -> subprocess.Popen:
    """
    Start a node's process as bringup does: it dies with bringup, and a stop signal waits.

    SIGINT and SIGTERM are blocked in the child until the node handles them
    (:func:`piezo_force_control.nodes.common.accept_stop_signals`), so one sent while the
    node still starts is taken then, not lost. ``out``: a file for stdout and stderr.
    """
    return subprocess.Popen(list(command), stdout=out,
                            stderr=subprocess.STDOUT if out is not None else None,
                            env=os.environ.copy() if env is None else env,
                            preexec_fn=_node_child)


def _node_child() -> None:
    _die_with_parent()
    signal.pthread_sigmask(signal.SIG_BLOCK, (signal.SIGINT, signal.SIGTERM))


class Stop(Exception):
    """SIGINT or SIGTERM arrived: stop the nodes and leave."""


def _raise_stop(signum: int, frame: object) -> None:
    raise Stop(signal.Signals(signum).name)


def latched_faults(log_text: str, before: float = math.inf) -> list[str]:
    """
    Return the reasons of the faults the controller's log says latched before ``before``.

    ``before`` is a system time (s), compared with the ROS log stamp of each line: in real
    time the controller's watchdog rightly finds the samples stale once the plant has ended
    the run, which is no fault of the run.
    """
    reasons = []
    for line in log_text.splitlines():
        if FAULT_MARK not in line:
            continue
        stamp = re.search(r'\[(\d+\.\d+)\]', line)
        if stamp is None or float(stamp.group(1)) < before:
            reasons.append(line.split(FAULT_MARK, 1)[1].split('; commanding')[0])
    return reasons


def _end_of_run(plant_log: Path) -> float:
    """Return the log stamp (s) of the plant's end-of-run line, or inf."""
    if not plant_log.is_file():
        return math.inf
    for line in plant_log.read_text(encoding='utf-8', errors='replace').splitlines():
        if 'end_time' in line or 'real-time:' in line:
            stamp = re.search(r'\[(\d+\.\d+)\]', line)
            if stamp is not None:
                return float(stamp.group(1))
    return math.inf


def node_command(node: str, files: Sequence[str], extra: Sequence[str] = ()) -> list[str]:
    """Return the command line that starts ``node`` with params files and ``-p`` arguments."""
    command = [sys.executable, '-m', NODES[node], '--ros-args']
    for path in files:
        command += ['--params-file', str(path)]
    for assignment in extra:
        command += ['-p', assignment]
    return command


def process_command(process: launch_plan.Process) -> list[str]:
    """Return the command line that starts a process of :func:`launch_plan.plan`."""
    own = process.ros_arguments() if process.ros else list(process.arguments)
    return [sys.executable, '-m', process.module, *own]


def typed_overrides(overrides: dict[str, Sequence[str]]) -> dict[str, dict[str, Any]]:
    """Return ``{node: ['name:=value', ...]}`` as ``{node: {name: value}}`` (YAML, as ROS)."""
    typed: dict[str, dict[str, Any]] = {}
    for node, assignments in overrides.items():
        for item in assignments:
            name, _, text = item.partition(':=')
            try:
                value = yaml.safe_load(text)
            except yaml.YAMLError:
                value = text
            typed.setdefault(node, {})[name] = text if value is None else value
    return typed


def composed_command(commands: dict[str, list[str]]) -> list[str]:
    """
    Return the command line of one process running several nodes (:data:`COMPOSED_MODULE`).

    ``commands`` are the nodes' own command lines (:func:`node_command`); each node keeps
    its ``--ros-args`` (params files, ``-p``), given after ``--node NAME``.
    """
    command = [sys.executable, '-m', COMPOSED_MODULE]
    for node, own in commands.items():
        command += ['--node', node, *own[own.index('--ros-args'):]]
    return command


def run(scenario: str = 'nominal', mode: str | None = 'proposed', duration: float = 2.0,
        extra_files: Sequence[str] = (), bag: str | None = None,
        log_dir: str | None = None, startup_timeout: float = 60.0,
        run_timeout: float | None = None, progress: bool = False,
        overrides: dict[str, Sequence[str]] | None = None, realtime: bool = False,
        expect_fault: bool = False, excite: bool = False, contact: bool = False,
        stage: str = 'sim', host: str | None = None, port: int | None = None,
        emulator_args: Sequence[str] = (), compose: bool = False) -> Result:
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
        Run ``disturbance_observer`` in ``force_controller``'s process (:data:`COMPOSED_MODULE`:
        two nodes, one executor; its output goes to the controller's log); simulator only.

    """
    if stage != 'sim':
        if compose:
            raise ValueError(f'compose runs on the simulator only, not on stage {stage!r}')
        if excite:
            raise ValueError(f'excite runs on the simulator only, not on stage {stage!r}')
        from piezo_sim.bringup.stage_run import run_stage
        return run_stage(stage, scenario, mode, duration, extra_files, bag, log_dir,
                         startup_timeout, run_timeout, progress, overrides, expect_fault,
                         host, port, emulator_args)
    processes = launch_plan.plan(scenario, mode, duration, realtime=realtime, bag=bag,
                                 extra_files=extra_files, startup_timeout=startup_timeout,
                                 excite=excite, contact=contact,
                                 overrides=typed_overrides(overrides or {}))
    files = list(processes[0].files)
    controller = next((p.parameters for p in processes if p.name == params.NODE_CONTROLLER),
                      {})
    result = Result(expect_fault=expect_fault)
    procs: dict[str, subprocess.Popen] = {}
    ended = math.inf  # system time (s) at which the plant ended the run
    logs = []
    start = time.monotonic()
    try:
        commands = {p.name: process_command(p) for p in processes}
        if compose and params.NODE_OBSERVER in commands:
            commands[params.NODE_CONTROLLER] = composed_command(
                {n: commands[n] for n in (params.NODE_OBSERVER, params.NODE_CONTROLLER)})
            del commands[params.NODE_OBSERVER]
        for node, command in commands.items():
            out = None
            if log_dir is not None:
                Path(log_dir).mkdir(parents=True, exist_ok=True)
                out = open(Path(log_dir) / f'{node}.log', 'w', encoding='utf-8')
                logs.append(out)
            procs[node] = start_node(command, out)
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
        ended = time.time()
        if plant.returncode == 3:
            result.error = f'the nodes did not connect within {startup_timeout:g} s'
        elif plant.returncode not in (None, 0):
            result.error = f'plant_sim exited with {plant.returncode}'
        elif plant.returncode == 0:
            result.sim_time = float(duration)
    except Stop as stopped:
        ended = time.time()
        result.stopped = str(stopped)
    finally:
        result.wall_time = time.monotonic() - start
        with _signals_deferred():
            result.returncodes = stop(procs)
        for out in logs:
            out.close()
    if log_dir is not None:
        plant_log = Path(log_dir) / f'{params.NODE_PLANT}.log'
        result.sim_time = _run_time(plant_log, result.sim_time)
        log = Path(log_dir) / f'{params.NODE_CONTROLLER}.log'
        ended = min(ended, _end_of_run(plant_log))
        if log.is_file():
            result.faults = latched_faults(log.read_text(encoding='utf-8', errors='replace'),
                                           ended)
    if progress:
        label = 'excite' if excite else f'{scenario} / {resolved_mode(files, controller)}'
        print(f'  {label}: {result.sim_time:g} s of sim time in {result.wall_time:.1f} s',
              file=sys.stderr)
    return result


def _run_time(plant_log: Path, default: float) -> float:
    """Return the sim time (s) the plant says it reached when it stopped, else ``default``."""
    if plant_log.is_file():
        found = re.findall(re.escape(RUN_TIME_MARK) + r' ([0-9.]+) s',
                           plant_log.read_text(encoding='utf-8', errors='replace'))
        if found:
            return float(found[-1])
    return default


class _signals_deferred:
    """While stopping the nodes, a second SIGINT / SIGTERM must not abandon them."""

    def __enter__(self) -> None:
        self._old = {sig: signal.signal(sig, signal.SIG_IGN)
                     for sig in (signal.SIGINT, signal.SIGTERM)}

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)


def stop(procs: dict[str, subprocess.Popen], timeout: float = 15.0) -> dict[str, int | None]:
    """
    Stop the nodes with SIGINT, the recorder last; SIGKILL what hangs; return exit codes.

    A process killed after ``timeout`` seconds reports -9 even if it then exits with 0.
    """
    codes: dict[str, int | None] = {}
    others = [name for name in procs if name != params.NODE_RECORDER]
    last = [name for name in procs if name == params.NODE_RECORDER]
    for group in (others, last):
        for name in group:
            if procs[name].poll() is None:
                procs[name].send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout
        for name in group:
            try:
                codes[name] = procs[name].wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                procs[name].kill()
                procs[name].wait()
                codes[name] = -9
    return codes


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
                        help='run disturbance_observer in force_controller\'s process (sim)')
    parser.add_argument('--emulator-arg', action='append', default=[], metavar='ARG',
                        help='--stage emulator: one stage_emulator argument, e.g. '
                        '--emulator-arg=--fault=error@1:10 (repeatable)')
    args = parser.parse_args(argv)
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
    if args.compose and args.stage != 'sim':
        parser.error('--compose runs on the simulator only (--stage sim)')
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
    if log_dir is None:  # the controller's log tells whether a fault latched
        import tempfile
        temporary = tempfile.TemporaryDirectory(prefix='bringup-')
        log_dir = temporary.name
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _raise_stop)
    try:
        with realtime_guard(args.realtime_priority, log_dir):
            result = run(args.scenario, mode, args.duration, args.params, args.bag, log_dir,
                         run_timeout=args.timeout, progress=True, overrides=overrides,
                         realtime=realtime, expect_fault=args.expect_fault,
                         excite=args.excite, contact=args.contact, stage=args.stage,
                         host=args.host, port=args.port, emulator_args=emulator_args,
                         compose=args.compose)
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_DFL)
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
