"""
Time-varying scenario elements: input disturbances, a moving or changing object, sensor faults.

Each is a pure function of the simulation time, built from ``plant_sim`` parameters
(:mod:`piezo_force_control.params`) and used by :class:`~piezo_sim.plant.simulator.PiezoPlant`; an
empty parameter set builds None, and the plant then runs exactly as without them.

* :class:`InputDisturbance`: several harmonics ``sum A_i sin(2 pi f_i t + phi_i)``, a linear
  frequency sweep ``A sin(2 pi (f0 t' + (f1 - f0) t'^2 / (2 T)))`` for ``t' = t - t_s`` in
  ``[0, T]``, and steps (piecewise-constant values from given times), added to the input of
  the plant (eq. 30, ``d(t)``).
* :class:`EnvironmentSchedule`: the object's contact position ``x_c(t) = x_c + offset(t)``
  (piecewise linear: the object is pushed away and comes back) and its stiffness ``k_e(t)``
  (piecewise constant).
* :class:`SensorFault`: over ``[start, stop)`` the force sensor is stuck at its last reading,
  or carries an extra offset.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

import numpy as np


def _pairs(name_a: str, a: Sequence[float], name_b: str, b: Sequence[float]) -> None:
    if len(a) != len(b):
        raise ValueError(f'{name_a} ({len(a)} values) and {name_b} ({len(b)} values) must have '
                         'equal length')
    if any(t1 < t0 for t0, t1 in zip(a, a[1:])):
        raise ValueError(f'{name_a} = {list(a)!r} must never decrease')


def _piecewise_constant(times: tuple[float, ...], values: tuple[float, ...], time: float,
                        before: float) -> float:
    """Return ``values[i]`` of the last ``times[i] <= time``, or ``before``."""
    i = int(np.searchsorted(times, time, side='right'))
    return before if i == 0 else values[i - 1]


@dataclass(frozen=True)
class InputDisturbance:
    """
    Sum of harmonics, a linear sweep and steps, added to the plant input (N).

    Parameters
    ----------
    amplitudes, frequencies, phases : tuple of float
        Harmonics: A_i (N), f_i (Hz), phi_i (rad); equal lengths.
    sweep : tuple of float
        ``(A, f0, f1, start, duration)``: amplitude (N), start and end frequency (Hz), start
        time and length (s) of the sweep; empty for none.
    step_times, step_values : tuple of float
        From ``step_times[i]`` on (s), add ``step_values[i]`` (N) (the last one passed holds).

    """

    amplitudes: tuple[float, ...] = ()
    frequencies: tuple[float, ...] = ()
    phases: tuple[float, ...] = ()
    sweep: tuple[float, ...] = ()
    step_times: tuple[float, ...] = ()
    step_values: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not len(self.amplitudes) == len(self.frequencies) == len(self.phases):
            raise ValueError('disturbance.harmonics amplitudes, frequencies and phases must have '
                             'equal length')
        if self.sweep and (len(self.sweep) != 5 or self.sweep[4] <= 0.0):
            raise ValueError(f'disturbance.sweep = {list(self.sweep)!r} must be [amplitude N, '
                             'f0 Hz, f1 Hz, start s, duration s > 0]')
        _pairs('disturbance.step_times', self.step_times, 'disturbance.step_values',
               self.step_values)

    def __call__(self, time: float) -> float:
        """Return d(t) (N) at ``time`` (s)."""
        value = 0.0
        for a, f, phi in zip(self.amplitudes, self.frequencies, self.phases):
            value += a * math.sin(2.0 * math.pi * f * time + phi)
        if self.sweep:
            a, f0, f1, start, duration = self.sweep
            t = time - start
            if 0.0 <= t <= duration:
                value += a * math.sin(2.0 * math.pi * (f0 * t + 0.5 * (f1 - f0) * t * t
                                                       / duration))
        if self.step_times:
            value += _piecewise_constant(self.step_times, self.step_values, time, 0.0)
        return value


@dataclass(frozen=True)
class EnvironmentSchedule:
    """
    The object's contact position offset (piecewise linear) and stiffness (piecewise constant).

    Parameters
    ----------
    motion_times, motion_offsets : tuple of float
        Breakpoints (s) and contact-position offsets (m) added to ``environment.contact_position``
        (linear between; end values held).
    stiffness_times, stiffness_values : tuple of float
        From ``stiffness_times[i]`` on (s) the object's stiffness is ``stiffness_values[i]``
        (N/m, > 0).

    """

    motion_times: tuple[float, ...] = ()
    motion_offsets: tuple[float, ...] = ()
    stiffness_times: tuple[float, ...] = ()
    stiffness_values: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        _pairs('environment.motion_times', self.motion_times, 'environment.motion_offsets',
               self.motion_offsets)
        _pairs('environment.stiffness_times', self.stiffness_times,
               'environment.stiffness_values', self.stiffness_values)
        if any(not value > 0.0 for value in self.stiffness_values):
            raise ValueError(f'environment.stiffness_values = {list(self.stiffness_values)!r} '
                             'must all be > 0 N/m')

    def offset(self, time: float) -> float:
        """Return how far (m) the object has moved at ``time`` (s), linear between breakpoints."""
        if not self.motion_times:
            return 0.0
        return float(np.interp(time, self.motion_times, self.motion_offsets))

    def stiffness(self, time: float, nominal: float) -> float:
        """Return k_e (N/m) at ``time`` (s); ``nominal`` before the first change."""
        if not self.stiffness_times:
            return nominal
        return _piecewise_constant(self.stiffness_times, self.stiffness_values, time, nominal)


@dataclass(frozen=True)
class SensorFault:
    """
    A force-sensor fault over ``[start, stop)`` (s): ``stuck`` at the last reading, or ``offset``.

    Parameters
    ----------
    kind : str
        ``'stuck'`` or ``'offset'``.
    start, stop : float
        Interval (s), ``start < stop``.
    offset : float
        Extra reading (N) of an ``offset`` fault.

    """

    kind: str
    start: float
    stop: float
    offset: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ('stuck', 'offset'):
            raise ValueError(f'sensor.fault = {self.kind!r} must be stuck or offset')
        if not self.start < self.stop:
            raise ValueError(f'sensor.fault_window = [{self.start}, {self.stop}] s is empty')

    def active(self, time: float) -> bool:
        """Return True inside the fault interval."""
        return self.start <= time < self.stop


def input_disturbance(values: Mapping[str, Any]) -> InputDisturbance | None:
    """Return the extra input disturbance of a ``plant_sim`` parameter set, or None."""
    amplitudes = values['disturbance.harmonic_amplitudes']
    if not any(values[f'disturbance.{name}'] for name in (
            'harmonic_amplitudes', 'harmonic_frequencies', 'harmonic_phases', 'sweep',
            'step_times', 'step_values')):
        return None
    sweep = values['disturbance.sweep']
    steps = values['disturbance.step_times']
    phases = values['disturbance.harmonic_phases'] or [0.0] * len(amplitudes)
    return InputDisturbance(tuple(amplitudes), tuple(values['disturbance.harmonic_frequencies']),
                            tuple(phases), tuple(sweep), tuple(steps),
                            tuple(values['disturbance.step_values']))


def environment_schedule(values: Mapping[str, Any]) -> EnvironmentSchedule | None:
    """Return the object's schedule of a ``plant_sim`` parameter set, or None."""
    if not any(values[f'environment.{name}'] for name in (
            'motion_times', 'motion_offsets', 'stiffness_times', 'stiffness_values')):
        return None
    return EnvironmentSchedule(tuple(values['environment.motion_times']),
                               tuple(values['environment.motion_offsets']),
                               tuple(values['environment.stiffness_times']),
                               tuple(values['environment.stiffness_values']))


def sensor_fault(values: Mapping[str, Any]) -> SensorFault | None:
    """Return the force-sensor fault of a ``plant_sim`` parameter set, or None."""
    kind = values['sensor.fault']
    if kind == 'none':
        return None
    window = values['sensor.fault_window']
    if len(window) != 2:
        raise ValueError(f'sensor.fault_window = {window!r} must be [start s, stop s]')
    return SensorFault(kind, window[0], window[1], values['sensor.fault_offset'])
