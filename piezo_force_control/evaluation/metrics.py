"""Force-control figures of merit, computed the same way for offline runs and bags."""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math

import numpy as np

from piezo_force_control.evaluation.trace import Trace

STEADY_WINDOW = (1.0, 2.0)
"""
Default window (s) "after the transient": the second second of a 2 s run, which holds a
whole period of the 1 Hz disturbance and twenty of the 20 Hz one."""

WALL_CLOCK = 'system'
"""``Trace.meta['clock']`` of a run stamped with the system (wall) clock: real time, a stage."""

SETTLING_BAND = 0.02
"""Settling band as a fraction of the setpoint (2 %)."""


@dataclass(frozen=True)
class Metrics:
    """
    The paper-comparison figures of one run (NaN where the data do not allow one).

    Attributes
    ----------
    rms_force_error_N, max_force_error_N : float
        RMS and largest |F_e - F_d| (N) in the steady window.
    mean_force_error_N : float
        Mean F_e - F_d (N) in the steady window: the steady-state error.
    settling_time_s : float
        First time (s) after which |F_e - F_d| stays within the settling band.
    overshoot_pct : float
        Largest excess of F_e over F_d, in % of F_d (0 if none).
    rms_disturbance_error_N : float
        RMS of d_hat - d (N) in the steady window; NaN without ground truth.
    peak_voltage_V : float
        Largest amplifier voltage command (V).

    """

    rms_force_error_N: float
    max_force_error_N: float
    mean_force_error_N: float
    settling_time_s: float
    overshoot_pct: float
    rms_disturbance_error_N: float
    peak_voltage_V: float

    def as_record(self) -> dict[str, float | None]:
        """Return a JSON-ready dict (NaN becomes None)."""
        return {key: (None if isinstance(value, float) and math.isnan(value) else value)
                for key, value in asdict(self).items()}


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if values.size else math.nan


def settling_time(time: np.ndarray, error: np.ndarray, band: float) -> float:
    """Return the first time after which ``|error| <= band`` holds to the end (NaN if never)."""
    outside = np.flatnonzero(np.abs(error) > band)
    if outside.size == 0:
        return float(time[0]) if time.size else math.nan
    last = outside[-1]
    return float(time[last + 1]) if last + 1 < time.size else math.nan


def steady_window(duration: float, clock: str | None = None) -> tuple[float, float]:
    """
    Return the steady window (s, from the run's first sample) of a run of ``duration`` (s).

    Sim-time runs (the paper's 2 s runs): :data:`STEADY_WINDOW` when the run covers it. A
    wall-clock run (``clock`` = :data:`WALL_CLOCK`: real time, a stage), whose length is
    whatever the user chose: from ``STEADY_WINDOW[0]`` to its end. Shorter runs of either
    kind: the second half of the run (short runs, e.g. in CI).
    """
    if duration >= STEADY_WINDOW[1] - 1e-9:
        return (STEADY_WINDOW[0], duration) if clock == WALL_CLOCK else STEADY_WINDOW
    return (0.5 * duration, duration)


def duration(trace: Trace) -> float:
    """Return the length of a run (s): last sample time plus one period."""
    if len(trace) < 2:
        return float(trace.time[-1]) if len(trace) else 0.0
    return float(trace.time[-1] + (trace.time[1] - trace.time[0]))


def window_of(trace: Trace) -> tuple[float, float]:
    """Return the steady window (s) the metrics use for this run (:func:`steady_window`)."""
    return steady_window(duration(trace), trace.meta.get('clock'))


def force_source(trace: Trace) -> str:
    """
    Return which force the metrics judge: ``ground_truth`` or ``measured``.

    ``ground_truth`` (the true contact force, ``Trace.contact_force``) when the trace has any
    value of it (a simulation; a bag that recorded ``sim/contact_force``, or one noted
    ``ground_truth: measured``: exact sensors), else ``measured``
    (``Trace.force``: a stage has no ground truth).
    """
    return 'ground_truth' if np.any(np.isfinite(trace.contact_force)) else 'measured'


def judged_force(trace: Trace) -> np.ndarray:
    """Return the force of :func:`force_source` (N); NaN where a sample has none recorded."""
    return trace.contact_force if force_source(trace) == 'ground_truth' else trace.force


def compute_metrics(trace: Trace, window: tuple[float, float] | None = None,
                    band: float = SETTLING_BAND) -> Metrics:
    """
    Return the :class:`Metrics` of a run.

    The force is that of :func:`force_source`: the true contact force where the trace has
    it (simulation, or a bag that has it: :mod:`.bag`), the measured force otherwise; samples
    without a value of it (NaN: no message of that topic recorded for the sample) are left
    out of every figure, as are those without a disturbance pair from the disturbance
    error. The settling band is ``band * |F_d|`` around the final setpoint. The window
    defaults to :func:`window_of` the trace (times count from the run's first sample).
    """
    if window is None:
        window = window_of(trace)
    recorded = ~np.isnan(judged_force(trace))
    time = trace.time[recorded]
    force = judged_force(trace)[recorded]
    setpoint = trace.setpoint[recorded]
    error = force - setpoint
    start, stop = window
    inside = (time >= start) & (time < stop)
    target = float(trace.setpoint[-1]) if len(trace) else math.nan
    disturbance_error = (trace.disturbance_estimate - trace.disturbance)[recorded][inside]
    disturbance_error = disturbance_error[~np.isnan(disturbance_error)]
    overshoot = (float(np.max(force) - target) / abs(target) * 100.0
                 if force.size and target else math.nan)
    return Metrics(
        rms_force_error_N=_rms(error[inside]),
        max_force_error_N=float(np.max(np.abs(error[inside]))) if inside.any() else math.nan,
        mean_force_error_N=float(np.mean(error[inside])) if inside.any() else math.nan,
        settling_time_s=settling_time(time, error, band * abs(target)),
        overshoot_pct=max(0.0, overshoot) if not math.isnan(overshoot) else math.nan,
        rms_disturbance_error_N=(_rms(disturbance_error)
                                 if np.all(np.isfinite(disturbance_error)) else math.nan),
        peak_voltage_V=float(np.nanmax(trace.voltage)) if np.any(np.isfinite(trace.voltage))
        else math.nan,
    )
