"""
The control loop's supervision of its inputs: the safety layer, read by the loop's timing.

:class:`InputGuard` owns the :class:`~piezo_force_control.supervision.safety.SafetySupervisor`
(force limit, watchdog, latch) and decides what the loop's calls mean to it: which stamp is
news (:mod:`.timing`), when silence is judged (not after the stage ended the run, nor right
after the loop's own gap in real time), and which inputs a latched step still waits for.

The watchdog judges whether each input keeps arriving: ``now``, in both modes, is the receipt
time on the caller's monotonic wall clock (simulated time stops with a lockstep loop), and an
input is stale when no value with a newer stamp has been received for longer than the
timeout; how old a stamp is when it arrives does not count. When the stage ends the run
(:meth:`InputGuard.end_of_run`, topic ``end_of_run``) its silence is no fault: the watchdog
rests until a sample newer than the run's last one comes, or samples keep coming for longer
than the watchdog timeout after the notice (a new run restarted from t = 0 in lockstep).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from piezo_force_control.loop.timing import Timing
from piezo_force_control.supervision.safety import SafetyConfig, SafetySupervisor, WATCHED
from piezo_force_control.supervision.watchdog import watchdog_tick

SAMPLE_PARTS = ('force', 'state')
"""The two messages of a sample (``force`` and ``joint_states``), in the step book."""
SAMPLE = frozenset(SAMPLE_PARTS)
FORCE = frozenset(('force',))
ESTIMATE = 'disturbance'
"""The observer's input as the safety layer names it."""


class InputGuard:
    """
    The safety layer of the loop and the timing rules it is read with.

    Parameters
    ----------
    values : mapping
        The ``force_controller`` parameter set.
    timing : Lockstep or RealTime
        The loop's timing policy.

    """

    def __init__(self, values: Mapping[str, Any], timing: Timing) -> None:
        self.timing = timing
        # A velocity is watched only where the stage measures one.
        self.velocity_measured = values['estimator.kind'] == 'measured'
        watched = WATCHED if self.velocity_measured else tuple(
            name for name in WATCHED if name != 'velocity')
        self.safety = SafetySupervisor(SafetyConfig.from_params(values), watched)
        self._ended: tuple[int, float] | None = None  # the run's last stamp, notice time

    def tick(self) -> float:
        """Return how often (s) the watchdog looks."""
        return watchdog_tick(self.safety.config.watchdog_timeout)

    def awake(self, now: float) -> None:
        """Note a call of the loop at ``now`` (s)."""
        self.timing.awake(now, self.tick())

    def end_of_run(self, stamp: int, now: float) -> None:
        """Note that the stage ended the run after its sample stamped ``stamp`` (ns)."""
        self._ended = (stamp, now)

    def sample_came(self, stamp: int, now: float) -> None:
        """Note a sample stamped ``stamp``: one after the run's end starts a new run."""
        if self._ended is not None:
            last, noticed = self._ended
            if stamp > last or now - noticed > self.safety.config.watchdog_timeout:
                self._ended = None  # a new run

    def judging(self, now: float) -> bool:
        """Return whether the watchdog judges silence at ``now`` (s)."""
        if self._ended is not None:
            return False
        return self.timing.judging(now, self.tick())

    def observe(self, name: str, value: float, stamp: int, now: float) -> bool:
        """Take one input's value; return True if it latched a fault."""
        return self.safety.observe(name, value, now, self.timing.watched_stamp(stamp)) is not None

    def required(self, now: float) -> tuple[bool, frozenset[str]]:
        """
        Return whether the step needs the estimate, and which sample parts it needs.

        All while no fault is latched; latched, only those that still come: the safe voltage
        never waits for a dead publisher.
        """
        if not self.safety.latched:
            return True, SAMPLE
        watchdog = self.safety.watchdog
        ages = watchdog.ages(now)
        fresh = {name: ages[name] <= watchdog.timeout for name in ages}
        parts = SAMPLE if fresh['position'] and fresh.get('velocity', True) else FORCE
        return fresh[ESTIMATE], parts

    def latched_text(self) -> str:
        """Return the text that reports the latched fault."""
        return (f'fault latched: {self.safety.reason}; commanding safe_voltage '
                f'{self.safety.config.safe_voltage:g} V until reset_fault')
