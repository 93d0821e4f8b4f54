"""
Zero-order-hold (ZOH) form of the actuator model and the transport delay of the effort.

Shared by the state estimator, the discrete disturbance observer and the discrete robust law
(one place for the discretisation and for the effort delay line).
"""

from __future__ import annotations

from collections import deque
import math
from typing import NamedTuple

import numpy as np
from piezo_force_control.model import ActuatorModel
from scipy.linalg import expm


class ZohModel(NamedTuple):
    """
    Exact discretisation of ``m x'' + c x' + k x = u`` with u held over one period dt.

    ``x[k+1] = a11 x[k] + a12 v[k] + b1 u[k]`` and ``v[k+1] = a21 x[k] + a22 v[k] + b2 u[k]``
    (x in m, v in m/s, u in N), ``[[a, b], [0, 1]] = expm([[A, B], [0, 0]] dt)`` with
    ``A = [[0, 1], [-k/m, -c/m]]`` and ``B = [0, 1/m]``.
    """

    a11: float
    a12: float
    a21: float
    a22: float
    b1: float
    b2: float
    period: float

    def predict(self, position: float, velocity: float, force: float) -> tuple[float, float]:
        """Return (x, v) one period after (``position`` m, ``velocity`` m/s) under ``force`` N."""
        return (self.a11 * position + self.a12 * velocity + self.b1 * force,
                self.a21 * position + self.a22 * velocity + self.b2 * force)


def zoh_model(model: ActuatorModel, period: float) -> ZohModel:
    """
    Return the ZOH discretisation of ``model`` for a control period (s).

    Raises
    ------
    ValueError
        If ``period`` is not finite and > 0.

    """
    if not (math.isfinite(period) and period > 0.0):
        raise ValueError(f'control period = {period!r} s must be finite and > 0')
    m, c, k = model.mass, model.damping, model.stiffness
    block = np.array([[0.0, 1.0, 0.0],
                      [-k / m, -c / m, 1.0 / m],
                      [0.0, 0.0, 0.0]])
    e = expm(block * period)
    return ZohModel(float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1]),
                    float(e[0, 2]), float(e[1, 2]), float(period))


class EffortDelay:
    """
    Delay line from the effort computed at a sample to the effort applied over a period.

    With a transport delay of D periods, the effort computed from sample j is held over
    ``[t_{j+D}, t_{j+D+1}]``. :meth:`push` takes the effort computed at the previous sample
    (T_{k-1}, what ``command`` vector.y carries) and returns the one applied over the
    last period ``[t_{k-1}, t_k]``: ``T_{k-1-D}``. Before D efforts were pushed it returns the
    first effort pushed (the stage held a constant drive before the start).

    Parameters
    ----------
    delay : int
        D (control periods), >= 0.

    """

    def __init__(self, delay: int) -> None:
        if isinstance(delay, bool) or int(delay) != delay or delay < 0:
            raise ValueError(f'transport_delay = {delay!r} must be an integer >= 0 (periods)')
        self.delay = int(delay)
        self.reset()

    def reset(self) -> None:
        """Forget every effort pushed."""
        self._line: deque[float] = deque(maxlen=self.delay + 1)

    def push(self, effort: float) -> float:
        """Take T_{k-1} (N); return T_{k-1-D} (N), the effort applied over the last period."""
        if not self._line:
            self._line.extend([effort] * (self.delay + 1))
        else:
            self._line.append(effort)
        return self._line[0]

    def applies_next(self, applied: float) -> None:
        """
        Take the effort (N) the stage reports it applies over the period starting now.

        Between the push at sample k (of T_{k-1}) and the next one, the first pending effort
        T_{k-D} is the one the line expects over ``[t_k, t_k+1]``; a real-time stage whose
        command gate held the previous command instead (a late answer: a miss) says so in its
        sample (``joint_states`` effort), and that value replaces it: the next :meth:`push`
        returns it and :meth:`pending` starts with it. NaN (no report) changes nothing, as
        does D = 0 (no pending effort).
        """
        if math.isfinite(applied) and len(self._line) > 1:
            self._line[1] = applied

    def pending(self) -> list[float]:
        """Return the efforts pushed but not yet applied, oldest first (D values at most)."""
        return list(self._line)[1:]


def whole_periods(dt: float, period: float) -> float:
    """
    Return ``dt`` (s) rounded to a whole number (>= 1) of control periods (s).

    Samples come from a periodic timer: a dt off the period is jitter of the stamps, and a
    missed sample is a whole period more. Designs are made (and cached) for whole periods
    only, so that every node computes with the same numbers and a jittery real-time loop does
    not solve a new discretisation at every sample.
    """
    return period * max(1, round(dt / period)) if math.isfinite(dt) else period


class ZohDesign:
    """
    ZOH models of one actuator model, at the design period and at other periods seen.

    A dt is taken as a whole number of periods (:func:`whole_periods`: timer jitter is
    ignored, a missed sample is a period more); each gets its model once, cached.

    Parameters
    ----------
    model : ActuatorModel
        Identified m, c, k.
    period : float
        Design control period (s), > 0.

    """

    def __init__(self, model: ActuatorModel, period: float) -> None:
        self.model = model
        self.period = float(period)
        self._cache: dict[float, ZohModel] = {}
        self.at(self.period)

    def at(self, dt: float) -> ZohModel:
        """Return the ZOH model for a step of ``dt`` (s)."""
        dt = whole_periods(dt, self.period)
        zoh = self._cache.get(dt)
        if zoh is None:
            zoh = self._cache[dt] = zoh_model(self.model, dt)
        return zoh
