"""
``bringup``'s own node: it listens to ``/diagnostics`` and ``end_of_run`` during a run.

The node ``bringup`` runs in ``bringup``'s process, in a context of its own, its executor in a
thread; it feeds every status it hears to a
:class:`piezo_sim.bringup.run_result.RunRecord` (faults, the plant's sim time, loop closed),
and ``end_of_run`` (the stage ended the run) ends the record. ``bringup`` creates it after it
has started the node processes: ``rclpy`` starts threads, and a process with threads must not
fork (the nodes start through ``preexec_fn``). The plant starts the run once the monitor's
``end_of_run`` subscription is there (``end_of_run_subscribers``, which ``bringup`` sets); the
monitor subscribes to ``/diagnostics`` before that, so it hears the plant's first report of
the run and its last. Its participant starts before the nodes' do; the package's Fast DDS
profile (:mod:`piezo_force_control.fastdds_profile`), which it takes for
``bringup``'s process unless another is named, has it announce itself every 0.25 s, so that
they find it at once. A fault latched before the monitor heard the
controller is still seen: the controller reports its count of latched faults every
:data:`~piezo_force_control.nodes.diagnostics.DIAGNOSTICS_PERIOD`, and at the end of a run
``bringup`` waits for one report sent after it (:meth:`RunMonitor.settle`). rclpy's signal
handlers are not installed: SIGINT and SIGTERM stay ``bringup``'s
(:class:`piezo_sim.bringup.processes.stop_on_signals`).
"""

from __future__ import annotations

import threading
import time

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from piezo_force_control import fastdds_profile
from piezo_force_control.messages import topics
from piezo_force_control.nodes.diagnostics import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC
from piezo_force_control.nodes.qos import qos
from piezo_sim.bringup.run_result import RunRecord
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions

NODE_NAME = 'bringup'

QUEUE = 100
"""Depth of the ``/diagnostics`` subscription: the statuses of every node while they stop."""
SETTLE_TIMEOUT = 10.0
"""Wall time (s) :meth:`RunMonitor.settle` waits for the controller's report after the end."""
LAST_REPORT_TIMEOUT = 5.0
"""Wall time (s) :meth:`RunMonitor.close` waits for the plant's last report once it has left."""


class RunMonitor:
    """
    The ``bringup`` node, spinning in a thread until :meth:`close`; its findings in ``record``.

    ``domain_id``: the ROS domain of the run's nodes (None: ``ROS_DOMAIN_ID``'s).

    :meth:`close` first waits for the plant's last report (sent before it exited; DDS may
    deliver it after), then takes what has arrived, destroys the node and shuts its context
    down.
    """

    def __init__(self, domain_id: int | None = None) -> None:
        self.record = RunRecord()
        self._received = 0
        self._closing = False
        self.context = Context()
        fastdds_profile.use_here()  # the nodes find this participant at once (the profile)
        rclpy.init(args=[], context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            # No /rosout: runs in parallel threads would register one name twice (rcl warns).
            self.node = Node(NODE_NAME, context=self.context, start_parameter_services=False,
                             enable_rosout=False)
            self.node.create_subscription(
                DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics,
                QoSProfile(history=DIAGNOSTICS_QOS.history, depth=QUEUE,
                           reliability=DIAGNOSTICS_QOS.reliability,
                           durability=DIAGNOSTICS_QOS.durability))
            self.node.create_subscription(TimeMsg, topics.END_OF_RUN.name, self._on_end_of_run,
                                          qos(topics.END_OF_RUN))
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except BaseException:
            self.context.try_shutdown()
            raise
        self._thread = threading.Thread(target=self._spin, name='bringup-monitor', daemon=True)
        self._thread.start()

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self._received += 1
        for status in msg.status:
            self.record.on_status(status.name, {pair.key: pair.value for pair in status.values})

    def _on_end_of_run(self, msg: TimeMsg) -> None:
        self._received += 1
        self.record.end()

    def _spin(self) -> None:
        while not self._closing and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)
        while self.context.ok():  # what has arrived: until a wait brings nothing more
            received = self._received
            self.executor.spin_once(timeout_sec=0.05)
            if self._received == received:
                break

    def settle(self, timeout: float = SETTLE_TIMEOUT) -> bool:
        """
        Wait until the controller has reported after the run's end; False after ``timeout`` s.

        Its report's count of latched faults covers the whole run (its watchdog rests once
        the stage ended the run, so no fault of the stopping comes in between).
        """
        self.record.end()
        deadline = time.monotonic() + timeout
        while self.record.reports_after_end == 0:
            if time.monotonic() > deadline or not self._thread.is_alive():
                return False
            time.sleep(0.01)
        return True

    def close(self, last_report_timeout: float = LAST_REPORT_TIMEOUT) -> RunRecord:
        """
        Take what has arrived, stop the thread, destroy the node; return the record.

        Call it once the plant has exited. When the plant was heard and its last report
        (:attr:`RunRecord.plant_left`) was not, wait up to ``last_report_timeout`` s for it:
        the plant sends it before it exits, and it may still be on its way.
        """
        deadline = time.monotonic() + last_report_timeout
        while (self.record.sim_time is not None and not self.record.plant_left
               and self._thread.is_alive() and time.monotonic() < deadline):
            time.sleep(0.01)
        self._closing = True
        self._thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
        return self.record
