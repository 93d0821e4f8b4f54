"""
The step protocol: which stamped message belongs to which control step (ROS-free).

Every per-step message carries the sample time t_k of the step it belongs to (its header
stamp, in ns). DDS keeps the order of messages within a topic, not across topics, and a
re-sent, duplicated, delayed or reordered message must never be taken for another step's. So
every decision here is made by stamp, never by arrival order:

* :class:`StepBook` gathers the inputs of a step (all stamped ``t_k``) and says when a step
  is complete, whether a message is a duplicate, belongs to a step already answered (a re-sent
  one, to be answered again) or to an older one (late: dropped);
* :class:`CommandGate` is the lockstep plant's side: it applies a command only to the step it
  answers;
* :class:`NewestCommand` is the real-time side (plant and stage bridge) with
  ``transport_delay`` 0: the newest command by stamp, with a watchdog; with a delay of D >= 1
  periods they use :class:`piezo_force_control.loop.delayed_command.DelayedCommand` (the answer to
  the sample D ticks old, exactly).

Stamps are integers (ns); the lockstep grid is ``t_k = k * period``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
import enum
import math
import threading
from typing import Any


class Arrival(enum.Enum):
    """What a stamped message is to the step it names."""

    NEW = 'new'                # an input of a step not answered yet
    DUPLICATE = 'duplicate'    # the same input of the same pending step again: ignored
    ANSWERED = 'answered'      # an input of the step answered last (a re-sent step)
    LATE = 'late'              # an input of a step older than the last answered: dropped


@dataclass
class Counts:
    """How many messages of each kind a book or gate has seen (for ``/diagnostics``)."""

    duplicate: int = 0
    answered: int = 0
    late: int = 0

    def add(self, arrival: Arrival) -> None:
        """Count one message that was not new."""
        if arrival is Arrival.DUPLICATE:
            self.duplicate += 1
        elif arrival is Arrival.ANSWERED:
            self.answered += 1
        elif arrival is Arrival.LATE:
            self.late += 1


class StepBook:
    """
    The pending inputs of control steps, by stamp.

    Parameters
    ----------
    names : iterable of str
        The inputs every step needs (each one message per step, stamped with the step).

    Notes
    -----
    A step is complete when every input with its stamp is in. Steps are answered in stamp
    order; when a newer step is complete, an older incomplete one can never be (in lockstep
    the plant publishes step k+1 only after step k was answered; in real time the newer
    sample supersedes it), so :meth:`take` drops it.

    """

    def __init__(self, names: Iterable[str]) -> None:
        self.names = tuple(names)
        self._names = frozenset(self.names)
        self.answered: int | None = None  # stamp (ns) of the step answered last
        self.counts = Counts()
        self._pending: dict[int, dict[str, Any]] = {}

    def put(self, name: str, stamp: int, value: Any) -> Arrival:
        """
        File input ``name`` of the step stamped ``stamp`` (ns).

        Returns
        -------
        Arrival
            NEW if it was filed; otherwise what it is (and it is not filed).

        """
        answered = self.answered
        if answered is not None and stamp <= answered:
            arrival = Arrival.ANSWERED if stamp == answered else Arrival.LATE
        else:
            inputs = self._pending.setdefault(stamp, {})
            if name in inputs:
                arrival = Arrival.DUPLICATE
            else:
                inputs[name] = value
                return Arrival.NEW
        self.counts.add(arrival)
        return arrival

    def complete(self, names: frozenset[str] | None = None) -> int | None:
        """
        Return the stamp of the newest complete pending step, or None.

        ``names`` (default: every input of the book) are the inputs a step needs now.
        """
        need = self._names if names is None else names
        best = None
        for stamp, inputs in self._pending.items():
            if inputs.keys() >= need and (best is None or stamp > best):
                best = stamp
        return best

    def pending(self, stamp: int) -> dict[str, Any]:
        """Return the inputs of step ``stamp`` that are in so far (a copy)."""
        return dict(self._pending.get(stamp, {}))

    def take(self, stamp: int) -> dict[str, Any]:
        """
        Mark step ``stamp`` answered and return its inputs; drop every older pending step.

        The inputs that are not in (an input that went stale) are missing from the result.
        """
        inputs = self._pending.pop(stamp, {})
        for older in [s for s in self._pending if s < stamp]:
            del self._pending[older]
        self.answered = stamp
        return inputs

    def reset(self) -> None:
        """Forget every pending step and the last answered one (a restart of the loop)."""
        self._pending.clear()
        self.answered = None


class CommandGate:
    """
    The plant's side of the protocol: apply a command only to the step it answers.

    The plant publishes step k, then waits (:meth:`expect`). A command stamped ``t_k`` is
    applied once; any other (a duplicate of an answered step, a late one, one for a step never
    sent) is counted and dropped.
    """

    def __init__(self) -> None:
        self.expected: int | None = None  # stamp (ns) of the step waiting for its command
        self.answered: int | None = None  # stamp (ns) of the step applied last
        self.counts = Counts()
        self.foreign = 0  # commands for a step that was never sent

    def expect(self, stamp: int) -> None:
        """Wait for the command of the step stamped ``stamp`` (ns)."""
        self.expected = stamp

    def offer(self, stamp: int) -> bool:
        """Return True if a command stamped ``stamp`` (ns) is the awaited one (then no more)."""
        expected = self.expected
        if expected is not None and stamp == expected:
            self.expected = None
            self.answered = stamp
            return True
        answered = self.answered
        if answered is not None and stamp == answered:
            self.counts.add(Arrival.ANSWERED)
        elif answered is not None and stamp < answered:
            self.counts.add(Arrival.LATE)
        else:
            self.foreign += 1
        return False


@dataclass(frozen=True)
class Decision:
    """
    The voltage (V) to apply and why.

    ``command``, ``held``, ``planned`` (a miss filled from the last command's plan),
    ``no command``, ``watchdog``.
    """

    voltage: float
    reason: str
    effort: float = math.nan  # N: the effort T the applied command carried (NaN: unknown)

    @property
    def safe(self) -> bool:
        """Return True when this is the safe voltage, not a command (applied or held)."""
        return self.reason not in ('command', 'held', 'planned')


class NewestCommand:
    """
    Real time: keep the newest valid command; give the safe voltage when none or it is stale.

    The real-time side of the step protocol (the plant and the stage bridge): a command is
    accepted when its voltage is finite and its stamp (the sample time it answers, s) is not
    older than the one accepted last. An equal stamp is a second answer to the same sample (the
    controller's safe voltage after a fault it found in that sample) and supersedes the first;
    an older stamp is out of order and ignored. Without an accepted command for ``timeout``
    seconds of receipt time the gate answers ``safe_voltage`` (its own watchdog). :meth:`void`
    forgets the command after a device error or reconnection: only a command answering a later
    sample counts again. Thread-safe (commands arrive on the ROS executor, the loop asks on its
    own).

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
        self._void = -math.inf  # void(): only samples after this count again
        self._voltage: float | None = None
        self._effort = math.nan
        self._received = -math.inf
        self.counters = {'accepted': 0, 'out_of_order': 0, 'non_finite': 0, 'watchdog': 0}
        self._expired = False

    def offer(self, stamp: float, voltage: float, now: float, effort: float = math.nan,
              plan: Sequence[tuple[float, float]] | None = None) -> bool:
        """
        Take the command ``voltage`` (V) answering sample ``stamp`` (s), received ``now``.

        ``effort`` (N), the effort T the command carries, comes back with it from
        :meth:`decide`. ``plan`` is ignored: the newest command has no turn to miss.
        """
        with self._lock:
            if not (math.isfinite(voltage) and math.isfinite(stamp)):
                self.counters['non_finite'] += 1
                return False
            if stamp < self._stamp or not stamp > self._void:
                self.counters['out_of_order'] += 1
                return False
            self._stamp, self._voltage, self._received = stamp, voltage, now
            self._effort = effort
            self._expired = False
            self.counters['accepted'] += 1
            return True

    def offer_plan(self, stamp: float, plan: Sequence[tuple[float, float]]) -> bool:
        """Return False: without a transport delay there is no turn a plan could fill."""
        return False

    def tick(self, now: float, stamp: float | None = None) -> Decision:
        """
        Return :meth:`decide` at ``now`` (s): the call of a loop's tick.

        ``stamp`` (s), the sample the tick sends, does not matter to the newest command; the
        delayed gate (:class:`piezo_force_control.loop.delayed_command.DelayedCommand`) needs it.
        """
        return self.decide(now)

    def void(self, stamp: float) -> None:
        """Forget the command; accept only commands answering samples after ``stamp`` (s)."""
        with self._lock:
            self._voltage = None
            self._void = max(self._void, stamp)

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
            return Decision(self._voltage, 'command', self._effort)
