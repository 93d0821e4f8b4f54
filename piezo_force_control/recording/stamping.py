"""
Step stamps of recorded messages and the recorder's progress (ROS-free).

The rules (``bag_recorder``'s module docstring, "Timestamps", gives the reasons):

* :data:`OWN`: the stamp in the message. Every system topic with ``Topic.stamped`` carries the
  stamp of its step in its header (``piezo_force_control.loop.protocol``); ``/clock`` is a stamp.
* :data:`BEFORE`: the stamp of the newest time reference published at or before the message
  (its DDS source timestamp), the first reference's stamp before any; without a reference
  message at all, the publication time. For unstamped topics (``voltage_command``,
  ``force_setpoint``, user topics): they are computed from the step they follow.

The time reference is ``force`` if recorded, else ``/clock``, else none (publication time).
All times are integers in ns unless a name says s.
"""

from __future__ import annotations

from array import array
from bisect import bisect_right
from collections.abc import Sequence
import math

from piezo_force_control.messages import topics

OWN = 'own'
"""Stamp rule: the stamp in the message (header stamp, ``/clock`` value)."""
BEFORE = 'before'
"""Stamp rule: the stamp of the newest reference published before the message."""

_FAR = 2 ** 63 - 1


def rule(system: topics.Topic | None) -> str:
    """Return the stamp rule of a recorded topic (its system topic, None for a user topic)."""
    if system is not None and (system is topics.CLOCK or system.stamped):
        return OWN
    return BEFORE


def reference(systems: Sequence[topics.Topic | None]) -> int | None:
    """Return the index of the time reference among the recorded topics, None without one."""
    for candidate in (topics.FORCE, topics.CLOCK):
        for index, system in enumerate(systems):
            if system is candidate:
                return index
    return None


class References:
    """
    The time references taken so far: publication time (source timestamp) and stamp, in ns.

    Appended by the executor thread, read by the writer thread (int64 arrays: appends and
    lookups are atomic under the GIL; 16 bytes per step).
    """

    def __init__(self) -> None:
        self.source = array('q')
        self.stamp = array('q')

    def add(self, source_ns: int, stamp_ns: int) -> None:
        """Append one reference message (publication time and stamp, ns)."""
        self.source.append(source_ns)
        self.stamp.append(stamp_ns)

    def before(self, source_ns: float) -> int:
        """Return the index of the newest reference published at or before ``source_ns`` (ns)."""
        return bisect_right(self.source, source_ns) - 1

    def stamp_before(self, source_ns: int) -> int:
        """
        Return the :data:`BEFORE` stamp (ns) of a message published at ``source_ns`` (ns).

        The newest reference's stamp published at or before it; the first reference's stamp
        if it precedes every reference; ``source_ns`` itself while there is no reference.
        """
        if not self.stamp:
            return source_ns
        return self.stamp[max(bisect_right(self.source, source_ns) - 1, 0)]

    def __len__(self) -> int:
        """Return the number of references."""
        return len(self.stamp)


class Progress:
    """
    The value of ``recorder/recorded_time`` (s) from the newest message of each topic.

    The node sets ``newest[i]`` to the source timestamp (ns) of each message of topic i it
    takes, and ``newest_stamp[i]`` to its header stamp (ns) for an :data:`OWN` topic. Tracked
    are the topics that are not latched and not in ``skip`` (``/clock`` when ``force`` is the
    reference: it may be decimated). The step of a tracked topic's newest message is its own
    stamp for an OWN topic other than the reference, and the reference published before it
    otherwise. The value is the stamp of the oldest of those steps (topics are reliable and
    ordered, so every message of a tracked topic up to then has been received: the observer's
    terms of step k, published after the plant's sample k+1, count for step k, not k+1);
    without a reference, the oldest newest publication time.

    Parameters
    ----------
    rules : sequence of str
        Stamp rule of each recorded topic.
    latched : sequence of bool
        Whether each recorded topic is latched.
    reference : int or None
        Index of the reference topic.
    references : References
        The references taken so far.
    every : int
        Reference steps between two progress messages (:meth:`due`).
    skip : sequence of int
        Topics never tracked.

    """

    def __init__(self, rules: Sequence[str], latched: Sequence[bool], reference: int | None,
                 references: References, every: int, skip: Sequence[int] = ()) -> None:
        self.tracked = [i for i, held in enumerate(latched) if not held and i not in skip]
        self._own = [rules[i] == OWN and i != reference for i in range(len(rules))]
        self.newest: list[float] = [math.inf] * len(rules)
        self.newest_stamp: list[float] = [math.inf] * len(rules)
        self.reference = reference
        self.references = references
        self.every = every
        self._published_index = -1
        self._published_value: float | None = None

    def current(self) -> tuple[float, int | None] | None:
        """Return (recorded time in s, index of its reference or None), None before data."""
        newest = self.newest
        if self.reference is None:
            oldest = min((newest[i] for i in self.tracked), default=math.inf)
            return None if oldest == math.inf else (oldest * 1e-9, None)
        refs = self.references
        if not len(refs):
            return None
        position = _FAR
        stamps = refs.stamp
        for index in self.tracked:
            if self._own[index]:
                stamp = self.newest_stamp[index]
                if stamp != math.inf:  # the reference of its own step, the newest if re-sent
                    position = min(position, bisect_right(stamps, stamp) - 1)
            elif newest[index] != math.inf:
                position = min(position, refs.before(newest[index]))
        if position < 0 or position == _FAR:
            return None
        return refs.stamp[position] * 1e-9, position

    def due(self) -> tuple[float, int | None] | None:
        """Return :meth:`current` if it is ``every`` reference steps past the last published."""
        if self.reference is not None and \
                len(self.references) <= self._published_index + self.every:
            return None  # current() is at most the newest reference: not due yet
        progress = self.current()
        if progress is not None and progress[1] is not None \
                and progress[1] >= self._published_index + self.every:
            return progress
        return None

    def publish(self, value: float, position: int | None = None) -> float:
        """
        Note ``value`` (s) as published; return it, raised to the last one if lower.

        The published value is monotone, even when a late topic joins.
        """
        if self._published_value is not None and value < self._published_value:
            value = self._published_value
        if position is not None:
            self._published_index = position
        self._published_value = value
        return value
