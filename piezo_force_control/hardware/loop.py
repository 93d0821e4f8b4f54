"""
The bridge loop's pure logic: deadline clock and latency statistics.

ROS-free and clock-free (every method takes the time it acts at), so each rule is
unit-tested without sockets or sleeps; :class:`piezo_force_control.hardware.bridge.StageBridge`
combines them with a driver and the real-time command gate
(:class:`piezo_force_control.loop.protocol.NewestCommand`), and the ``stage_bridge`` node adds the
topics.
"""

from __future__ import annotations

import math
import threading

import numpy as np


class DeadlineClock:
    """
    Periodic deadlines ``t0 + k * period`` and their accounting.

    A tick that starts more than one period after its deadline missed it; the clock then
    skips the deadlines already past (no burst of catch-up ticks) and counts them as missed.

    Parameters
    ----------
    period : float
        Loop period (s).
    start : float
        Time of the first deadline (s, monotonic).

    """

    def __init__(self, period: float, start: float) -> None:
        if not period > 0.0:
            raise ValueError(f'period {period!r} must be > 0 s')
        self.period = period
        self.start = start
        self.next = start
        self.ticks = 0
        self.missed = 0

    def delay(self, now: float) -> float:
        """Return how long (s) to wait at ``now`` before the next tick is due (>= 0)."""
        return max(0.0, self.next - now)

    def tick(self, now: float) -> None:
        """Account a tick that starts at ``now`` and advance to the next deadline."""
        late = now - self.next
        if late > self.period:
            skipped = int(late // self.period)
            self.missed += skipped
            self.next += skipped * self.period
        self.ticks += 1
        self.next += self.period

    def rate(self, now: float) -> float:
        """Return the achieved ticks per second (Hz) from the start to ``now``."""
        elapsed = now - self.start
        return self.ticks / elapsed if elapsed > 0.0 else 0.0


class LatencyStats:
    """
    The last ``size`` latencies (s) and their percentiles.

    Parameters
    ----------
    size : int
        How many of the newest values the percentiles cover.

    """

    def __init__(self, size: int = 10000) -> None:
        self._values = np.zeros(size)
        self._lock = threading.Lock()
        self.count = 0

    def add(self, latency: float) -> None:
        """Record one latency (s)."""
        with self._lock:
            self._values[self.count % self._values.size] = latency
            self.count += 1

    def share_above(self, *limits: float) -> tuple[float, ...]:
        """Return the share (0..1) of the newest values above each of ``limits`` (s)."""
        with self._lock:
            data = self._values[:min(self.count, self._values.size)].copy()
        if not data.size:
            return tuple(math.nan for _ in limits)
        return tuple(float(np.mean(data > limit)) for limit in limits)

    def percentiles(self, *q: float) -> tuple[float, ...]:
        """Return the percentiles ``q`` (0..100) of the newest values (s); NaN before any."""
        with self._lock:
            data = self._values[:min(self.count, self._values.size)].copy()
        if not data.size:
            return tuple(math.nan for _ in q)
        return tuple(float(v) for v in np.percentile(data, q))
