"""A closed-loop run as time series, whether it came from the offline runner or a bag."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields

import numpy as np

SIGNALS = ('setpoint', 'force', 'contact_force', 'position', 'velocity', 'disturbance',
           'disturbance_estimate', 'effort', 'voltage')
"""Signal names of a :class:`Trace`, each sampled at ``Trace.time``."""


@dataclass
class Trace:
    """
    Time series of one run, all sampled at ``time`` (s).

    Attributes
    ----------
    time : ndarray
        Sample times (s).
    setpoint : ndarray
        Desired force F_d (N).
    force : ndarray
        Measured contact force (N).
    contact_force : ndarray
        True contact force (N); NaN where unknown (a real stage).
    position, velocity : ndarray
        Displacement (m) and velocity (m/s).
    disturbance : ndarray
        True lumped disturbance (N); NaN where unknown.
    disturbance_estimate : ndarray
        Observer output d_hat (N).
    effort : ndarray
        Applied control effort T (N).
    voltage : ndarray
        Amplifier voltage command (V).
    meta : dict
        Free-form facts about the run (scenario, controller, source).

    """

    time: np.ndarray
    setpoint: np.ndarray
    force: np.ndarray
    contact_force: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    disturbance: np.ndarray
    disturbance_estimate: np.ndarray
    effort: np.ndarray
    voltage: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.time)
        for f in fields(self):
            if f.name == 'meta':
                continue
            value = np.asarray(getattr(self, f.name), dtype=float)
            if value.shape != (n,):
                raise ValueError(f'Trace.{f.name} has shape {value.shape}, expected ({n},)')
            setattr(self, f.name, value)

    def __len__(self) -> int:
        """Return the number of samples."""
        return len(self.time)

    @classmethod
    def concatenate(cls, parts: Sequence[Trace]) -> Trace:
        """Return one trace of ``parts`` (a run continued piece by piece), the last's ``meta``."""
        arrays = {name: np.concatenate([getattr(p, name) for p in parts])
                  for name in ('time', *SIGNALS)}
        return cls(**arrays, meta=dict(parts[-1].meta))
