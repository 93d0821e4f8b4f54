"""
Real time: whether the stage is stalled, holding an older command, per its own report.

Each sample reports the effort the stage applies over the period that starts with it
(``applied``, N). It answers the sample ``transport_delay`` (D) steps before, whose effort
the loop sent D answers ago. A few misses are lost impulses that the law makes up; from
:data:`STALL_PERIODS` in a row the stage is not following, and a law that integrated on would
slam the object when the stall ends (PI's integrator and the discrete law's sliding surface
alike): the loop then restarts the law from the effort the stage applies.
"""

from __future__ import annotations

from collections import deque
import math

STALL_PERIODS = 10
"""Periods in a row the stage holds an older command before the law is restarted from the
effort it applies (a stall, not misses: 40 % random misses give 10 in a row once in 10^4
periods)."""


class StallWatch:
    """
    The efforts of the last D answers, and how many periods in a row the stage held another.

    Parameters
    ----------
    transport_delay : int
        D (periods) between a sample and the period its answer is applied over.
    enabled : bool
        False (lockstep): never stalled, the plant waits for every command.

    """

    def __init__(self, transport_delay: int, enabled: bool) -> None:
        self.enabled = enabled
        self._depth = max(1, int(transport_delay))
        self._efforts: deque[float] = deque(maxlen=self._depth)
        self._holds = 0

    def sent(self, effort: float) -> None:
        """Note the effort (N) of the answer just sent to a step."""
        self._efforts.append(effort)

    def stalled(self, applied: float) -> bool:
        """Return True while the stage reports ``applied`` (N) other than the D-old answer's."""
        efforts = self._efforts
        if not self.enabled or not math.isfinite(applied) or len(efforts) < self._depth:
            return False
        self._holds = 0 if applied == efforts[0] else self._holds + 1
        return self._holds >= STALL_PERIODS
