"""
Lockstep and real time as policies of the control loop: the rules that differ between them.

The loop's logic is the same in both; what differs is how time and the observer's terms are
read, and how a fault is answered:

================================  ============================  ==============================
question                          :class:`Lockstep`             :class:`RealTime`
================================  ============================  ==============================
an input's sign of life           any message, a re-sent step   a newer stamp only
                                  too (stamp not judged)
silence judged                    always                        not for half a watchdog tick
                                                                after the loop's own gap
period ``dt`` (s) of a step       ``1 / control_rate``          stamp difference to the step
                                                                answered before
terms of the step before missing  the step waits for them       held or continued
                                                                (:mod:`.terms`)
a fault latches                   answered safe once the step   the safe voltage at once
                                  is complete
the law's plan for misses         none                          ``plan_periods`` commands
stalls of the stage               none                          watched (:mod:`.stall`)
================================  ============================  ==============================
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

from piezo_force_control.params.spec import p as _p, ParamSpec


PARAMS: tuple[ParamSpec, ...] = (
    _p('plan_periods', 0, 'periods', 'Real time: each answer also carries the law\'s own '
       'commands for this many periods after it (topic command_plan), which a stage plays '
       'when an answer is late instead of holding the last command; only proposed_discrete '
       'plans (0: no plan)', low=0, high=1000),
)
"""The plan row of :class:`RealTime`."""


class Lockstep:
    """The plant advances one period only when the command for it has arrived."""

    lockstep = True

    def awake(self, now: float, tick: float) -> None:
        """Note a call at ``now`` (s); nothing to note in lockstep."""

    def judging(self, now: float, tick: float) -> bool:
        """Return whether silence is judged at ``now``: always (simulated time waits)."""
        return True

    def watched_stamp(self, stamp: int) -> int | None:
        """
        Return the stamp the watchdog judges news by: none.

        A re-sent step (same stamp) is the plant's sign of life while the loop waits for one
        input; judged by stamp, the inputs that keep coming would count as stale instead of
        the one that stopped.
        """
        return None

    def period(self, stamp: int, previous: int | None, period: float) -> float:
        """Return the step's length (s): the control period."""
        return period

    def plan_periods(self, values: Mapping[str, Any]) -> int:
        """Return how many periods the law plans ahead: none, nothing is ever missed."""
        return 0


class RealTime:
    """Nodes act on what arrives; the stage applies the newest or the D-old answer."""

    lockstep = False

    def __init__(self) -> None:
        self._called: float | None = None  # wall time (s) of the latest call
        self._woke = -math.inf  # when this loop last resumed after its own gap

    def awake(self, now: float, tick: float) -> None:
        """Note a call at ``now`` (s); a gap of over two watchdog ``tick`` s is this loop's."""
        if self._called is not None and now - self._called > 2.0 * tick:
            self._woke = now  # this process itself did not run in between
        self._called = now

    def judging(self, now: float, tick: float) -> bool:
        """
        Return whether silence is judged at ``now`` (s).

        Not for half a watchdog ``tick`` (s) after the loop resumes from a gap of its own: the
        inputs queued during it are taken first, so a stall of this process is not read as
        theirs.
        """
        return now - self._woke >= 0.5 * tick

    def watched_stamp(self, stamp: int) -> int | None:
        """Return the stamp the watchdog judges news by: only a newer stamp is news."""
        return stamp

    def period(self, stamp: int, previous: int | None, period: float) -> float:
        """Return the step's length (s): the stamp difference, or ``period`` if not sane."""
        if previous is None:
            return period
        dt = (stamp - previous) * 1e-9
        return dt if 0.0 < dt < math.inf else period

    def plan_periods(self, values: Mapping[str, Any]) -> int:
        """Return how many periods the law plans ahead for misses (``plan_periods``)."""
        return int(values['plan_periods'])


Timing = Lockstep | RealTime
"""One of the two policies."""


def from_params(values: Mapping[str, Any]) -> Timing:
    """Return the policy the ``lockstep`` parameter selects."""
    return Lockstep() if values['lockstep'] else RealTime()
