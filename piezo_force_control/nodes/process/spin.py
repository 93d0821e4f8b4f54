"""
How a node process runs: its executor, the spin and its stop on SIGINT / SIGTERM.

:func:`spin_node` is every node's ``main``; :func:`stop_spin` is the signal handler (a node
that ends the process itself calls it too).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
import os
import signal
import sys

from piezo_force_control.nodes.process.realtime_setup import start_realtime
import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions


def make_executor() -> Executor:
    """
    Return the executor the nodes spin in.

    rclpy's C++ ``EventsExecutor`` (``rclpy.experimental``, in Jazzy's rclpy 7.1) dispatches a
    message for a fraction of the Python ``SingleThreadedExecutor``'s cost, which is what
    bounds the lockstep rate; ``PIEZO_EXECUTOR=single`` selects the classic one.
    """
    if os.environ.get('PIEZO_EXECUTOR', 'events') != 'single':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor()
        except ImportError:
            pass
    return SingleThreadedExecutor()


class _StopFlag:
    """
    The request to end the spin: a plain attribute, safe to set from a signal handler.

    Not a ``threading.Event``: its ``set`` takes a lock, and a second signal whose handler ran
    while the first handler held that lock waited on it for ever (a double Ctrl-C left a
    node hanging until SIGKILL).
    """

    requested = False


_STOP = _StopFlag()
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def stop_spin(*_signal: object) -> None:
    """
    End :func:`spin_node`'s spin after the current callback (its SIGINT/SIGTERM handler).

    Reentrant: it takes no lock, so a handler may interrupt another at any bytecode.
    """
    _STOP.requested = True


def accept_stop_signals() -> None:
    """
    Let SIGINT and SIGTERM in, now that the process handles them (a no-op if never blocked).

    ``bringup`` starts the nodes with both blocked: one sent while a node still imports stays
    pending until this call. Unblocked, Python's ``KeyboardInterrupt`` can land in an
    import's cleanup callback, which swallows it (``Exception ignored in ...``): the node
    then never saw the signal and spun on until it was killed.
    """
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


def ignore_stop_signals() -> None:
    """
    Ignore SIGINT and SIGTERM from now on: the stop is under way.

    A second one is common (a Ctrl-C reaches every process of the terminal's group, then
    ``ros2 launch --noninteractive`` or ``bringup`` sends its own). Ignored, it changes
    nothing, also while the interpreter finalizes, which resets handled signals to SIG_DFL
    (a second SIGINT then killed the process: exit code -2). SIGKILL still ends a hang.
    """
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


def spin_node(factory: Callable[[], Node] | Iterable[Callable[[], Node]],
              args: list[str] | None = None,
              built: Callable[[Executor], None] | None = None) -> int:
    """
    Create, spin and destroy a node (or several in one executor); return an exit code.

    As ros2/examples nodes do, with one difference: SIGINT and SIGTERM do not shut the
    context down from rclpy's signal thread (which raced the callbacks still running:
    ``publisher's context is invalid``) nor raise ``KeyboardInterrupt`` (inside a callback
    that the C++ EventsExecutor runs, that aborts the process); they call :func:`stop_spin`,
    and the spin ends between two callbacks. Then the nodes leave the executor and are
    destroyed (timers, publishers and all), and the context is shut down last, all in this
    thread. A signal that came before (while the process started) is taken once the handler
    is in place (:func:`accept_stop_signals`). A ``ValueError`` from bad parameters at
    start-up is logged and gives exit code 2.
    A node may end the process itself: it sets ``exit_code`` and calls :func:`stop_spin`.
    A node whose ``destroy_node`` raises ``RuntimeError`` gives exit code 1.
    Once the nodes are built, their ``realtime_options`` are applied (:func:`start_realtime`).
    ``factory`` may be a list of factories: the nodes share the process and its one executor
    (``composed``); ``built(executor)`` runs once they all are, before the spin (``composed``
    connects their in-process delivery there).
    """
    factories = [factory] if callable(factory) else list(factory)
    _STOP.requested = False
    for signum in STOP_SIGNALS:
        signal.signal(signum, stop_spin)
    accept_stop_signals()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Node] = []
    executor = None
    code = 0
    try:
        for make in factories:
            nodes.append(make())
        executor = make_executor()
        if built is not None:
            built(executor)
        for node in nodes:
            executor.add_node(node)
        start_realtime(nodes)
        # spin_once with a timeout, not spin(): the flag is looked at between two calls (the
        # context, whose check takes a lock, every 64: one callback per call in lockstep).
        context = rclpy.get_default_context()
        calls = 0
        while not _STOP.requested and (calls % 64 or context.ok()):
            executor.spin_once(timeout_sec=0.1)
            calls += 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as error:
        print(f'[FATAL] {error}', file=sys.stderr)
        code = 2
    finally:
        ignore_stop_signals()
        for node in nodes:
            code = code or int(getattr(node, 'exit_code', 0))
        if os.environ.get('PIEZO_CPU_REPORT'):
            import time
            names = ', '.join(n.get_name() for n in nodes) or '?'
            print(f'[cpu] {names}: {time.process_time():.2f} s', file=sys.stderr)
        # In reverse order of building, a node that ``stops_last`` (bag_recorder) after the
        # others, so that it records what they send while they stop.
        for node in sorted(reversed(nodes), key=lambda n: bool(getattr(n, 'stops_last', False))):
            if executor is not None:
                executor.remove_node(node)
            try:
                node.destroy_node()
            except RuntimeError as error:  # e.g. a bag writer that failed: the bag is closed
                print(f'[FATAL] [{node.get_name()}]: {error}', file=sys.stderr)
                code = code or 1
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
    return code
