"""
Several nodes of the package in one process and one executor (``bringup --compose``).

    python -m piezo_force_control.nodes.process.composed \
        --node force_controller --ros-args ... --node disturbance_observer --ros-args ...

Each ``--node NAME`` is followed by that node's own ROS arguments (params files, ``-p``): the
nodes keep their names, parameters, services and topics (everything is still published, so a
bag records the same), but share one process, one executor (:func:`.spin.make_executor`)
and one real-time setup (:func:`.realtime_setup.start_realtime`: the highest
``realtime_priority`` of the nodes). Their per-step messages go in process
(:mod:`.intra_process`): the samples are taken once for all the nodes, and the command and
the estimate terms reach the other nodes by a direct call (and the middleware for every
other reader). The nodes are built in the order named, and the first reads a sample first:
``bringup --compose`` names the controller first, so that the command leaves before the
observer's work, and in lockstep with a bag ``bag_recorder`` last, so that it takes the
per-step topics from the nodes before it (bringup's ``composed_nodes`` says which); it is
also destroyed last. ``excite`` composes with ``bag_recorder`` the same way. Exit
codes as :func:`.spin.spin_node`.
"""

from __future__ import annotations

from collections.abc import Callable
import functools
import sys

from rclpy.node import Node


def _node_classes() -> dict[str, Callable[..., Node]]:
    from piezo_force_control import params
    from piezo_force_control.nodes.controller_node import ForceControllerNode
    from piezo_force_control.nodes.excite_node import ExciteNode
    from piezo_force_control.nodes.observer_node import DisturbanceObserverNode
    from piezo_force_control.nodes.recorder_node import BagRecorder
    return {params.NODE_OBSERVER: DisturbanceObserverNode,
            params.NODE_CONTROLLER: ForceControllerNode,
            params.NODE_EXCITE: ExciteNode,
            params.NODE_RECORDER: BagRecorder}


def split_arguments(argv: list[str]) -> list[tuple[str, list[str]]]:
    """Return ``[(node name, its ROS arguments), ...]`` from ``--node NAME ARGS...`` groups."""
    groups: list[tuple[str, list[str]]] = []
    rest = list(argv)
    while rest:
        if rest[0] != '--node' or len(rest) < 2:
            raise ValueError(f'composed: expected --node NAME [--ros-args ...], got {rest[:2]}')
        name, rest = rest[1], rest[2:]
        end = rest.index('--node') if '--node' in rest else len(rest)
        groups.append((name, rest[:end]))
        rest = rest[end:]
    return groups


def main(args: list[str] | None = None) -> int:
    """Run the nodes named on the command line together; return an exit code."""
    from piezo_force_control.nodes.process.intra_process import IntraProcess
    from piezo_force_control.nodes.process.spin import spin_node
    argv = sys.argv[1:] if args is None else args
    classes = _node_classes()
    try:
        groups = split_arguments(argv)
        unknown = [name for name, _ in groups if name not in classes]
        if unknown or not groups:
            raise ValueError(f'composed: nodes must be among {", ".join(classes)}: '
                             f'got {unknown or "none"}')
    except ValueError as error:
        print(f'[FATAL] {error}', file=sys.stderr)
        return 2
    # No global ROS arguments: each node parses its own, so one node's -p never reaches the
    # other.
    bus = IntraProcess()  # the nodes take their samples once and talk to each other directly
    factories = [functools.partial(classes[name], intra_process=bus, cli_args=ros_args,
                                   use_global_arguments=False)
                 for name, ros_args in groups]
    return spin_node(factories, args=[], built=bus.connect)


if __name__ == '__main__':
    raise SystemExit(main())
