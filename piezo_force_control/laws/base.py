"""
What a force law is to the controller: the protocols, and the helpers of the laws' setters.

Every law maps one sample to a control effort T (N) of the hysteresis-compensated plant
``m x'' + c x' + k x = T - F_e + d`` (paper eq. 32) and implements :class:`ForceLaw`: run-time
changes through explicit, validating setters (``retune`` with the law's own gain names,
``set_model``), and ``start_from`` for a hand-over. :class:`~.chain.ForceController` chains
the selected law with the hysteresis compensator.
"""

from __future__ import annotations

from collections.abc import Callable
import math
from typing import Any, Protocol

from piezo_force_control.model import ActuatorModel, Measurement


def positive(name: str, value: float, allow_zero: bool = False) -> float:
    """Return ``value`` as a float if finite and > 0 (>= 0 with ``allow_zero``), else raise."""
    if not math.isfinite(value) or value < 0.0 or (value == 0.0 and not allow_zero):
        raise ValueError(f'{name} = {value!r} must be finite and {">=" if allow_zero else ">"} 0')
    return float(value)


def keep(value: float | None, current: float) -> float:
    """Return ``value``, or ``current`` where a setter was not given one (None)."""
    return current if value is None else value


class StepLaw(Protocol):
    """What one step needs of a law: the mode's, or the contact supervisor's approach servo."""

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """
        Return the commanded effort T (N) for this sample.

        ``previous_effort`` is the effort really applied over the last period (after any
        clamp) and ``dt`` the time since the last sample (s); both are ignored on the first
        step after :meth:`reset`.
        """

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """Initialise the state so that the law takes over from ``effort`` (N) smoothly."""


class ForceLaw(StepLaw, Protocol):
    """
    What :class:`ForceController` needs of a control law (a mode).

    Run-time changes go through explicit setters: :meth:`retune` takes the law's own gain
    names as keywords (validated, all or nothing), :attr:`gains` returns them in the same
    form, and :meth:`set_model` gives a new identified model.
    """

    @property
    def gains(self) -> dict[str, Any]:
        """Return the run-time gains by their keyword names in :meth:`retune`."""

    @property
    def retune(self) -> Callable[..., None]:
        """
        Return the setter of the law's gains.

        It takes the law's own gain names as keyword arguments, validates them and applies
        them all, or raises and changes nothing (a property here: each law has its own
        keyword-only signature).
        """

    def set_model(self, model: ActuatorModel) -> None:
        """Use a new identified model from the next step on."""

    def reset(self) -> None:
        """Forget all state."""


class CatchesContact(Protocol):
    """A law that knows the object it presses on, and so how fast it may meet it again."""

    def catch_speed(self, margin: float, latency: float) -> float:
        """
        Return the largest speed (m/s) at which the tip may meet the object again.

        At that speed, with the contact declared ``margin`` (N) below the setpoint and the
        law's effort acting ``latency`` (s) after the sample that shows the contact, the
        contact force reaches the setpoint without overshooting it (on the object the law
        last knew).
        """
