"""
The processes of one run: which executables, in which order, with which files and parameters.

The one list that ``launch/force_control.launch.py`` (``ros2 launch``) and ``bringup`` (which
starts the same processes where launch is not installed) both build from. ROS-free: a
:class:`Process` holds plain values, which launch_ros passes as parameters and bringup as
``--params-file`` / ``-p`` arguments (:meth:`Process.ros_arguments`).

How a run ends: the stage process (:func:`stage_process`: ``plant_sim``, or ``stage_bridge`` on
a stage) leaves by itself after ``duration`` (exit code 0; 0 s: never); the launch file shuts
everything down when it exits, and the recorder closes its bag on that SIGINT.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from piezo_force_control import params
from piezo_force_control.messages import topics
from piezo_force_control.resources import config_path
from piezo_sim.offline.runner import params_files

STAGES = ('sim', 'emulator', 'pi_gcs')
"""What runs the stage: the simulator, the device emulator or a PI controller."""

EMULATOR = 'stage_emulator'

MODULES = {
    params.NODE_PLANT: 'piezo_sim.plant.node',
    params.NODE_OBSERVER: 'piezo_force_control.nodes.observer_node',
    params.NODE_CONTROLLER: 'piezo_force_control.nodes.controller_node',
    params.NODE_RECORDER: 'piezo_force_control.nodes.recorder_node',
    params.NODE_EXCITE: 'piezo_force_control.nodes.excite_node',
    params.NODE_BRIDGE: 'piezo_force_control.nodes.bridge_node',
    EMULATOR: 'piezo_sim.emulator.cli',
}
"""Module of each executable; the console script of the same name runs the same ``main``."""


@dataclass(frozen=True)
class Process:
    """One process of a run: a node (``ros``) or a plain program (the emulator)."""

    name: str
    """Node name, also the console script (``ros2 run piezo_force_control <name>``)."""
    files: tuple[str, ...] = ()
    """Params files, in load order (a plain program gets them as its own arguments)."""
    parameters: Mapping[str, Any] = field(default_factory=dict)
    """Parameters set on top of the files, applied in this order (later ones win)."""
    arguments: tuple[str, ...] = ()
    """Command-line arguments of a plain program."""
    ros: bool = True

    @property
    def module(self) -> str:
        """Return the module that ``python -m`` runs for this process."""
        return MODULES[self.name]

    def ros_arguments(self) -> list[str]:
        """Return ``--ros-args --params-file F ... -p name:=value ...`` of a node."""
        args = ['--ros-args']
        for path in self.files:
            args += ['--params-file', path]
        for name, value in self.parameters.items():
            args += ['-p', f'{name}:={assignment(value)}']
        return args


def assignment(value: Any) -> str:
    """Return ``value`` as the YAML text of a ``-p name:=value`` argument."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(f"'{v}'" if isinstance(v, str) else assignment(v)
                               for v in value) + ']'
    return str(value)


def resolved_mode(files: Sequence[str], parameters: Mapping[str, Any] | None = None) -> str:
    """
    Return the control law ``force_controller`` runs with these params files and parameters.

    As ROS resolves it: the controller's default, then each file in order (its ``/**`` and
    ``force_controller`` sections), then ``parameters['mode']``.
    """
    mode = (parameters or {}).get('mode')
    return str(params.load_params(params.NODE_CONTROLLER, files,
                                  None if mode is None else {'mode': mode})['mode'])


def truth_is_measured(files: Sequence[str], parameters: Mapping[str, Any]) -> bool:
    """
    Return True when ``plant_sim``'s sensors (params files, then ``parameters``) are exact.

    Its measured force and state are then the truth itself, and the recorder need not take
    them twice (``bag_recorder``'s ``truth_from_measured``).
    """
    from piezo_sim.plant.config import config_from_params
    return config_from_params(params.load_params(params.NODE_PLANT, files,
                                                 parameters)).measures_truth


def stage_bag_topics() -> list[str]:
    """Return what the recorder records on a stage: the system's topics and diagnostics."""
    own = [t.name for t in topics.recorded()  # no simulator ground truth, no /clock
           if not t.name.startswith(topics.GROUND_TRUTH_PREFIX) and t is not topics.CLOCK]
    return own + ['/diagnostics:diagnostic_msgs/msg/DiagnosticArray']


def composed_nodes(compose: bool, record: bool, real_time: bool, excite: bool = False
                   ) -> tuple[str, ...]:
    """
    Return the nodes that ``compose`` runs in one process, in the order they are built.

    The controller first (it reads each sample first), then the observer; in lockstep with a
    bag the recorder too, built after them so that it takes their messages and the samples
    from them by a direct call (:mod:`piezo_force_control.nodes.process.intra_process`). In
    real time the recorder keeps its own process: its writer thread would hold the GIL the
    controller needs within a period. An excitation (no observer, no controller) composes
    ``excite`` with the recorder, in lockstep with a bag only.
    """
    lockstep_bag = (params.NODE_RECORDER,) if record and not real_time else ()
    if not compose or (excite and not lockstep_bag):
        return ()
    if excite:
        return (params.NODE_EXCITE,) + lockstep_bag
    return (params.NODE_CONTROLLER, params.NODE_OBSERVER) + lockstep_bag


def plan(scenario: str = 'nominal', mode: str | None = None, duration: float = 0.0, *,
         stage: str = 'sim', realtime: bool = False, bag: str | None = None,
         extra_files: Sequence[str] = (), startup_timeout: float = 0.0,
         excite: bool = False, contact: bool = False, host: str | None = None,
         port: int | None = None, emulator_args: Sequence[str] = (), compose: bool = False,
         monitor: bool = False,
         overrides: Mapping[str, Mapping[str, Any]] | None = None) -> list[Process]:
    """
    Return the processes of a run, in start order (the stage process last).

    Parameters
    ----------
    scenario : str
        Scenario id (``config/scenarios/<id>.yaml``).
    mode : str, optional
        Control law; None: what the params files say (``proposed``; on a stage or in real
        time ``config/realtime.yaml``'s).
    duration : float
        Sim time (s) after which ``plant_sim`` ends the run, on a stage wall time after which
        ``stage_bridge`` does; 0: until stopped.
    stage : str
        ``sim`` (``plant_sim``), ``emulator`` (``stage_emulator`` + ``stage_bridge``) or
        ``pi_gcs`` (``stage_bridge`` on a PI controller at ``host``:``port``).
    realtime : bool
        The simulator in real time (``config/realtime.yaml``, system time); a stage always is.
    bag : str, optional
        Also run ``bag_recorder`` into this folder; the stage waits for it.
    extra_files : sequence of str
        Params files loaded after the scenario's.
    startup_timeout : float
        ``plant_sim`` gives up with exit code 3 when the nodes have not connected after this
        wall time (s; 0: waits).
    excite, contact : bool
        Identification run: ``plant_sim`` + ``excite`` (no observer, no controller), with the
        object out of reach unless ``contact``.
    host, port : optional
        ``pi_gcs``: the controller's address; ``emulator``: its GCS port (0: any free one).
    emulator_args : sequence of str
        Extra ``stage_emulator`` arguments.
    compose : bool
        The observer and the controller (in lockstep with a bag the recorder too:
        :func:`composed_nodes`) run in one process that takes each sample once for all
        (``piezo_force_control.nodes.process.composed``): ``plant_sim`` or ``stage_bridge``
        waits for one subscriber of each sensor topic for that process. The plan still
        lists every node.
    monitor : bool
        ``bringup``'s own node listens (:class:`piezo_sim.bringup.monitor.RunMonitor`):
        ``plant_sim`` starts the run once it is there too (``end_of_run_subscribers``), so
        that it hears the run's state from the first report to the last.
    overrides : mapping, optional
        ``{node: {name: value}}``, applied after the plan's own parameters (nodes that are
        not part of this run are left out).

    """
    if stage not in STAGES:
        raise ValueError(f'stage = {stage!r} must be one of {", ".join(STAGES)}')
    if excite and stage != 'sim':
        raise ValueError(f'excite runs on the simulator only, not on stage {stage!r}')
    on_stage = stage != 'sim'
    real_time = realtime or on_stage
    files = tuple(params_files(scenario, [
        *([str(config_path('realtime.yaml'))] if real_time else []), *extra_files]))
    record = bag is not None
    together = composed_nodes(compose, record, real_time, excite)
    # The subscribers of each sensor topic the stage waits for: one per process that reads it.
    readers = (1 if excite or together else 2) + (record and params.NODE_RECORDER not in together)
    nodes: dict[str, dict[str, Any]] = {}
    if record:
        # Ready once the controller's setpoint is noted; an excitation has no controller.
        nodes[params.NODE_RECORDER] = {'bag_path': bag, 'scenario': scenario,
                                       'wait_for_controller': not excite}
        if on_stage:
            nodes[params.NODE_RECORDER]['topics'] = stage_bag_topics()
    if excite:  # the plant reads command, and the recorder in its own process
        nodes[params.NODE_EXCITE] = {
            'excite.command_subscribers': 1 + (record and params.NODE_RECORDER not in together)}
    else:
        nodes[params.NODE_OBSERVER] = {}
        nodes[params.NODE_CONTROLLER] = {} if mode is None else {'mode': mode}
    if on_stage:
        bridge = {'driver': 'pi_gcs', 'startup_subscribers': readers,
                  'wait_for_recorder': bool(record), 'duration': float(duration)}
        if stage == 'emulator':
            bridge['host'] = '127.0.0.1'
        elif host is not None:
            bridge['host'] = host
        if port is not None:
            bridge['port'] = int(port)
        nodes[params.NODE_BRIDGE] = bridge
    else:
        plant = {'end_time': float(duration), 'exit_at_end': True,
                 'startup_timeout': float(startup_timeout),
                 'startup_subscribers': readers}
        if monitor:  # bringup's monitor, and the controller's watchdog
            plant['end_of_run_subscribers'] = 1 + (not excite)
        if record:
            # Lockstep waits for the recorder at every step (flow control), real time only for
            # it to be ready: a real-time loop cannot wait, but its bag must have the first
            # sample.
            plant['wait_for_recorder'] = True
            if not realtime:
                plant['recorder_window'] = 40
        if excite and not contact:
            plant['environment.contact_position'] = 1.0
        nodes[params.NODE_PLANT] = plant
    if excite and record:
        nodes[params.NODE_RECORDER].update(scenario='excite', controller='excite')
    for node, values in (overrides or {}).items():
        if node in nodes:  # not of this run (e.g. stage_bridge's options in a simulation)
            nodes[node].update(values)
    if record and not on_stage and truth_is_measured(files, nodes[params.NODE_PLANT]):
        nodes[params.NODE_RECORDER].setdefault('truth_from_measured', True)
    if record and not excite:  # the recorder notes the law the params files give
        nodes[params.NODE_RECORDER].setdefault(
            'controller', resolved_mode(files, nodes[params.NODE_CONTROLLER]))
    processes = []
    if stage == 'emulator':
        arguments = ['--host', '127.0.0.1', '--port', str(0 if port is None else int(port)),
                     '--rdt-port', '-1']
        for path in files:
            arguments += ['--params', path]
        processes.append(Process(EMULATOR, arguments=(*arguments, *emulator_args), ros=False))
    use_sim_time = not real_time
    for name in (params.NODE_RECORDER, params.NODE_OBSERVER, params.NODE_CONTROLLER,
                 params.NODE_EXCITE, params.NODE_PLANT, params.NODE_BRIDGE):
        if name in nodes:
            processes.append(Process(name, files, {'use_sim_time': use_sim_time,
                                                   **nodes[name]}))
    return processes


def stage_process(processes: Sequence[Process]) -> Process:
    """Return the process that ends the run: ``plant_sim`` or ``stage_bridge``."""
    return next(p for p in processes if p.name in (params.NODE_PLANT, params.NODE_BRIDGE))
