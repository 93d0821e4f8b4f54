"""
The real-time plant's timing record: ticks, command latency, misses, and the line that says it.

ROS-free: :class:`TimingRecord` is filled by the ``plant_sim`` node's real-time loop and read at
``end_time`` (:meth:`TimingRecord.report`, logged by the node).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from piezo_force_control.hardware.loop import LatencyStats


class TimingRecord:
    """
    What the real-time plant measured of its own loop.

    Parameters
    ----------
    period_ns : int
        Nominal control period (ns).
    delay : int
        ``transport_delay`` D (periods); 0: the newest command is applied.

    """

    def __init__(self, period_ns: int, delay: int) -> None:
        self.period_ns = period_ns
        self.delay = delay
        self.latency = LatencyStats()  # s, from a sample's stamp to its answer's arrival
        self.missed = 0  # samples not answered within one period
        self.ticks: list[float] = []  # monotonic wall time (s) of every tick
        self.closed: tuple[int, int] | None = None  # tick and misses at the first applied

    def note_closed(self, counters: Mapping[str, int]) -> None:
        """Note the tick at which the gate first applied a command (the loop closes)."""
        if self.closed is None and counters['applied']:
            self.closed = (len(self.ticks), counters['missed'])

    def report(self, gate: Mapping[str, int]) -> str:
        """Return achieved rate, period jitter, command latency and the gate's counts ``gate``."""
        ticks = np.diff(np.asarray(self.ticks))
        if ticks.size < 2:
            return 'real-time: too few ticks to report'
        nominal = self.period_ns * 1e-9
        jitter = np.abs(ticks - nominal) * 1e6
        p50, p99, most = self.latency.percentiles(50.0, 99.0, 100.0)
        late = self.latency.share_above(nominal, 2.0 * nominal, 3.0 * nominal)
        return (f'real-time: {1.0 / np.mean(ticks):.1f} Hz achieved of {1.0 / nominal:.1f} Hz, '
                f'period jitter p50 {np.percentile(jitter, 50):.1f} us, '
                f'p99 {np.percentile(jitter, 99):.1f} us over {ticks.size} periods; '
                f'command latency p50 {p50 * 1e6:.0f} us, p99 {p99 * 1e6:.0f} us, '
                f'max {most * 1e6:.0f} us, above 1, 2, '
                f'3 periods: {late[0]:.2%}, {late[1]:.2%}, {late[2]:.2%}; '
                f'{self.missed} samples not answered within one period'
                + (f'; transport_delay {self.delay}: {gate["applied"]} commands applied, '
                   f'{gate["missed"]} periods held (answer not in {self.delay} periods), '
                   f'{gate["late"]} late' + self._closed_report(gate) if self.delay else ''))

    def _closed_report(self, gate: Mapping[str, int]) -> str:
        if self.closed is None:
            return '; no command applied'
        tick, missed = self.closed
        return (f'; since the first applied command: {gate["missed"] - missed} '
                f'of {len(self.ticks) - tick} periods held')
