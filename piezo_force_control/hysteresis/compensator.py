"""Inverse-hysteresis feedforward ``v = H^-1(y)`` for a control loop (paper eq. 31)."""

from __future__ import annotations

import copy

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from piezo_force_control.hysteresis.forward import HysteresisState, PrandtlIshlinskii
from piezo_force_control.hysteresis.validation import finite_float, interval


class CompensationResult(NamedTuple):
    """Outcome of one inverse-model compensation step."""

    voltage: float
    """Commanded (clamped) voltage in V."""
    applied_displacement: float
    """Model displacement ``H(voltage)`` in m."""
    clamped: bool
    """True if the voltage was limited to the amplifier range."""


class HysteresisCompensator:
    r"""
    Stateful inverse-hysteresis feedforward for a control loop.

    Holds the forward model's play states ``z`` (a :class:`HysteresisState`), the single
    source of truth.  Each :meth:`command` call

    1. maps ``z`` to the inverse states ``zhat`` (:meth:`PrandtlIshlinskii.inverse_state`),
    2. runs one step of Kuhnen's inverse (:meth:`InversePrandtlIshlinskii.step`),
       ``v = gamma^-1(sum_i phat_i F_{rhat_i}[y - q])``, for the requested displacement,
    3. clamps ``v`` to ``[voltage_min, voltage_max]`` and
    4. advances the forward state with the clamped voltage, so the inverse never winds up
       during saturation; ``applied_displacement = H(v)``.

    Parameters
    ----------
    model : PrandtlIshlinskii
        Forward hysteresis model.
    voltage_min, voltage_max : float
        Amplifier output limits in V, ``voltage_min < voltage_max``.
    initial_voltage : float, optional
        Voltage (V) of the demagnetised initial state; default ``voltage_min``.

    Attributes
    ----------
    voltage : float
        Last commanded (clamped) voltage in V.
    applied_displacement : float
        ``H(voltage)`` in m.
    clamped : bool
        True when the last voltage hit a limit.

    """

    def __init__(self, model: PrandtlIshlinskii, voltage_min: float, voltage_max: float,
                 initial_voltage: float | None = None) -> None:
        """Create the compensator and reset it to ``initial_voltage``."""
        if not isinstance(model, PrandtlIshlinskii):
            raise ValueError(f'model must be a PrandtlIshlinskii, got {type(model).__name__}')
        self._vmin, self._vmax = interval(voltage_min, voltage_max,
                                          ('voltage_min', 'voltage_max'))
        self._model = model
        self._inverse = model.inverse()
        self._initial_voltage = self._vmin if initial_voltage is None else finite_float(
            'initial_voltage', initial_voltage)
        self._forward = HysteresisState(model, self._clamp(self._initial_voltage))
        self.voltage = 0.0
        self.applied_displacement = 0.0
        self.clamped = False
        self.reset(self._initial_voltage)

    @property
    def model(self) -> PrandtlIshlinskii:
        """Forward model used by the compensator."""
        return self._model

    @property
    def voltage_min(self) -> float:
        """Lower amplifier limit in V."""
        return self._vmin

    @property
    def voltage_max(self) -> float:
        """Upper amplifier limit in V."""
        return self._vmax

    @property
    def state(self) -> np.ndarray:
        """Copy of the forward play states (V, gamma-space)."""
        return self._forward.state

    def _clamp(self, v: float) -> float:
        return self._vmin if v < self._vmin else (self._vmax if v > self._vmax else v)

    # -- state handling -------------------------------------------------------------------

    def reset(self, v0: float | None = None) -> None:
        """
        Reset to the demagnetised state at ``v0`` (V, default initial voltage).

        ``v0`` is clamped to the voltage limits; :attr:`voltage`,
        :attr:`applied_displacement` and :attr:`clamped` are updated.
        """
        v = self._initial_voltage if v0 is None else finite_float('v0', v0)
        v = min(max(v, self._vmin), self._vmax)
        self.applied_displacement = self._forward.reset(v)
        self.voltage = v
        self.clamped = False

    def set_state(self, state: ArrayLike) -> None:
        """
        Overwrite the forward play states (V, gamma-space), e.g. to resynchronise.

        The state must be reachable from a demagnetised start for the inverse-state
        relation to hold.
        """
        self.applied_displacement = self._forward.set_state(state)
        self.voltage = float(self._model.envelope.inverse(float(self._forward.state[0])))

    def advance(self, voltage_V: float) -> float:
        """
        Advance the forward state with an externally applied voltage.

        Parameters
        ----------
        voltage_V : float
            Applied voltage in V (clamped to the limits).

        Returns
        -------
        float
            Model displacement in m after the step.

        """
        v = float(voltage_V)
        if not v - v == 0.0:
            raise ValueError(f'voltage_V must be finite, got {v!r}')
        self.clamped = v < self._vmin or v > self._vmax
        self.voltage = self._clamp(v)
        self.applied_displacement = self._forward.step(self.voltage)
        return self.applied_displacement

    def fork(self) -> HysteresisCompensator:
        """
        Return an independent compensator in this one's state, to try commands on.

        The model and its inverse are shared (immutable); the play state is copied, so
        commands on the fork (a plan of the coming periods) leave this one unchanged.
        """
        twin = copy.copy(self)
        twin._forward = self._forward.copy()
        return twin

    # -- inverse --------------------------------------------------------------------------

    def _unclamped_voltage(self, displacement_m: float) -> float:
        """Return ``H^-1(y)`` (V) from the current forward state, before the clamp."""
        y = float(displacement_m)
        if not y - y == 0.0:
            raise ValueError(f'displacement_m must be finite, got {y!r}')
        return self._inverse.step(y, self._forward.inverse_state())

    def command(self, displacement_m: float) -> float:
        """
        Return the voltage for a desired displacement and commit the step.

        Computes ``v = H^-1(y)`` from the current state, clamps it to
        ``[voltage_min, voltage_max]``, advances the forward state with the clamped voltage
        and stores :attr:`voltage`, :attr:`applied_displacement` (``H(v)``, m; equal to the
        request to rounding when not clamped) and :attr:`clamped`.

        Parameters
        ----------
        displacement_m : float
            Desired displacement in m.

        Returns
        -------
        float
            Voltage in V to apply.

        Raises
        ------
        ValueError
            If ``displacement_m`` is not finite (the state is unchanged).

        """
        v = self._unclamped_voltage(displacement_m)
        self.clamped = v < self._vmin or v > self._vmax
        self.voltage = self._clamp(v)
        self.applied_displacement = self._forward.step(self.voltage)
        return self.voltage

    def peek_detailed(self, displacement_m: float) -> CompensationResult:
        """
        Compute what :meth:`command` would do without changing the state.

        Parameters
        ----------
        displacement_m : float
            Desired displacement in m.

        Returns
        -------
        CompensationResult
            ``(voltage [V], applied_displacement [m], clamped)``.

        """
        v = self._unclamped_voltage(displacement_m)
        clamped = v < self._vmin or v > self._vmax
        v = self._clamp(v)
        return CompensationResult(v, self._forward.peek(v), clamped)

    def peek(self, displacement_m: float) -> float:
        """Return the (clamped) voltage (V) :meth:`command` would return, without committing."""
        return self.peek_detailed(displacement_m).voltage
