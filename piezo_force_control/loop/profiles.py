"""
Setpoint profiles: the desired force F_d as a function of the step's stamp.

A profile is a piecewise-linear curve through breakpoints ``(t_i, F_i)`` plus an optional sine
``A sin(2 pi f t)``; t (s) counts from the first step the profile controls. Two breakpoints at
the same time make a step, so one table expresses a step, a ramp, a load-hold-unload cycle
and, with the sine, a sinusoidal load. The
:class:`~piezo_force_control.loop.control_loop.ControlLoop` evaluates the profile at the stamp of
every step it answers, so a node and the offline runner, which feed it the same stamps, play the
same setpoints bit for bit.

Parameters (``force_controller``, :mod:`piezo_force_control.params`): ``profile.times`` (s),
``profile.forces`` (N), ``profile.sine_amplitude`` (N), ``profile.sine_frequency`` (Hz),
``profile.max_rate`` (N/s). :func:`check` rejects, before the profile starts, a profile that
leaves ``[0, force_limit)`` or whose ramps (or sine) are faster than ``profile.max_rate``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

import numpy as np
from piezo_force_control.params.spec import p as _p, ParamSpec


PARAMS: tuple[ParamSpec, ...] = (
    _p('profile.times', [], 's', 'Setpoint profile breakpoint times from the first controlled '
       'step (non-decreasing; equal neighbours make a step; empty: constant force_setpoint)',
       low=0.0, group='profile'),
    _p('profile.forces', [], 'N', 'Setpoint profile forces at profile.times (linear between, '
       'end values held)', low=0.0, group='profile'),
    _p('profile.sine_amplitude', 0.0, 'N', 'Sine added to the profile (alone: around '
       'force_setpoint)', low=0.0),
    _p('profile.sine_frequency', 0.0, 'Hz', 'Frequency of the profile sine', low=0.0),
    _p('profile.max_rate', 5.0, 'N/s', 'Fastest force ramp the stage follows: a profile '
       'ramping faster is rejected', low=0.0, low_open=True),
)
"""The ``profile.*`` rows of :func:`from_params`."""

PARAMETERS = ('profile.times', 'profile.forces', 'profile.sine_amplitude',
              'profile.sine_frequency')
"""The ``force_controller`` parameters that define a profile (``bag_recorder`` notes them)."""


@dataclass(frozen=True)
class Profile:
    """
    Piecewise-linear force profile with an optional sine on top.

    ``F_d(t) = interp(t; times, forces) + A sin(2 pi f t)``; before ``times[0]`` and after
    ``times[-1]`` the end values hold.

    Parameters
    ----------
    times : tuple of float
        Breakpoint times t_i (s), non-decreasing, first >= 0; equal neighbours make a step.
    forces : tuple of float
        Force F_i (N) at each breakpoint.
    sine_amplitude : float
        A (N), >= 0.
    sine_frequency : float
        f (Hz), >= 0.

    """

    times: tuple[float, ...]
    forces: tuple[float, ...]
    sine_amplitude: float = 0.0
    sine_frequency: float = 0.0

    def __post_init__(self) -> None:
        if len(self.times) != len(self.forces) or not self.times:
            raise ValueError(f'profile.times ({len(self.times)} values) and profile.forces '
                             f'({len(self.forces)} values) must be non-empty and of equal length')
        values = (*self.times, *self.forces, self.sine_amplitude, self.sine_frequency)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f'profile values must be finite: {values!r}')
        if self.times[0] < 0.0 or any(b < a for a, b in zip(self.times, self.times[1:])):
            raise ValueError(f'profile.times = {list(self.times)!r} must start at >= 0 s and '
                             'never decrease')
        if self.sine_amplitude < 0.0 or self.sine_frequency < 0.0:
            raise ValueError('profile.sine_amplitude and profile.sine_frequency must be >= 0')

    def __call__(self, time: float) -> float:
        """Return F_d (N) at ``time`` (s) from the profile's start."""
        times, forces = self.times, self.forces
        if time <= times[0]:
            force = forces[0]
        elif time >= times[-1]:
            force = forces[-1]
        else:
            i = int(np.searchsorted(times, time, side='right'))  # times[i-1] <= t < times[i]
            t0, t1 = times[i - 1], times[i]
            force = forces[i - 1] + (forces[i] - forces[i - 1]) * (time - t0) / (t1 - t0)
        if self.sine_amplitude:
            force += self.sine_amplitude * math.sin(2.0 * math.pi * self.sine_frequency * time)
        return force

    def peak(self) -> float:
        """Return the largest force (N) the profile can reach: max F_i + A."""
        return max(self.forces) + self.sine_amplitude

    def trough(self) -> float:
        """Return the smallest force (N) the profile can reach: min F_i - A."""
        return min(self.forces) - self.sine_amplitude

    def max_rate(self) -> float:
        """
        Return the steepest ramp (N/s): the largest segment slope plus the sine's ``2 pi f A``.

        Steps (two breakpoints at one time) are not ramps and do not count.
        """
        slopes = [abs(f1 - f0) / (t1 - t0) for t0, t1, f0, f1 in
                  zip(self.times, self.times[1:], self.forces, self.forces[1:]) if t1 > t0]
        return max(slopes, default=0.0) + 2.0 * math.pi * self.sine_frequency * self.sine_amplitude


def step(initial: float, final: float, at: float) -> Profile:
    """Return a step from ``initial`` to ``final`` (N) at time ``at`` (s)."""
    return Profile((0.0, at, at), (initial, initial, final))


def ramp(initial: float, final: float, start: float, duration: float) -> Profile:
    """Return a ramp from ``initial`` to ``final`` (N) over ``[start, start + duration]`` (s)."""
    return Profile((0.0, start, start + duration), (initial, initial, final))


def sine(mean: float, amplitude: float, frequency: float) -> Profile:
    """Return ``mean + amplitude sin(2 pi frequency t)`` (N)."""
    return Profile((0.0,), (mean,), amplitude, frequency)


def load_hold_unload(force: float, load: float, hold: float, unload: float,
                     start: float = 0.0, rest: float = 0.0) -> Profile:
    """Return ``rest`` (N), a ramp to ``force`` (N) over ``load``, ``hold``, ``unload`` (s)."""
    t1 = start + load
    t2 = t1 + hold
    return Profile((0.0, start, t1, t2, t2 + unload), (rest, rest, force, force, rest))


def from_params(values: Mapping[str, Any]) -> Profile | None:
    """Return the profile of a ``force_controller`` parameter set, or None (constant F_d)."""
    times: Sequence[float] = values.get('profile.times', [])
    forces: Sequence[float] = values.get('profile.forces', [])
    amplitude = float(values.get('profile.sine_amplitude', 0.0))
    if not times and not forces and amplitude == 0.0:
        return None
    if not times and not forces:
        times, forces = [0.0], [float(values['force_setpoint'])]
    return Profile(tuple(float(t) for t in times), tuple(float(f) for f in forces), amplitude,
                   float(values.get('profile.sine_frequency', 0.0)))


def check(values: Mapping[str, Any]) -> str | None:
    """
    Return why the profile of a parameter set cannot be played, or None if it can.

    Reasons: malformed breakpoints; a force at or above ``force_limit`` or below 0 N; a ramp
    (segment slope plus sine slope) faster than ``profile.max_rate`` (N/s), the fastest force
    change the stage follows.
    """
    try:
        profile = from_params(values)
    except ValueError as error:
        return str(error)
    if profile is None:
        return None
    limit = float(values['force_limit'])
    if not profile.peak() < limit:
        return (f'the profile reaches {profile.peak():g} N, not below force_limit '
                f'{limit:g} N')
    if profile.trough() < 0.0:
        return f'the profile reaches {profile.trough():g} N, below 0 N (the tip cannot pull)'
    fastest = float(values['profile.max_rate'])
    if profile.max_rate() > fastest:
        return (f'the profile ramps at {profile.max_rate():g} N/s, faster than the stage '
                f'follows (profile.max_rate = {fastest:g} N/s)')
    return None
