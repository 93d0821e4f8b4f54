"""
A recording for identification: one bag read by stamp, checked for what identification needs.

A bag of any run of the system (``bag_recorder``: ``bringup --excite --bag PATH``) holds per
sample t_k the commanded voltage (``command`` vector.x), the position and velocity
(``joint_states``) and the measured force (``force``). :func:`load` reads it through
:func:`piezo_force_control.evaluation.bag.read_trace` and refuses, with a message that says
what is missing and what to record, a bag without those topics, too short, or saturated.
"""

from __future__ import annotations

from dataclasses import dataclass
import os

import numpy as np

MIN_SAMPLES = 2000
"""Fewest samples a recording must hold (0.2 s at 10 kHz)."""

RECORD_HINT = ('record an excitation with `bringup --excite --duration S --bag PATH` '
               '(free space; add --contact for the stiffness and the environment)')


class RecordingError(ValueError):
    """A recording cannot serve identification; the message says why and what to record."""


@dataclass(frozen=True)
class Recording:
    """
    The signals of one run at its sample times.

    Attributes
    ----------
    name : str
        Where it came from (the bag path).
    time : ndarray
        Sample times t_k (s), from 0 at the first sample.
    voltage : ndarray
        Voltage commanded for [t_k, t_k+1] (V).
    position : ndarray
        Displacement x_k (m).
    velocity : ndarray
        Velocity x'_k (m/s): measured, or the central difference of the position where the
        stage measures none.
    force : ndarray
        Measured contact force F_k (N).

    """

    name: str
    time: np.ndarray
    voltage: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    force: np.ndarray

    @property
    def period(self) -> float:
        """Return the median difference of the sample times, in s."""
        return float(np.median(np.diff(self.time)))

    @property
    def force_noise(self) -> float:
        """Return a robust estimate of the force-sensor noise (N, standard deviation)."""
        # White noise of std s: the differences have std s sqrt(2); MAD * 1.4826 estimates it.
        return 1.4826 * float(np.median(np.abs(np.diff(self.force)))) / np.sqrt(2.0)

    def in_contact(self, threshold: float) -> np.ndarray:
        """Return the samples whose force exceeds ``threshold`` (N) and 6 noise deviations."""
        return self.force > max(threshold, 6.0 * self.force_noise)

    def touches(self, threshold: float) -> bool:
        """Return True if more than 0.5 % of the samples are in contact (:meth:`in_contact`)."""
        return bool(np.mean(self.in_contact(threshold)) > 0.005)


def _saturated(values: np.ndarray, voltage: np.ndarray, both: bool) -> float:
    """
    Return the share of samples stuck at an extreme value while the voltage moves, or 0.

    A saturated sensor repeats its limit over voltages that span more than 5 % of the range
    (a stage at rest repeats its value at one voltage). ``both``: the lower extreme too (not
    for a force, which is 0 out of contact).
    """
    worst = 0.0
    for extreme in ((values.max(), values.min()) if both else (values.max(),)):
        at = values == extreme
        moving = np.ptp(voltage[at]) > 0.05 * np.ptp(voltage)
        if np.ptp(values) > 0.0 and at.mean() > 0.01 and moving:
            worst = max(worst, float(at.mean()))
    return worst


def from_arrays(name: str, time: np.ndarray, voltage: np.ndarray, position: np.ndarray,
                velocity: np.ndarray, force: np.ndarray) -> Recording:
    """Check and build a :class:`Recording` (see :func:`load` for the checks)."""
    time = np.asarray(time, dtype=float)
    signals = {'voltage (topic command)': voltage, 'position (topic joint_states)': position,
               'force (topic force)': force}
    for label, values in signals.items():
        values = np.asarray(values, dtype=float)
        if values.shape != time.shape or not np.isfinite(values).any():
            raise RecordingError(f'{name}: no {label} in the recording; {RECORD_HINT}')
        if not np.isfinite(values).all():
            missing = int(np.sum(~np.isfinite(values)))
            raise RecordingError(f'{name}: {label} is missing at {missing} of {time.size} '
                                 f'samples (a lost message or a non-finite value); '
                                 f'{RECORD_HINT}')
    if time.size < MIN_SAMPLES:
        raise RecordingError(f'{name}: {time.size} samples, too short (at least '
                             f'{MIN_SAMPLES}); {RECORD_HINT}')
    position = np.asarray(position, dtype=float)
    force = np.asarray(force, dtype=float)
    voltage = np.asarray(voltage, dtype=float)
    if not np.ptp(voltage) > 0.0:
        raise RecordingError(f'{name}: the voltage is constant; nothing excited the stage; '
                             f'{RECORD_HINT}')
    for label, values, both in (('position', position, True), ('force', force, False)):
        share = _saturated(values, voltage, both)
        if share:
            raise RecordingError(f'{name}: the {label} sits at its extreme value in '
                                 f'{100 * share:.1f} % of the samples: a saturated sensor; '
                                 'lower the excitation amplitudes (excite.*) and record again')
    velocity = np.asarray(velocity, dtype=float)
    if velocity.shape != time.shape or not np.isfinite(velocity).all():
        velocity = np.gradient(position, time)  # the stage measures no velocity
    return Recording(str(name), time - time[0], voltage, position, velocity, force)


def load(path: str | os.PathLike, namespace: str = '') -> Recording:
    """
    Read and check one bag.

    Raises
    ------
    RecordingError
        If the bag cannot be read, lacks ``command``, ``joint_states`` or ``force``, holds
        fewer than :data:`MIN_SAMPLES` samples, a constant voltage, or a saturated sensor.

    """
    from piezo_force_control.evaluation.bag import read_trace
    try:
        trace = read_trace(path, setpoint=0.0, namespace=namespace)  # no setpoint needed
    except (OSError, ValueError) as error:  # BagError is a ValueError
        raise RecordingError(f'{path}: cannot be read as a recording of the system: {error}; '
                             f'{RECORD_HINT}') from None
    return from_arrays(os.fspath(path), trace.time, trace.voltage, trace.position,
                       trace.velocity, trace.force)
