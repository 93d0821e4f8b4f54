"""
The bridge loop's pure logic: command gate with watchdog, deadline clock, latency statistics.

ROS-free and clock-free (every method takes the time it acts at), so each rule is
unit-tested without sockets or sleeps; :class:`piezo_force_control.hardware.bridge.StageBridge`
combines them with a driver, and the ``stage_bridge`` node adds the topics.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import threading

import numpy as np


@dataclass(frozen=True)
class Decision:
    """The voltage (V) to apply and why: ``command``, ``no command yet``, ``watchdog``..."""

    voltage: float
    reason: str

    @property
    def safe(self) -> bool:
        """Return True when this is the safe voltage, not a command."""
        return self.reason != 'command'


class CommandGate:
    """
    Keep the newest valid command; give the safe voltage when there is none or it is stale.

    A command is accepted when its voltage is finite and its stamp (the sample time it
    answers, s) is later than every stamp accepted before (older or repeated stamps are
    out of order and ignored). Without an accepted command for ``timeout`` seconds of
    receipt time the gate answers ``safe_voltage`` (its own watchdog). :meth:`void` forgets
    the command after a device error or reconnection: only a command answering a later sample
    counts again. Thread-safe (commands arrive on the ROS executor, the loop asks on its own).

    Parameters
    ----------
    safe_voltage : float
        Voltage (V) while no valid, fresh command is held.
    timeout : float
        Watchdog (s): the longest time a command is applied after its receipt.

    """

    def __init__(self, safe_voltage: float, timeout: float) -> None:
        if not (math.isfinite(safe_voltage) and timeout > 0.0):
            raise ValueError(f'safe_voltage {safe_voltage!r} must be finite and timeout '
                             f'{timeout!r} > 0 s')
        self.safe_voltage = safe_voltage
        self.timeout = timeout
        self._lock = threading.Lock()
        self._stamp = -math.inf
        self._voltage: float | None = None
        self._received = -math.inf
        self.counters = {'accepted': 0, 'out_of_order': 0, 'non_finite': 0, 'watchdog': 0}
        self._expired = False

    def offer(self, stamp: float, voltage: float, now: float) -> bool:
        """Take the command ``voltage`` (V) answering sample ``stamp`` (s), received ``now``."""
        with self._lock:
            if not (math.isfinite(voltage) and math.isfinite(stamp)):
                self.counters['non_finite'] += 1
                return False
            if not stamp > self._stamp:
                self.counters['out_of_order'] += 1
                return False
            self._stamp, self._voltage, self._received = stamp, voltage, now
            self._expired = False
            self.counters['accepted'] += 1
            return True

    def void(self, stamp: float) -> None:
        """Forget the command; accept only commands answering samples after ``stamp`` (s)."""
        with self._lock:
            self._voltage = None
            self._stamp = max(self._stamp, stamp)

    def decide(self, now: float) -> Decision:
        """Return the voltage to apply at ``now`` (s, the receipt clock of :meth:`offer`)."""
        with self._lock:
            if self._voltage is None:
                return Decision(self.safe_voltage, 'no command')
            if now - self._received > self.timeout:
                if not self._expired:
                    self._expired = True
                    self.counters['watchdog'] += 1
                return Decision(self.safe_voltage, 'watchdog')
            return Decision(self._voltage, 'command')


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

    def percentiles(self, *q: float) -> tuple[float, ...]:
        """Return the percentiles ``q`` (0..100) of the newest values (s); NaN before any."""
        with self._lock:
            data = self._values[:min(self.count, self._values.size)].copy()
        if not data.size:
            return tuple(math.nan for _ in q)
        return tuple(float(v) for v in np.percentile(data, q))
