"""
The node processes of ``bringup``: their command lines, their start, their stop, the signals.

Every process is started with ``PR_SET_PDEATHSIG`` (Linux): the kernel sends it SIGTERM when
``bringup`` dies, so a node never outlives it, even when ``bringup`` is killed with SIGKILL. A
node's SIGINT and SIGTERM stay blocked until it handles them
(:func:`piezo_force_control.nodes.process.spin.accept_stop_signals`). :func:`stop` ends the nodes
with SIGINT, the recorder last; :class:`stop_on_signals` turns SIGINT and SIGTERM to
``bringup`` into :class:`Stop`, and :class:`signals_deferred` keeps a second one from
abandoning the nodes while they stop.
"""

from __future__ import annotations

from collections.abc import Sequence
import ctypes
import signal
import subprocess
import sys
import threading
import time
from typing import Any

from piezo_force_control import fastdds_profile
from piezo_force_control import params
from piezo_sim.bringup import launch_plan
import yaml

NODES = {name: module for name, module in launch_plan.MODULES.items()
         if name != launch_plan.EMULATOR}
"""Module of each node; the console script of the same name runs the same ``main``."""

COMPOSED_MODULE = 'piezo_force_control.nodes.process.composed'
"""``--compose``: the process that runs the observer and the controller together."""

_PR_SET_PDEATHSIG = 1
try:  # looked up here: the child between fork and exec only calls it
    _PRCTL = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):
    _PRCTL = None  # not Linux: the signal handlers of bringup still stop the nodes


def die_with_parent() -> None:
    """In the child before exec: get SIGTERM when the parent dies (Linux prctl)."""
    if _PRCTL is not None:
        _PRCTL(_PR_SET_PDEATHSIG, signal.SIGTERM)


def _node_child() -> None:
    die_with_parent()
    signal.pthread_sigmask(signal.SIG_BLOCK, (signal.SIGINT, signal.SIGTERM))


def start_node(command: Sequence[str], out=None, env: dict[str, str] | None = None
               ) -> subprocess.Popen:
    """
    Start a node's process as bringup does: it dies with bringup, and a stop signal waits.

    SIGINT and SIGTERM are blocked in the child until the node handles them
    (:func:`piezo_force_control.nodes.process.spin.accept_stop_signals`), so one sent while the
    node still starts is taken then, not lost. ``out``: a file for stdout and stderr. ``env``
    (default ``os.environ``) gets the package's Fast DDS profile unless it names one
    (:func:`piezo_force_control.fastdds_profile.environment`).
    """
    return subprocess.Popen(list(command), stdout=out,
                            stderr=subprocess.STDOUT if out is not None else None,
                            env=fastdds_profile.environment(env), preexec_fn=_node_child)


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


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Stop(Exception):
    """SIGINT or SIGTERM arrived: stop the nodes and leave (the signal's name)."""


def _raise_stop(signum: int, frame: object) -> None:
    raise Stop(signal.Signals(signum).name)


class _handlers:
    """
    While inside: SIGINT and SIGTERM go to ``handler``; the previous handlers after.

    In the main thread only (Python's signal handlers are the main thread's): a run started
    from another thread (``demo``'s parallel runs) leaves them to the main thread.
    """

    handler: Any = None

    def __enter__(self) -> None:
        self._old = ({sig: signal.signal(sig, self.handler) for sig in STOP_SIGNALS}
                     if threading.current_thread() is threading.main_thread() else {})

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)


class stop_on_signals(_handlers):
    """While inside: SIGINT or SIGTERM raises :class:`Stop` (in the main thread)."""

    handler = staticmethod(_raise_stop)


class signals_deferred(_handlers):
    """While stopping the nodes, a second SIGINT / SIGTERM must not abandon them."""

    handler = signal.SIG_IGN
