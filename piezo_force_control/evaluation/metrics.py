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


def steady_window(duration: float) -> tuple[float, float]:
    """
    Return the steady window of a run of ``duration`` (s).

    :data:`STEADY_WINDOW` when the run covers it, else the second half of the run (short
    runs, e.g. in CI).
    """
    if duration >= STEADY_WINDOW[1] - 1e-9:
        return STEADY_WINDOW
    return (0.5 * duration, duration)


def compute_metrics(trace: Trace, window: tuple[float, float] | None = None,
                    band: float = SETTLING_BAND) -> Metrics:
    """
    Return the :class:`Metrics` of a run.

    The force is the true contact force where the trace has it (simulation) and the measured
    force otherwise. The settling band is ``band * |F_d|`` around the final setpoint. The
    window defaults to :func:`steady_window` of the trace's length.
    """
    if window is None:
        period = float(trace.time[1] - trace.time[0]) if len(trace) > 1 else 0.0
        window = steady_window(float(trace.time[-1]) + period if len(trace) else 0.0)
    force = trace.contact_force
    if not np.all(np.isfinite(force)):
        force = trace.force
    error = force - trace.setpoint
    start, stop = window
    inside = (trace.time >= start) & (trace.time < stop)
    target = float(trace.setpoint[-1]) if len(trace) else math.nan
    disturbance_error = trace.disturbance_estimate[inside] - trace.disturbance[inside]
    overshoot = (float(np.max(force) - target) / abs(target) * 100.0
                 if len(trace) and target else math.nan)
    return Metrics(
        rms_force_error_N=_rms(error[inside]),
        max_force_error_N=float(np.max(np.abs(error[inside]))) if inside.any() else math.nan,
        mean_force_error_N=float(np.mean(error[inside])) if inside.any() else math.nan,
        settling_time_s=settling_time(trace.time, error, band * abs(target)),
        overshoot_pct=max(0.0, overshoot) if not math.isnan(overshoot) else math.nan,
        rms_disturbance_error_N=(_rms(disturbance_error)
                                 if np.all(np.isfinite(disturbance_error)) else math.nan),
        peak_voltage_V=float(np.max(trace.voltage)) if len(trace) else math.nan,
    )
