"""
ROS 2 node ``disturbance_observer``: the acceleration-free observer (paper eq. 33).

Subscribes ``force``, ``joint_states`` and ``command``; publishes ``estimate_terms``: from
sample k and the effort T_k that answered it, the terms of ``d_hat[k+1]``, stamped t_k, before
sample k+1 exists (off the loop's critical path). All step logic (matching, holding, gap
bridging, re-answers) is :class:`piezo_force_control.loop.observer_loop.ObserverLoop`; this node
converts messages (serialized CDR, :mod:`piezo_force_control.messages.cdr`). It reports on
``/diagnostics``: OK, WARN while it held the estimate (with the inputs and the count), ERROR if
its own estimate was not finite (it then restarts from 0 N). Nothing non-finite is published.
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import Vector3Stamped
from piezo_force_control import params
from piezo_force_control.estimation.observer import EstimateTerms
from piezo_force_control.loop.observer_loop import Health, ObserverLoop
from piezo_force_control.messages import cdr, topics
from piezo_force_control.nodes.diagnostics import (diagnostic_array, DIAGNOSTICS_PERIOD,
                                                   diagnostics_publisher)
from piezo_force_control.nodes.parameters import ParameterBinding
from piezo_force_control.nodes.process.intra_process import (IntraProcess, raw_publisher,
                                                             raw_subscription)
from piezo_force_control.nodes.process.realtime_setup import realtime_options
from piezo_force_control.nodes.process.spin import spin_node
from piezo_force_control.nodes.qos import qos, subscribe_samples
from piezo_force_control.supervision.status import Level
from rclpy.clock import Clock, ClockType
from rclpy.node import Node


class DisturbanceObserverNode(Node):
    """Thin adapter: stamped messages to :class:`ObserverLoop` and its terms back."""

    def __init__(self, intra_process: IntraProcess | None = None, **options: Any) -> None:
        # intra_process: the nodes of the process share their samples and their messages to
        # each other (composed); options: rclpy Node's keywords.
        super().__init__(params.NODE_OBSERVER, **options)
        self.parameters = ParameterBinding(self, params.NODE_OBSERVER,
                                           lambda values, changed: self.loop.apply_params(values))
        values = self.parameters.values
        self.realtime_options = realtime_options(self, values, not values['lockstep'])
        self.loop = ObserverLoop(values)
        self.axis = cdr.AXES[values['axis']]
        self._reported: Level | None = None
        self._terms = raw_publisher(self, intra_process, Vector3Stamped,
                                    topics.ESTIMATE_TERMS.name, qos(topics.ESTIMATE_TERMS))
        self._diagnostics = diagnostics_publisher(self)
        subscribe_samples(self, self._on_force, self._on_state, intra_process)
        raw_subscription(self, intra_process, Vector3Stamped, topics.COMMAND.name,
                         self._on_command, qos(topics.COMMAND))
        self.create_timer(DIAGNOSTICS_PERIOD, lambda: self._report(periodic=True),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_force(self, data: bytes) -> None:
        self._send(self.loop.on_force(cdr.stamp(data), cdr.wrench_force(data, self.axis)))

    def _on_state(self, data: bytes) -> None:
        self._send(self.loop.on_state(cdr.stamp(data), *cdr.joint_state_values(data),
                                      cdr.joint_state_effort(data)))

    def _on_command(self, data: bytes) -> None:
        self._send(self.loop.on_command(cdr.stamp(data), cdr.vector3_values(data)[1]))

    def _send(self, answers: list[tuple[int, EstimateTerms]]) -> None:
        held = self.loop.health.held
        for stamp, terms in answers:
            self._terms.publish(cdr.vector3(stamp, b'', terms.offset, terms.velocity_gain,
                                            terms.weight))
        if answers and (self.loop.health.held != held or self._level() != self._reported):
            self._report()

    def _level(self) -> Level:
        health = self.loop.health
        return Level.ERROR if health.restarts else Level.WARN if health.held else Level.OK

    def _report(self, periodic: bool = False) -> None:
        level = self._level()
        if not (periodic or level != self._reported):
            return
        self._reported = level
        health = self.loop.health
        if health.restarts:
            message = f'estimate was not finite {health.restarts} times: restarted from 0 N'
        elif health.held:
            message = (f'held the estimate on {health.held} samples with non-finite '
                       f'{", ".join(sorted(health.held_inputs))} (never integrated)')
        else:
            message = 'estimating' if self.loop.last is not None else 'waiting for inputs'
        counts = self.loop.book.counts
        values = {'estimate_N': f'{self.loop.observer.estimate:.6g}',
                  'held_samples': str(health.held),
                  'held_samples_total': str(self.loop.held_total),
                  'restarts': str(health.restarts),
                  'resent_steps': str(counts.answered),
                  'duplicate_messages': str(counts.duplicate),
                  'late_messages': str(counts.late)}
        self._diagnostics.publish(diagnostic_array(self, level, 'estimate', message, values))
        if periodic:
            self.loop.health = Health()


def main(args: list[str] | None = None) -> int:
    """Run the ``disturbance_observer`` node."""
    return spin_node(DisturbanceObserverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
