"""
A model check for the model-based laws: hand over to a fallback law when the model fails.

The discrete law and the ZOH observer invert the stage's model over each period. When the
samples are older than the design thinks (a sensor that answers a period late, a delay the
design does not know), the observer attributes the law's own effort changes to the
disturbance, ``d_hat = d + T_{k-1-E} - T_{k-1}``, and the loop feeds back on them until the
force limit trips (DEVELOPERS.md, "What the twin measures of the discrete form's margin").
A physical disturbance does not do that: its estimate changes by a fraction of a newton per
period at most. :class:`ModelCheck` watches the RMS of ``d_hat[k] - d_hat[k-1]`` (N) over a
window of periods; above ``threshold`` the model is taken as failed and the loop hands over,
bumplessly, to the fallback law (``fallback.mode``, e.g. ``pi``, which uses the measured force
only), until the mode is set again or the fault is reset.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
import math
from typing import Any

from piezo_force_control.params.spec import p as _p, ParamSpec


PARAMS: tuple[ParamSpec, ...] = (
    _p('fallback.threshold', 0.25, 'N', 'Model check: RMS change of the disturbance estimate '
       'per period, over fallback.window periods, above which the model counts as failed',
       low=0.0, low_open=True),
    _p('fallback.window', 10, 'periods', 'Model check: periods of that RMS', low=2,
       high=100000),
)
"""The model check's rows (``fallback.mode`` is the law registry's: its choices are the laws)."""

OFF = 'none'
"""``fallback.mode`` that turns the check off."""


class ModelCheck:
    """
    Say when the disturbance estimate stops behaving like a disturbance (module docstring).

    Parameters
    ----------
    mode : str
        The law to hand over to, or ``none`` (no check).
    threshold : float
        RMS (N) of the estimate's change per period, over ``window`` periods, above which the
        model counts as failed; > 0.
    window : int
        Periods of the RMS, >= 2.

    """

    def __init__(self, mode: str, threshold: float, window: int) -> None:
        if not (math.isfinite(threshold) and threshold > 0.0):
            raise ValueError(f'fallback.threshold = {threshold!r} must be finite and > 0 (N)')
        if isinstance(window, bool) or int(window) != window or window < 2:
            raise ValueError(f'fallback.window = {window!r} must be an integer >= 2 (periods)')
        self.mode = mode
        self.threshold = float(threshold)
        self.window = int(window)
        self.reset()

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> ModelCheck:
        """Build from the ``force_controller`` parameter set (``fallback.*``)."""
        return cls(str(values['fallback.mode']), float(values['fallback.threshold']),
                   int(values['fallback.window']))

    @property
    def enabled(self) -> bool:
        """Return True when a fallback law is set."""
        return self.mode != OFF

    def reset(self) -> None:
        """Forget the estimates seen (a new start, or the model law back in charge)."""
        self._last = math.nan
        self._changes: deque[float] = deque(maxlen=self.window)
        self._sum = 0.0

    def update(self, estimate: float) -> str | None:
        """
        Take the disturbance estimate d_hat (N) of one step; return the reason if it fails now.

        The reason names the RMS change per period, the window and the threshold.
        """
        if not self.enabled:
            return None
        last, self._last = self._last, estimate
        if not (math.isfinite(last) and math.isfinite(estimate)):
            return None
        changes = self._changes
        if len(changes) == self.window:
            self._sum -= changes[0]
        change = (estimate - last) ** 2
        changes.append(change)
        self._sum += change
        if len(changes) < self.window:
            return None
        rms = math.sqrt(max(self._sum, 0.0) / len(changes))
        if rms <= self.threshold:
            return None
        return (f'model check: disturbance estimate changed {rms:.3g} N RMS per period over '
                f'{self.window} periods (fallback.threshold {self.threshold:g} N)')
