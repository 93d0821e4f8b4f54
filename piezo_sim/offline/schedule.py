"""
The timing of a real-time run for the offline twin, per tick: :class:`Schedule`.

A seeded :class:`Timing` model draws one (answer latency, misses, late terms, stalls, tick
jitter).

:func:`piezo_sim.offline.twin.simulate_realtime` runs a system through a schedule;
:func:`piezo_sim.offline.bag_schedule.schedule_from_bag` takes one from a real-time bag.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

EPOCH_NS = 1_700_000_000 * 1_000_000_000
"""ns: stamps of a twin run start here, like the system time that stamps real-time samples."""

NEVER = math.inf
"""A latency that never arrives (s)."""


@dataclass(frozen=True)
class Schedule:
    """
    The timing of a real-time run, per tick (arrays of equal length, times in s).

    Attributes
    ----------
    stamps : ndarray of int
        Stamp of each tick's sample (ns, the plant's clock).
    handled : ndarray
        Time the controller handles the tick's sample (s, >= the stamp; a stall delays it).
    answered : ndarray
        Time its answer reaches the gate (s; ``inf``: never).
    terms_late : ndarray of bool
        The observer's terms of the tick's step reach the controller only after the next
        sample (the controller then continues or holds its newest estimate).
    terms_lost : ndarray of bool, optional
        The terms of the tick's step never reach the controller (it was not up yet).
    controller_from, observer_from : int
        The first tick whose sample the controller (the observer) gets: a node that starts
        after the stage misses the samples before.
    skipped : ndarray of bool, optional
        Samples the controller never answers (it was behind and took a newer one first).
    terms_at : ndarray, optional
        Time (s) the terms of each step reach the controller (NaN: by ``terms_late``).

    """

    stamps: np.ndarray
    handled: np.ndarray
    answered: np.ndarray
    terms_late: np.ndarray
    terms_lost: np.ndarray | None = None
    controller_from: int = 0
    observer_from: int = 0
    skipped: np.ndarray | None = None
    terms_at: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.stamps)
        for name in ('terms_lost', 'skipped'):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(n, dtype=bool))
        if self.terms_at is None:
            object.__setattr__(self, 'terms_at', np.full(n, math.nan))
        for name in ('handled', 'answered', 'terms_late', 'terms_lost', 'skipped',
                     'terms_at'):
            if len(getattr(self, name)) != n:
                raise ValueError(f'Schedule.{name} has {len(getattr(self, name))} ticks, '
                                 f'stamps {n}')
        if n > 1 and not np.all(np.diff(self.stamps) > 0):
            raise ValueError('Schedule.stamps must increase')

    @property
    def times(self) -> np.ndarray:
        """Return the stamps in s."""
        return self.stamps * 1e-9

    def __len__(self) -> int:
        return len(self.stamps)

    def misses(self, delay: int) -> float:
        """Return the share of answers not in at their tick, ``delay`` ticks later."""
        n = len(self) - delay
        if n <= 0:
            return 0.0
        due = self.times[delay:]
        return float(np.mean(self.answered[:n] > due))


@dataclass(frozen=True)
class Timing:
    """
    A seeded model of real-time timing (see :class:`Schedule`), drawn by :meth:`schedule`.

    Parameters
    ----------
    latency : float
        Answer latency (s) from a sample's stamp to its answer at the gate, when on time.
    misses : float
        Probability in [0, 1] that an answer comes too late for its tick (it reaches the gate
        ``transport_delay`` + 1 periods after its sample: the gate drops it as late).
    late_terms : float
        Probability in [0, 1] that a step's observer terms reach the controller after the
        next sample.
    stall : float
        Length (s) of each stall of the control processes (controller and observer): the
        samples that come meanwhile are handled when it ends; 0: none.
    stall_every : float
        Time (s) between the starts of two stalls (the first one after ``stall_every``).
    jitter : float
        Standard deviation (s) of the ticks' stamps around the nominal grid (clipped to a
        third of a period, so that stamps stay in order).
    seed : int
        Seed of the random draws.

    """

    latency: float = 0.0
    misses: float = 0.0
    late_terms: float = 0.0
    stall: float = 0.0
    stall_every: float = 1.0
    jitter: float = 0.0
    seed: int = 1

    def __post_init__(self) -> None:
        for name in ('misses', 'late_terms'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f'Timing.{name} = {value!r} must be a probability in [0, 1]')
        for name in ('latency', 'stall', 'jitter'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'Timing.{name} = {value!r} must be finite and >= 0 s')
        if not self.stall_every > 0.0:
            raise ValueError(f'Timing.stall_every = {self.stall_every!r} must be > 0 s')

    def schedule(self, steps: int, period: float, delay: int) -> Schedule:
        """Return the schedule of ``steps`` ticks of ``period`` (s), ``delay`` periods."""
        rng = np.random.default_rng(self.seed)
        ns = 1e-9
        period_ns = int(round(period / ns))
        jitter = np.clip(rng.normal(0.0, self.jitter, steps) if self.jitter else
                         np.zeros(steps), -period / 3.0, period / 3.0)
        # Integer ns throughout: a stall's end and a tick compare exactly.
        stamps = EPOCH_NS + np.arange(steps, dtype=np.int64) * period_ns + np.round(
            jitter / ns).astype(np.int64)
        handled_ns = stamps.copy()
        if self.stall > 0.0:
            every, length = int(round(self.stall_every / ns)), int(round(self.stall / ns))
            start = every
            while start < steps * period_ns:
                since = stamps - EPOCH_NS
                handled_ns[(since >= start) & (since < start + length)] = (
                    EPOCH_NS + start + length)
                start += every
        handled = handled_ns * ns
        miss = rng.random(steps) < self.misses
        late_due = (stamps + (delay + 1) * period_ns) * ns  # after the tick of its turn
        answered = np.where(miss, np.maximum(handled, late_due), handled + self.latency)
        terms_late = rng.random(steps) < self.late_terms
        return Schedule(stamps, handled, answered, terms_late)
