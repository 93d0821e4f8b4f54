"""
What a ``bringup`` run did, and what it learns of the run from the nodes' ``/diagnostics``.

ROS-free: :class:`RunRecord` takes the statuses as names and key-value pairs
(:class:`piezo_sim.bringup.monitor.RunMonitor` feeds it from the topic). It reads values, never
the wording of a message or a log line:

- ``force_controller: safety`` (the controller's, docs/safety.md): ``fault`` (``true`` while
  one is latched), ``faults`` (how many latched since the start) and ``reason``. A report with
  ``fault`` true and a higher count than any before is a new latch; its ``reason`` is
  recorded until ``bringup`` starts stopping the nodes (:meth:`RunRecord.close`). After the
  run ended (:meth:`RunRecord.end`) a controller report is still awaited
  (:attr:`RunRecord.reports_after_end`): the count it carries covers every latch of the run,
  also one whose first report the monitor missed (it joined late, the run was short).
- ``plant_sim: run``: ``sim_time_s``, the sim time (s) the plant has reached, reported when its
  run starts (``state`` ``running``), when it reaches ``end_time`` (``ended``) and when it
  leaves (``ended``, or ``stopped`` on a signal before the end).
- ``stage_bridge: stage``: ``loop_closed`` (``true`` from the first accepted command other than
  the safe voltage on).

:class:`Result` is what :func:`piezo_sim.bringup.cli.run` returns; its :attr:`Result.exit_code`
is ``bringup``'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import signal

from piezo_force_control import params

SAFETY_STATUS = f'{params.NODE_CONTROLLER}: safety'
RUN_STATUS = f'{params.NODE_PLANT}: run'
STAGE_STATUS = f'{params.NODE_BRIDGE}: stage'
"""The ``/diagnostics`` status names :class:`RunRecord` reads."""
PLANT_LAST_STATES = frozenset(('ended', 'stopped'))
"""The plant's ``run`` states after which its sim time does not move."""


class RunRecord:
    """
    The faults the controller latched before the run ended, the plant's sim time, loop closed.

    Attributes
    ----------
    faults : list of str
        The reason of each fault latched before :meth:`end`, in order.
    sim_time : float or None
        The sim time (s) the plant last reported; None before its first report.
    plant_left : bool
        The plant's report with ``state`` ``ended`` or ``stopped`` arrived: ``sim_time`` is
        the last the plant reached.
    loop_closed : bool
        ``stage_bridge`` reported that the loop closed.
    ended : bool
        The run has ended (``end_of_run``, the plant left, or ``bringup`` ended it).
    closed : bool
        ``bringup`` stops the nodes: later latches are not the run's (a controller whose
        inputs stop as the nodes are stopped).
    reports_after_end : int
        How many controller reports came after :meth:`end`.

    """

    def __init__(self) -> None:
        self.faults: list[str] = []
        self.sim_time: float | None = None
        self.plant_left = False
        self.loop_closed = False
        self.ended = False
        self.closed = False
        self.reports_after_end = 0
        self._latched = 0  # the controller's count of latched faults, as last reported

    def on_status(self, name: str, values: Mapping[str, str]) -> None:
        """Take one ``/diagnostics`` status: its name and its key-value pairs."""
        if name == SAFETY_STATUS and not self.closed:
            count = int(values.get('faults', '0'))
            if values.get('fault') == 'true' and count > self._latched:
                self.faults.append(values.get('reason', ''))
            self._latched = max(self._latched, count)
            self.reports_after_end += self.ended
        elif name == RUN_STATUS and 'sim_time_s' in values:
            self.sim_time = float(values['sim_time_s'])
            self.plant_left = values.get('state') in PLANT_LAST_STATES
        elif name == STAGE_STATUS and values.get('loop_closed') == 'true':
            self.loop_closed = True

    def end(self) -> None:
        """End the run: the controller's next report tells every fault of the run."""
        self.ended = True

    def close(self) -> None:
        """Take no more controller reports: ``bringup`` stops the nodes now."""
        self.ended = self.closed = True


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
