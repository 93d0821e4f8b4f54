"""
Sensor model of the simulated stage: what a real stage measures of its true state.

Applied once per control period, at each sample:

- position ``y = q round((x + n_x) / q)``: white noise n_x, quantisation step q (0: none);
- force ``F = LP(F_e) + bias + n_F`` with the first-order low-pass
  ``LP[k] = a LP[k-1] + (1 - a) F_e[k]``, ``a = exp(-2 pi f_c dt)`` (the exact pole of a
  bandwidth of f_c Hz; f_c = 0: none), white noise n_F;
- velocity: exact, or NaN when the stage has no velocity sensor;
- the whole measurement ``delay`` control periods late.

Noise comes from a seeded generator, so a run is deterministic for a seed.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class SensorConfig:
    """
    Parameters of the stage's sensors (``sensor.*`` of ``plant_sim``).

    Parameters
    ----------
    force_noise : float
        Standard deviation of white force-sensor noise (N), >= 0.
    force_bias : float
        Constant force-sensor offset (N).
    force_bandwidth : float
        First-order bandwidth of the force sensor (Hz), >= 0; 0: none.
    position_noise : float
        Standard deviation of white position-sensor noise (m), >= 0.
    position_resolution : float
        Quantisation step of the position sensor (m), >= 0; 0: none.
    delay : int
        Measurement delay (control periods), >= 0.
    velocity_measured : bool
        True: the measured velocity is the true one; False: NaN (not measured).

    """

    force_noise: float = 0.0
    force_bias: float = 0.0
    force_bandwidth: float = 0.0
    position_noise: float = 0.0
    position_resolution: float = 0.0
    delay: int = 0
    velocity_measured: bool = True

    @property
    def exact(self) -> bool:
        """Return True when a reading is the true x, x' and F_e, bit for bit (ideal sensors)."""
        return (self.force_noise == 0.0 and self.force_bias == 0.0
                and self.force_bandwidth == 0.0 and self.position_noise == 0.0
                and self.position_resolution == 0.0 and self.delay == 0
                and bool(self.velocity_measured))

    def __post_init__(self) -> None:
        for name, unit in (('force_noise', 'N'), ('force_bandwidth', 'Hz'),
                           ('position_noise', 'm'), ('position_resolution', 'm')):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'sensor.{name} = {value!r} must be finite and >= 0 ({unit})')
        if not math.isfinite(self.force_bias):
            raise ValueError(f'sensor.force_bias = {self.force_bias!r} must be finite (N)')
        if isinstance(self.delay, bool) or int(self.delay) != self.delay or self.delay < 0:
            raise ValueError(f'sensor.delay = {self.delay!r} must be an integer >= 0 '
                             '(control periods)')


class SensorModel:
    """
    The sensors of one stage (module docstring): :meth:`measure` each period, :attr:`reading`.

    Parameters
    ----------
    config : SensorConfig
        Noise, resolution, bandwidth, offset, delay, velocity sensor.
    period : float
        Control period dt (s), > 0.
    seed : int
        Seed of the noise generator.

    """

    _NOISE_BLOCK = 4096

    def __init__(self, config: SensorConfig, period: float, seed: int) -> None:
        self.config = config
        self.period = period
        self.seed = seed
        self._a = (math.exp(-2.0 * math.pi * config.force_bandwidth * period)
                   if config.force_bandwidth > 0.0 else 0.0)

    def reset(self, position: float, velocity: float, contact: float) -> None:
        """Re-seed and start at rest: the delay line holds this first sample throughout."""
        self._rng = np.random.default_rng(self.seed)
        self._noise: list[float] = []
        self._filtered = contact
        self._line: deque[tuple[float, float, float]] = deque(maxlen=self.config.delay + 1)
        self.measure(position, velocity, contact)
        self._line.extend([self._line[0]] * self.config.delay)

    def _gauss(self) -> float:
        if not self._noise:
            self._noise = self._rng.standard_normal(self._NOISE_BLOCK).tolist()[::-1]
        return self._noise.pop()

    def measure(self, position: float, velocity: float, contact: float) -> None:
        """Take the true x (m), x' (m/s) and F_e (N) of a new sample into the delay line."""
        cfg = self.config
        if cfg.force_bandwidth > 0.0:
            self._filtered = self._a * self._filtered + (1.0 - self._a) * contact
            contact = self._filtered
        if cfg.position_noise > 0.0:
            position += cfg.position_noise * self._gauss()
        if cfg.position_resolution > 0.0:
            position = cfg.position_resolution * round(position / cfg.position_resolution)
        force = contact + cfg.force_bias
        if cfg.force_noise > 0.0:
            force += cfg.force_noise * self._gauss()
        self._line.append((position, velocity if cfg.velocity_measured else math.nan, force))

    @property
    def reading(self) -> tuple[float, float, float]:
        """Return the measured (x, x', F) (m, m/s, N) that the current sample shows."""
        return self._line[0]
