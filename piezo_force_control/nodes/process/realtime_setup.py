"""A node process's real-time options: what its parameters ask for, applied once."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from piezo_force_control import scheduling
from rclpy.node import Node


def realtime_options(node: Node, values: dict[str, Any], real_time: bool) -> scheduling.Options:
    """
    Return the :class:`piezo_force_control.scheduling.Options` a node's parameters ask for.

    ``real_time`` False (lockstep) returns no options, with a warning if any was set:
    lockstep keeps the processes busy as fast as the round trips go, and ``SCHED_FIFO``
    there would take the CPU from everything else on the machine.
    :func:`~piezo_force_control.nodes.process.spin.spin_node` applies what the node keeps in
    ``realtime_options`` once the node is built.
    """
    options = scheduling.options_from_params(values)
    if options.any and not real_time:
        node.get_logger().warning('realtime_priority, lock_memory and gc_freeze act in real '
                                  'time only (lockstep false): ignored in lockstep')
        return scheduling.Options()
    return options


def start_realtime(nodes: Iterable[Node]) -> scheduling.Report | None:
    """
    Apply the nodes' ``realtime_options`` to this process once; log what was done.

    Several nodes in one process (``composed``): the highest priority and any memory lock
    or gc freeze any of them asks for. A refusal is a warning naming the reason; the process
    goes on under the default policy. Returns the report (None when nothing was asked).
    """
    nodes = list(nodes)
    held = [getattr(n, 'realtime_options', None) for n in nodes]
    asked: list[scheduling.Options] = [o for o in held if o is not None and o.any]
    if not asked:
        return None
    options = scheduling.Options(max(o.priority for o in asked),
                                 any(o.lock_memory for o in asked),
                                 any(o.freeze_gc for o in asked))
    report = scheduling.apply(options)
    logger = nodes[0].get_logger()
    for warning in report.warnings:
        logger.warning(warning)
    logger.info(f'real time: {report.summary()}')
    return report
