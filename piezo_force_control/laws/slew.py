"""The slew-rate limit of the voltage command (parameter ``slew_rate``, V/s; 0 = off)."""

from __future__ import annotations

import math

from piezo_force_control.params.spec import p as _p, ParamSpec


PARAMS: tuple[ParamSpec, ...] = (
    _p('slew_rate', 0.0, 'V/s', 'Largest slope of the voltage command (0: no limit)', low=0.0),
)
"""The slew limit (V/s) of :class:`SlewLimiter`."""


class SlewLimiter:
    """
    Bound the change of a command per step: ``|v_k - v_{k-1}| <= rate * dt``.

    Parameters
    ----------
    rate : float
        Largest slope (V/s), >= 0; 0 switches the limiter off.

    """

    def __init__(self, rate: float = 0.0) -> None:
        rate = float(rate)
        if not math.isfinite(rate) or rate < 0.0:
            raise ValueError(f'slew_rate = {rate!r} must be finite and >= 0 (V/s)')
        self.rate = rate

    @property
    def enabled(self) -> bool:
        """Return True when the limiter acts (``rate > 0``)."""
        return self.rate > 0.0

    def limit(self, previous: float, target: float, dt: float) -> tuple[float, bool]:
        """
        Return the command that moves from ``previous`` towards ``target`` within the slope.

        Parameters
        ----------
        previous : float
            Command of the last step (V).
        target : float
            Command wanted now (V).
        dt : float
            Time since the last step (s), > 0.

        Returns
        -------
        tuple of (float, bool)
            The limited command (V) and whether the limit acted.

        """
        if not self.enabled:
            return target, False
        step = self.rate * dt
        if target > previous + step:
            return previous + step, True
        if target < previous - step:
            return previous - step, True
        return target, False
