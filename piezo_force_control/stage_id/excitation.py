"""
Identification signals for a stage in free space (ROS-free): the ``excite`` node's core.

One excitation is a sequence of segments in time t (s) from the first sample:

1. ``sine``: a sine of decaying amplitude around the middle of the amplifier range, from the
   lowest voltage (the full span first, then nested minor loops): the quasi-static hysteresis
   loops that the generalized Prandtl-Ishlinskii model is fitted on;
2. ``steps``: steps of ``excite.step_amplitude`` around ``excite.dynamic_offset``;
3. ``chirp``: a logarithmic sine sweep of ``excite.chirp_amplitude`` around the same offset,
   from ``excite.chirp_start`` to ``excite.chirp_stop`` Hz: the dynamics (m, c, k);
4. ``rest``: the lowest voltage, held to the end.

:class:`ExciteLoop` answers each stamped sample (``force`` and ``joint_states`` of one stamp)
with the voltage at that sample's time, clipped to the amplifier range, and latches the lowest
voltage (full retract) if the measured force exceeds ``excite.force_limit`` or an input is not
finite.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any, NamedTuple

from piezo_force_control.loop.protocol import Arrival, StepBook

SEGMENTS = ('sine', 'steps', 'chirp', 'rest')
"""Segment names, in play order."""


@dataclass(frozen=True)
class Excitation:
    """
    The excitation signal v(t) (V); parameters as in the ``excite`` table of :mod:`.params`.

    Parameters
    ----------
    voltage_min, voltage_max : float
        Amplifier range (V); the signal never leaves it.
    sine_duration : float
        Duration of the decaying sine (s).
    sine_frequency : float
        Its frequency (Hz).
    sine_final_fraction : float
        Amplitude at its end as a fraction of the initial half span (linear decay).
    step_duration : float
        Duration of the step segment (s); each level is held ``step_hold`` (s).
    step_hold : float
        Hold time of each step level (s).
    step_amplitude : float
        Step half height around ``dynamic_offset`` (V).
    dynamic_offset : float
        Voltage the steps and the chirp are centred on (V).
    chirp_duration : float
        Duration of the chirp (s).
    chirp_start, chirp_stop : float
        Start and stop frequency of the logarithmic sweep (Hz).
    chirp_amplitude : float
        Chirp amplitude (V).

    """

    voltage_min: float = -20.0
    voltage_max: float = 120.0
    sine_duration: float = 3.0
    sine_frequency: float = 1.0
    sine_final_fraction: float = 0.1
    step_duration: float = 0.2
    step_hold: float = 0.025
    step_amplitude: float = 10.0
    dynamic_offset: float = 50.0
    chirp_duration: float = 1.0
    chirp_start: float = 20.0
    chirp_stop: float = 2000.0
    chirp_amplitude: float = 5.0

    def __post_init__(self) -> None:
        if not self.voltage_min < self.voltage_max:
            raise ValueError(f'voltage_min = {self.voltage_min} V must be below voltage_max = '
                             f'{self.voltage_max} V')
        for name in ('sine_duration', 'step_duration', 'chirp_duration'):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f'excite.{name} = {getattr(self, name)!r} s must be >= 0')
        if not self.chirp_start > 0.0 or not self.chirp_stop > self.chirp_start:
            raise ValueError(f'excite.chirp_stop = {self.chirp_stop!r} Hz must exceed '
                             f'excite.chirp_start = {self.chirp_start!r} Hz > 0')
        low = self.dynamic_offset - max(self.step_amplitude, self.chirp_amplitude)
        high = self.dynamic_offset + max(self.step_amplitude, self.chirp_amplitude)
        if low < self.voltage_min or high > self.voltage_max:
            raise ValueError(f'excite.dynamic_offset = {self.dynamic_offset!r} V with the step '
                             f'and chirp amplitudes spans [{low:g}, {high:g}] V, outside the '
                             f'amplifier range [{self.voltage_min:g}, {self.voltage_max:g}] V')

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> Excitation:
        """Build from a parameter set holding ``voltage_min``, ``voltage_max``, ``excite.*``."""
        names = [name for name in cls.__dataclass_fields__ if not name.startswith('voltage')]
        return cls(values['voltage_min'], values['voltage_max'],
                   **{name: values[f'excite.{name}'] for name in names})

    @property
    def duration(self) -> float:
        """Return the end of the chirp (s): after it the signal rests at ``voltage_min``."""
        return self.sine_duration + self.step_duration + self.chirp_duration

    def bounds(self) -> dict[str, tuple[float, float]]:
        """Return ``{segment: (start, end)}`` (s); ``rest`` ends at infinity."""
        t1 = self.sine_duration
        t2 = t1 + self.step_duration
        t3 = t2 + self.chirp_duration
        return {'sine': (0.0, t1), 'steps': (t1, t2), 'chirp': (t2, t3),
                'rest': (t3, math.inf)}

    def voltage(self, time: float) -> float:
        """Return v(t) (V) at ``time`` (s) from the start (before the start: voltage_min)."""
        bounds = self.bounds()
        if time < 0.0:
            return self.voltage_min
        if time < bounds['sine'][1]:
            mid = 0.5 * (self.voltage_min + self.voltage_max)
            half = 0.5 * (self.voltage_max - self.voltage_min)
            fraction = 1.0 - (1.0 - self.sine_final_fraction) * time / self.sine_duration
            return mid - half * fraction * math.cos(2.0 * math.pi * self.sine_frequency * time)
        if time < bounds['steps'][1]:
            level = int((time - bounds['steps'][0]) / self.step_hold)
            return self.dynamic_offset + (self.step_amplitude if level % 2 == 0
                                          else -self.step_amplitude)
        if time < bounds['chirp'][1]:
            # Logarithmic sweep: phase = 2 pi f0 T / ln(f1 / f0) (exp(ln(f1 / f0) tau / T) - 1)
            tau = time - bounds['chirp'][0]
            ratio = math.log(self.chirp_stop / self.chirp_start)
            phase = (2.0 * math.pi * self.chirp_start * self.chirp_duration / ratio
                     * (math.exp(ratio * tau / self.chirp_duration) - 1.0))
            return self.dynamic_offset + self.chirp_amplitude * math.sin(phase)
        return self.voltage_min


class ExciteAnswer(NamedTuple):
    """The answer to one sample: its stamp (ns), voltage (V) and whether the latch is set."""

    stamp: int
    voltage: float
    latched: bool


class ExciteLoop:
    """
    The ``excite`` node's step logic: answer every complete sample with v(t_k - t_0).

    Parameters
    ----------
    values : mapping
        Parameter set of the ``excite`` node (``params.specs('excite')``).

    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.excitation = Excitation.from_params(values)
        self.force_limit = float(values['excite.force_limit'])
        self.book = StepBook(('force', 'state'))
        self.start: int | None = None  # stamp (ns) of the first sample
        self.latched = ''  # reason of the latched retract, '' while none
        self._last: ExciteAnswer | None = None

    def on_force(self, stamp: int, force: float) -> list[ExciteAnswer]:
        """Take the force (N) of the sample stamped ``stamp`` (ns); return the answers due."""
        return self._put('force', stamp, force)

    def on_state(self, stamp: int, position: float, velocity: float) -> list[ExciteAnswer]:
        """Take the position (m) and velocity (m/s) of a sample; return the answers due."""
        return self._put('state', stamp, (position, velocity))

    def _put(self, name: str, stamp: int, value: Any) -> list[ExciteAnswer]:
        arrival = self.book.put(name, stamp, value)
        if arrival is Arrival.ANSWERED and self._last is not None:
            return [self._last]  # a re-sent step: the same answer again
        complete = self.book.complete()
        if complete is None:
            return []
        inputs = self.book.take(complete)
        force = inputs['force']
        position, velocity = inputs['state']
        if not self.latched:
            if not all(math.isfinite(v) for v in (force, position)):
                self.latched = f'non-finite input (force {force!r} N, position {position!r} m)'
            elif force > self.force_limit:
                self.latched = (f'force {force:.4g} N above excite.force_limit = '
                                f'{self.force_limit:g} N')
        if self.start is None:
            self.start = complete
        if self.latched:
            voltage = self.excitation.voltage_min
        else:
            voltage = self.excitation.voltage((complete - self.start) * 1e-9)
        voltage = min(max(voltage, self.excitation.voltage_min), self.excitation.voltage_max)
        self._last = ExciteAnswer(complete, voltage, bool(self.latched))
        return [self._last]
