"""
Real time with a deterministic transport delay: apply the answer to the sample D ticks old.

The real-time side of the step protocol (:mod:`piezo_force_control.loop.protocol`) for a stage
whose loop reads a sample and writes a voltage once per period (the real-time plant and the
stage bridge). :class:`~piezo_force_control.loop.protocol.NewestCommand` applies whatever command
came last, so the delay between a sample and the period its answer is applied over is one
period when the answer is quick and two or more when it is late: it jitters with the
answers' latency. :class:`DelayedCommand` makes it exactly D periods, the ``transport_delay``
the offline runner models and the discrete law designs for (DEVELOPERS.md, "A deterministic
delay in real time"): at tick n the voltage held over ``[t_n, t_n+1]`` is the command answering
the sample sent at tick n - D, found by its stamp; when that answer has not come, the voltage
applied last is held (a miss, counted), so a late command is never applied out of turn. When
the command applied last came with a plan (the law's own commands for the periods after it,
``plan_periods``), a miss plays the plan's next command instead of holding, until the plan is
used up (then its last command is held).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
import math
import threading

from piezo_force_control.loop.protocol import Decision, NewestCommand

STAMP_TOLERANCE = 1e-6
"""s: a command answers a sample when their stamps agree to this (float seconds of ns stamps
differ by float rounding, under 0.25 us at today's epoch; periods are >= 50 us)."""


class DelayedCommand:
    """
    Apply at tick n the command answering the sample sent at tick n - D; hold it on a miss.

    Call :meth:`tick` once per period, before the period's sample is published, with that
    sample's stamp (s; None when the tick sends no sample). Commands (:meth:`offer`) are
    filed by the stamp of the sample they answer, in any order; one that answers a sample
    whose turn has passed is late, one that answers no sample of the last D ticks is foreign:
    both are counted and dropped, as are non-finite ones. A second answer to the same sample
    supersedes the first (the controller's safe voltage after a fault it found in it), also
    when that sample's command is the one held, and drops the first one's plan. Without a
    command the gate gives ``safe_voltage``; the held command expires ``timeout`` seconds of
    receipt time after it came (watchdog: then ``safe_voltage``), and so does its plan.
    :meth:`offer_plan` files a plan (or :meth:`offer` with ``plan``): the commands for the
    periods after its sample's, played on the misses that follow that command, one per
    period. :meth:`void` forgets every command and plan, held or filed, after a device error
    or reconnection. Thread-safe (commands arrive on the ROS executor, the loop ticks on its
    own).

    Parameters
    ----------
    delay : int
        D (control periods), >= 1: the sample a command answers and the period it is applied
        over are D ticks apart (a loop that reads, then writes, cannot apply the answer to the
        sample it has just read).
    safe_voltage : float
        Voltage (V) while no valid, fresh command is held.
    timeout : float
        Watchdog (s): the longest time a command is applied after its receipt.

    Raises
    ------
    ValueError
        If ``delay`` is not an integer >= 1, ``safe_voltage`` not finite or ``timeout`` not
        > 0.

    """

    def __init__(self, delay: int, safe_voltage: float, timeout: float) -> None:
        if isinstance(delay, bool) or int(delay) != delay or delay < 1:
            raise ValueError(f'transport_delay = {delay!r} must be an integer >= 1 (periods) '
                             'for the delayed command gate')
        if not (math.isfinite(safe_voltage) and timeout > 0.0):
            raise ValueError(f'safe_voltage {safe_voltage!r} must be finite and timeout '
                             f'{timeout!r} > 0 s')
        self.delay = int(delay)
        self.safe_voltage = float(safe_voltage)
        self.timeout = float(timeout)
        self._lock = threading.Lock()
        self._sent: deque[float | None] = deque(maxlen=self.delay)  # stamps of the last D ticks
        # sample stamp: (voltage, receipt, effort); the held one: (stamp, voltage, receipt, effort)
        self._filed: dict[float, tuple[float, float, float]] = {}
        self._held: tuple[float, float, float, float] | None = None
        self._due = -math.inf  # stamp of the newest sample whose turn has come
        self._void = -math.inf  # void(): only samples after this count again
        self._expired = False
        self._plans: dict[float, tuple[tuple[float, float], ...]] = {}  # stamp: plan
        self._plan: tuple[tuple[float, float], ...] = ()  # of the command applied last
        self._played = 0  # how much of it the misses since have played
        self.counters = {'accepted': 0, 'applied': 0, 'missed': 0, 'late': 0, 'foreign': 0,
                         'non_finite': 0, 'watchdog': 0, 'planned': 0}

    def offer(self, stamp: float, voltage: float, now: float, effort: float = math.nan,
              plan: Sequence[tuple[float, float]] | None = None) -> bool:
        """
        File the command ``voltage`` (V) answering the sample stamped ``stamp`` (s).

        ``now`` (s) is its receipt time, on the clock of :meth:`tick`'s ``now``; ``effort``
        (N) the effort T the command carries, returned with it by :meth:`tick`; ``plan``
        its plan, as in :meth:`offer_plan` (None: a plan filed for the sample before its
        command stays; a command that supersedes another drops the other's plan). Returns
        True if it was filed (or superseded the held command's voltage).
        """
        with self._lock:
            if not (math.isfinite(voltage) and math.isfinite(stamp)):
                self.counters['non_finite'] += 1
                return False
            if stamp <= self._void + STAMP_TOLERANCE:
                self.counters['late'] += 1
                return False
            checked = self._checked(plan)
            held = self._held
            if held is not None and abs(stamp - held[0]) <= STAMP_TOLERANCE:
                self._held = (held[0], voltage, now, effort)  # the held sample answered again
                self._expired = False
                self._plan, self._played = checked or (), 0
                self.counters['accepted'] += 1
                return True
            for sent in self._sent:
                if sent is not None and abs(stamp - sent) <= STAMP_TOLERANCE:
                    if sent in self._filed:  # a second answer: the first one's plan goes
                        self._plans.pop(sent, None)
                    self._filed[sent] = (voltage, now, effort)
                    if checked:
                        self._plans[sent] = checked
                    self.counters['accepted'] += 1
                    return True
            self.counters['late' if stamp <= self._due + STAMP_TOLERANCE else 'foreign'] += 1
            return False

    def offer_plan(self, stamp: float, plan: Sequence[tuple[float, float]]) -> bool:
        """
        File the plan of the command answering the sample stamped ``stamp`` (s).

        ``plan`` is the commands (voltage V, effort N) the controller would send for the
        periods after that command's, in order; it may come before or after the command
        (another topic). A plan with a non-finite value is dropped (counted), as is one for
        a sample that is neither filed, about to be, nor the one held. Returns True if filed.
        """
        with self._lock:
            checked = self._checked(plan)
            if checked is None:
                self.counters['non_finite'] += 1
                return False
            held = self._held
            if held is not None and abs(stamp - held[0]) <= STAMP_TOLERANCE:
                if self._played == 0:
                    self._plan = checked  # in after its command was applied: still of use
                return True
            for sent in self._sent:
                if sent is not None and abs(stamp - sent) <= STAMP_TOLERANCE:
                    self._plans[sent] = checked
                    return True
            return False

    @staticmethod
    def _checked(plan: Sequence[tuple[float, float]] | None,
                 ) -> tuple[tuple[float, float], ...] | None:
        """Return ``plan`` as a tuple of finite (voltage, effort), () for none, None if bad."""
        if not plan:
            return ()
        checked = tuple((float(v), float(e)) for v, e in plan)
        if not all(math.isfinite(v) and math.isfinite(e) for v, e in checked):
            return None
        return checked

    def tick(self, now: float, stamp: float | None = None) -> Decision:
        """
        Return the voltage to hold over the period starting ``now`` (s); record ``stamp``.

        ``stamp`` (s) is the sample this tick sends (None: none). The command due is the one
        answering the sample of D ticks before; ``reason`` is ``command`` when it is applied;
        when it has not come (a miss), ``planned`` when the next command of the last applied
        command's plan is applied, else ``held`` (the command applied last is held);
        ``no command`` before any was applied and ``watchdog`` once the held one is older than
        ``timeout``.
        """
        with self._lock:
            due = self._sent[0] if len(self._sent) == self.delay else None
            self._sent.append(stamp)
            missed = False
            if due is not None:
                self._due = due
                answer = self._filed.pop(due, None)
                if answer is None:
                    self.counters['missed'] += 1
                    missed = True
                else:
                    self._held = (due, *answer)
                    self._expired = False
                    self._plan, self._played = self._plans.pop(due, ()), 0
                    self.counters['applied'] += 1
                for older in [s for s in self._filed if s < due]:
                    del self._filed[older]  # cannot happen (filed only inside the window)
                for older in [s for s in self._plans if s <= due]:
                    del self._plans[older]  # plans of commands that never came
            held = self._held
            if held is None:
                return Decision(self.safe_voltage, 'no command')
            if now - held[2] > self.timeout:
                if not self._expired:
                    self._expired = True
                    self.counters['watchdog'] += 1
                return Decision(self.safe_voltage, 'watchdog')
            if missed and self._played < len(self._plan):
                voltage, effort = self._plan[self._played]
                self._played += 1
                self._held = (held[0], voltage, held[2], effort)
                self.counters['planned'] += 1
                return Decision(voltage, 'planned', effort)
            return Decision(held[1], 'command' if held[0] == due else 'held', held[3])

    def void(self, stamp: float) -> None:
        """Forget every command; accept only commands answering samples after ``stamp`` (s)."""
        with self._lock:
            self._held = None
            self._filed.clear()
            self._plans.clear()
            self._plan, self._played = (), 0
            self._void = max(self._void, stamp)


def command_gate(delay: int, safe_voltage: float,
                 timeout: float) -> NewestCommand | DelayedCommand:
    """
    Return the real-time command gate for a ``transport_delay`` of ``delay`` periods.

    0: :class:`~piezo_force_control.loop.protocol.NewestCommand` (apply each command as soon as it
    is in: the delay jitters with the answers' latency); D >= 1: :class:`DelayedCommand`
    (exactly D periods, a miss holds the last command).
    """
    if delay == 0:
        return NewestCommand(safe_voltage, timeout)
    return DelayedCommand(delay, safe_voltage, timeout)
