"""
Figures of merit of force tasks, where the setpoint moves (profiles) or the object does.

The paper's overshoot (:mod:`.metrics`) is the excess over the final setpoint, which says
nothing once F_d changes during the run. Here the overshoot is the excess of the contact force
over the largest setpoint asked within a look-back ``lag``: the force the object feels beyond
anything recently commanded (the direction that crushes it).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from piezo_force_control.evaluation.metrics import steady_window
from piezo_force_control.evaluation.trace import Trace

LAG = 0.02
"""Look-back (s) of the overshoot envelope."""


@dataclass(frozen=True)
class TaskMetrics:
    """
    Task figures of one run over a window.

    Attributes
    ----------
    rms_force_error_N : float
        RMS of F_e - F_d (N) in the window.
    overshoot_N : float
        Largest ``F_e(t) - max F_d([t - lag, t])`` (N) in the window (0 if never above).
    peak_force_N : float
        Largest F_e (N) over the whole run.

    """

    rms_force_error_N: float
    overshoot_N: float
    peak_force_N: float


def task_metrics(trace: Trace, window: tuple[float, float] | None = None,
                 lag: float = LAG) -> TaskMetrics:
    """Return the :class:`TaskMetrics` of a run; ``window`` defaults to the steady window."""
    time = trace.time
    period = float(time[1] - time[0]) if len(trace) > 1 else 0.0
    if window is None:
        window = steady_window(float(time[-1]) + period if len(trace) else 0.0)
    force, setpoint = trace.contact_force, trace.setpoint
    inside = (time >= window[0]) & (time < window[1])
    if not inside.any():
        return TaskMetrics(math.nan, math.nan, math.nan)
    n = max(1, int(round(lag / period))) if period else 1
    padded = np.concatenate([np.full(n - 1, setpoint[0]), setpoint])
    envelope = np.lib.stride_tricks.sliding_window_view(padded, n).max(axis=1)
    error = force - setpoint
    return TaskMetrics(float(np.sqrt(np.mean(error[inside] ** 2))),
                       max(0.0, float(np.max((force - envelope)[inside]))),
                       float(np.max(force)))
