"""
The controller's safety layer: force limit, non-finite guard and fault latch (ROS-free).

The paper's premise is that an uncontrolled force damages the object, so the controller must
make it impossible in software whatever arrives on its topics. The decision logic is ROS-free;
the node only feeds it values and times:

* :class:`SafetySupervisor` (here) latches a fault (with its reason) when the measured force
  exceeds ``force_limit``, when an input is not finite, or when an input stopped (no new value
  for longer than the watchdog timeout). While latched the controller commands
  ``safe_voltage`` (default: full retract, ``voltage_min``) with every integrator reset. Only
  :meth:`SafetySupervisor.reset` clears the latch, and it refuses while a condition persists.
* :class:`~piezo_force_control.supervision.watchdog.Watchdog` keeps, for each watched input,
  when its newest new finite value arrived: an input is stale when no new value of it has
  arrived for longer than the timeout (the rule, with the timeout of each mode, is in its
  docstring).
* :class:`~piezo_force_control.laws.slew.SlewLimiter` (applied by ``ForceController``) bounds
  the voltage change per period (``slew_rate``, V/s; 0 = off).
* :func:`~piezo_force_control.supervision.status.summarize` turns the state into the OK /
  WARN / ERROR line of ``/diagnostics``.

Times are seconds on any monotonic base the caller chooses (the node uses its monotonic wall
clock in both modes, since simulated time stops with a stalled lockstep loop); only
differences matter.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
import math
from typing import Any

from piezo_force_control.params.spec import p as _p, ParamSpec
from piezo_force_control.supervision.watchdog import Watchdog, watchdog_timeout


PARAMS: tuple[ParamSpec, ...] = (
    _p('force_limit', 0.5, 'N', 'Measured force above which the controller latches a fault and '
       'commands safe_voltage until reset_fault; must exceed force_setpoint', low=0.0,
       low_open=True),
    _p('safe_voltage', -20.0, 'V', 'Voltage commanded while a fault is latched (default: full '
       'retract = voltage_min); inside [voltage_min, voltage_max]'),
)
"""The force limit (N) and the safe voltage (V) of :class:`SafetyConfig`."""

WATCHED = ('force', 'position', 'velocity', 'disturbance')
"""Inputs whose age the watchdog checks: the ones every control step reads."""

SETPOINT = 'force_setpoint'
"""The setpoint input: checked for finiteness, not for age (it is sent once, latched)."""


def _finite(name: str, value: float, positive: bool = False) -> float:
    value = float(value)
    if not math.isfinite(value) or (positive and not value > 0.0):
        raise ValueError(f'{name} = {value!r} must be finite{" and > 0" if positive else ""}')
    return value


@dataclass(frozen=True)
class SafetyConfig:
    """
    Limits of the safety layer.

    Attributes
    ----------
    force_limit : float
        Largest measured force (N) accepted; above it the fault latches. > 0.
    safe_voltage : float
        Voltage (V) commanded while a fault is latched, inside the amplifier range.
    voltage_min, voltage_max : float
        Amplifier range (V).
    watchdog_timeout : float
        Longest wall time (s) without a new value of a watched input before the fault
        latches (:class:`~piezo_force_control.supervision.watchdog.Watchdog`). > 0.

    """

    force_limit: float
    safe_voltage: float
    voltage_min: float
    voltage_max: float
    watchdog_timeout: float

    def __post_init__(self) -> None:
        _finite('force_limit', self.force_limit, positive=True)
        _finite('watchdog_timeout', self.watchdog_timeout, positive=True)
        low = _finite('voltage_min', self.voltage_min)
        high = _finite('voltage_max', self.voltage_max)
        if not low < high:
            raise ValueError(f'voltage_min = {low!r} V must be below voltage_max = {high!r} V')
        safe = _finite('safe_voltage', self.safe_voltage)
        if not low <= safe <= high:
            raise ValueError(f'safe_voltage = {safe!r} V must lie inside the amplifier range '
                             f'[{low:g}, {high:g}] V')

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> SafetyConfig:
        """
        Build from the ``force_controller`` parameter set (see :mod:`.params`).

        The watchdog timeout is
        :func:`~piezo_force_control.supervision.watchdog.watchdog_timeout` of the set.
        """
        timeout = watchdog_timeout(values)
        return cls(float(values['force_limit']), float(values['safe_voltage']),
                   float(values['voltage_min']), float(values['voltage_max']), timeout)


class SafetySupervisor:
    """
    Decide, for every step and every tick of the watchdog, whether control may run.

    The fault latches on the first of: a non-finite value on any input (it is never used), a
    measured force above ``force_limit``, or (once every watched input has arrived) a watched
    input without a new value for longer than the watchdog timeout
    (:class:`~piezo_force_control.supervision.watchdog.Watchdog`: the rule). The first reason
    is kept until :meth:`reset` succeeds.

    Parameters
    ----------
    config : SafetyConfig
        Limits.
    watched : iterable of str
        Inputs the watchdog checks for age (default :data:`WATCHED`); ``force`` must be one.
    others : iterable of str
        Further inputs that are only checked for finiteness (default: the setpoint).

    """

    def __init__(self, config: SafetyConfig, watched: Iterable[str] = WATCHED,
                 others: Iterable[str] = (SETPOINT,)) -> None:
        self.config = config
        self.watchdog = Watchdog(watched, config.watchdog_timeout)
        if 'force' not in self.watchdog.names:
            raise ValueError('the watched inputs must include force')
        self._latest: dict[str, float] = {name: math.nan
                                          for name in (*self.watchdog.names, *others)}
        self._bad: dict[str, bool] = {name: False for name in self._latest}
        self.latched = False
        self.reason = ''
        self.latched_at: float | None = None
        self.faults = 0

    # -- configuration ---------------------------------------------------------------------

    def apply(self, config: SafetyConfig) -> None:
        """Take new limits; they act from the next check."""
        self.config = config
        self.watchdog.timeout = config.watchdog_timeout

    @property
    def armed(self) -> bool:
        """Return True once every watched input has arrived: the watchdog then runs."""
        return self.watchdog.complete

    # -- inputs ----------------------------------------------------------------------------

    def observe(self, name: str, value: float, time: float,
                stamp: int | None = None) -> str | None:
        """
        Record a value of input ``name`` received at ``time`` (s), stamped ``stamp`` (ns).

        A non-finite value is kept as "the latest value" (so that a reset is refused until a
        finite one follows) but never fed to the watchdog, and it latches the fault.

        Returns
        -------
        str or None
            The reason if this value latched the fault now, else None.

        """
        self._latest[name] = value
        if math.isfinite(value):
            self._bad[name] = False
            self.watchdog.feed(name, time, stamp)
            return None
        self._bad[name] = True
        return self.trip(f'non-finite {name}: {value!r} (never used)', time)

    def check_step(self, now: float, watchdog: bool = True) -> str | None:
        """
        Check the conditions of a control step at ``now`` (s), with the latest inputs.

        ``watchdog`` False leaves the ages out (the caller cannot judge silence now).

        Returns
        -------
        str or None
            The reason if the fault latched now, else None.

        """
        if not (self._any_bad() or self._latest['force'] > self.config.force_limit
                or (watchdog and self._any_stale(now))):
            return None  # the fast path of every normal step
        reasons = self.conditions(now, watchdog)
        return self.trip(reasons[0], now) if reasons else None

    def _any_bad(self) -> bool:
        return any(self._bad.values())

    def _any_stale(self, now: float) -> bool:
        return self.armed and bool(self.watchdog.stale(now))

    def check_watchdog(self, now: float) -> str | None:
        """
        Check only the ages of the watched inputs (for a wall-clock timer) at ``now`` (s).

        Returns
        -------
        str or None
            The reason if the fault latched now, else None.

        """
        reasons = self._stale_reasons(now)
        return self.trip(reasons[0], now) if reasons else None

    def _stale_reasons(self, now: float) -> list[str]:
        if not self.armed:
            return []
        timeout = self.watchdog.timeout
        # Oldest first: when one input stops, the loop stops and the others follow it.
        stale = sorted(self.watchdog.stale(now), key=lambda item: -item[1])
        return [f'stale {name}: no new finite value for {age * 1e3:.3g} ms '
                f'(watchdog {timeout * 1e3:.3g} ms)' for name, age in stale]

    def conditions(self, now: float, watchdog: bool = True) -> list[str]:
        """
        Return every unsafe condition that holds at ``now`` (s): what a reset must wait for.

        Inputs that never arrived count only when at least one watched input has arrived;
        ``watchdog`` False leaves the stale inputs out.
        """
        reasons = [f'non-finite {name}: latest value {self._latest[name]!r}'
                   for name, bad in self._bad.items() if bad]
        force = self._latest['force']
        if force > self.config.force_limit:
            reasons.append(f'force {force:.6g} N above force_limit '
                           f'{self.config.force_limit:g} N')
        if watchdog:
            reasons += self._stale_reasons(now)
        missing = self.watchdog.missing()
        if missing and len(missing) < len(self.watchdog.names):
            reasons.append(f'no value yet on {", ".join(missing)}')
        return reasons

    # -- latch -----------------------------------------------------------------------------

    def trip(self, reason: str, now: float) -> str | None:
        """
        Latch the fault with ``reason`` at ``now`` (s) unless it is latched already.

        Returns
        -------
        str or None
            ``reason`` if the fault latched now, None if it was latched before (the first
            reason is kept).

        """
        if self.latched:
            return None
        self.latched = True
        self.reason = reason
        self.latched_at = now
        self.faults += 1
        return reason

    def reset(self, now: float) -> tuple[bool, str]:
        """
        Clear the latched fault if no unsafe condition holds at ``now`` (s).

        Returns
        -------
        tuple of (bool, str)
            Success and a message: what was cleared, or why the reset is refused.

        """
        if not self.latched:
            return True, 'no fault latched'
        reasons = self.conditions(now)
        if not self.armed:
            reasons.append('not every input has arrived yet: ' + ', '.join(
                self.watchdog.missing()))
        if reasons:
            return False, 'reset refused: ' + '; '.join(reasons)
        cleared = self.reason
        self.latched = False
        self.reason = ''
        self.latched_at = None
        return True, f'fault cleared (was: {cleared})'
