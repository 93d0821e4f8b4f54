"""
The watchdog of the controller's inputs: when each one last brought a new value (ROS-free).

:class:`Watchdog` holds the rule (an input is stale after no new value for longer than the
timeout); :func:`watchdog_timeout` is the timeout of a ``force_controller`` parameter set and
:func:`watchdog_tick` the period of the wall-clock check. Times are seconds on any monotonic
base the caller chooses; only differences matter.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
import math
from typing import Any

from piezo_force_control.params.spec import p as _p, ParamSpec


PARAMS: tuple[ParamSpec, ...] = (
    # The watchdog rule (watchdog.Watchdog): an input (force, position, velocity, estimate) is
    # stale when no value with a newer stamp has been received for longer than T, by receipt
    # time on the wall clock; T = watchdog_lockstep_timeout in lockstep, else
    # max(watchdog_periods / control_rate, watchdog_min_time).
    _p('watchdog_periods', 100, 'periods', 'Real time: a force, position, velocity or estimate '
       'with no new message (newer stamp, by receipt time) for both this many control periods '
       'and watchdog_min_time latches the fault: T = max(watchdog_periods / control_rate, '
       'watchdog_min_time) s; late messages that keep coming are not stale',
       low=1, high=1000000),
    _p('watchdog_min_time', 0.5, 's', 'Real time: wall-time floor of the watchdog timeout T '
       '(see watchdog_periods), above the process stalls the loop rides through; a stopped '
       'input is found between T and T plus one watchdog check interval (T / 2 within '
       '[1 ms, 0.1 s]) after its last message arrived, while the controller runs (0: '
       'periods only)',
       low=0.0, high=3600.0),
    _p('watchdog_lockstep_timeout', 2.0, 's', 'Lockstep: wall time without a new message (newer '
       'stamp, by receipt time) of an input after which the fault latches (sim time stops '
       'with the loop); keep it above the plant\'s resend_timeout', low=0.0, low_open=True,
       high=3600.0),
)
"""The watchdog's rows (:func:`watchdog_timeout`)."""


def watchdog_timeout(values: Mapping[str, Any]) -> float:
    """
    Return the watchdog timeout T (s) of a ``force_controller`` parameter set.

    Lockstep: ``T = watchdog_lockstep_timeout`` (wall time; simulated time stops when the loop
    stops). Real time: ``T = max(watchdog_periods / control_rate, watchdog_min_time)``, so an
    input is stale only after both at least ``watchdog_periods`` control periods and at least
    ``watchdog_min_time`` of wall time without a new value (:class:`Watchdog`).
    """
    if values['lockstep']:
        return float(values['watchdog_lockstep_timeout'])
    return max(values['watchdog_periods'] / float(values['control_rate']),
               float(values['watchdog_min_time']))


def watchdog_tick(timeout: float) -> float:
    """Return the period (s) of the wall-clock watchdog check for timeout T (s): T/2, 1-100 ms."""
    return min(0.1, max(1e-3, 0.5 * timeout))


class Watchdog:
    """
    When each watched input last brought a new finite value, and how long ago that is.

    The rule: an input is stale at ``now`` when no new finite value of it has arrived for
    longer than the timeout T (s), i.e. ``now - received > T``, where ``received`` is the
    receipt time (s, the caller's wall clock) of its newest new value. A value is new when it
    carries a stamp newer than every value of that input before (or no stamp): a re-sent or
    out-of-order message, or a publisher whose stamps stopped, does not keep an input fresh.
    How late a value arrives after its stamp does not count: a loop that runs slowly, or
    whose messages come late but keep coming, is alive; only one whose messages stop is
    stale. T is :func:`watchdog_timeout`: ``watchdog_lockstep_timeout`` in lockstep,
    ``max(watchdog_periods / control_rate, watchdog_min_time)`` in real time. Checked at every
    control step and every :func:`watchdog_tick` of wall time, an input that stops is found
    stale between T and T plus one tick (plus the checking process's own scheduling delay)
    after its last value arrived, while that process runs. Its own stalls are the caller's to
    discount: the real-time controller judges nothing for half a tick after a gap of more
    than two ticks between its own calls (:meth:`.ControlLoop.judging`), so that its queued
    messages come first.

    Parameters
    ----------
    names : iterable of str
        The watched inputs.
    timeout : float
        T (s): the longest time without a new value that is not stale.

    """

    def __init__(self, names: Iterable[str], timeout: float) -> None:
        self.names = tuple(names)
        self.timeout = timeout
        self._seen: dict[str, float | None] = {name: None for name in self.names}
        self._stamps: dict[str, int | None] = {name: None for name in self.names}

    def feed(self, name: str, time: float, stamp: int | None = None) -> bool:
        """
        Record a finite value of ``name`` received at ``time`` (s), stamped ``stamp`` (ns).

        Returns
        -------
        bool
            True if the value is new (no stamp, or newer than every stamp of ``name`` fed
            before) and so refreshes the input; False if it does not (or is not watched).

        """
        if name not in self._seen:
            return False
        if stamp is not None:
            newest = self._stamps[name]
            if newest is not None and stamp <= newest:
                return False
            self._stamps[name] = stamp
        self._seen[name] = time
        return True

    @property
    def complete(self) -> bool:
        """Return True once every watched input has arrived at least once."""
        return all(seen is not None for seen in self._seen.values())

    def missing(self) -> list[str]:
        """Return the inputs that never arrived."""
        return [name for name, seen in self._seen.items() if seen is None]

    def ages(self, now: float) -> dict[str, float]:
        """Return the time (s) since each input's newest new value at ``now``; ``inf``: none."""
        return {name: math.inf if seen is None else now - seen
                for name, seen in self._seen.items()}

    def stale(self, now: float) -> list[tuple[str, float]]:
        """Return ``[(name, age)]`` of the inputs without a new value for over T at ``now``."""
        return [(name, age) for name, age in self.ages(now).items() if age > self.timeout]
