"""
Gather the inputs of one control step from several topics (ROS-free).

DDS keeps the order of messages within a topic, not across topics. In lockstep the plant
publishes the sensors of step k only after the command of step k-1 has arrived, so every
message a node receives between two of its steps belongs to the next step. A node therefore
keeps the newest value of each input with a "fresh" flag, and runs its step when every input it
needs is fresh; the sample time comes from the ``force`` header stamp. A step whose stamp was
already processed (the plant re-sends a step when its command does not come, for example after
a node restart) is answered again with the previous outputs instead of being integrated twice.

In real-time mode a node runs on every new ``force`` sample with the newest other values
(sample and hold).
"""

from __future__ import annotations

from collections.abc import Iterable
import math


class StepInputs:
    """
    Newest value and freshness of each named input of a step.

    Parameters
    ----------
    names : iterable of str
        Every input the step reads.

    """

    def __init__(self, names: Iterable[str]) -> None:
        self.values: dict[str, float] = {name: math.nan for name in names}
        self._fresh: dict[str, bool] = {name: False for name in self.values}
        self.received: dict[str, int] = {name: 0 for name in self.values}

    def put(self, name: str, value: float) -> None:
        """Store the newest ``value`` of input ``name``."""
        self.values[name] = value
        self._fresh[name] = True
        self.received[name] += 1

    def fresh(self, names: Iterable[str]) -> bool:
        """Return True when every input in ``names`` arrived since the last :meth:`consume`."""
        return all(self._fresh[name] for name in names)

    def consume(self) -> None:
        """Mark every input as used by the step that just ran."""
        for name in self._fresh:
            self._fresh[name] = False
