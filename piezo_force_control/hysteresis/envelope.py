"""The envelope (input) function ``gamma`` of the generalized Prandtl-Ishlinskii model."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import cast, SupportsFloat

import numpy as np
from numpy.typing import ArrayLike
from piezo_force_control.hysteresis.validation import finite_float

ATANH_CLIP = 1.0 - 1e-12
"""Largest ``|a (u - c)|`` passed to atanh in :meth:`TanhEnvelope.inverse` (dimensionless)."""


@dataclass(frozen=True)
class TanhEnvelope:
    r"""
    Strictly increasing envelope (input) function of the generalized PI model.

    .. math::

        \gamma(v) = c + \frac{\tanh(a (v - c))}{a}, \qquad
        \gamma'(v) = \operatorname{sech}^2(a (v - c)) \in (0, 1]

    with rate ``a`` (1/V) and center ``c`` (V); ``gamma(c) = c`` and ``gamma'(c) = 1``.
    For ``a == 0`` it is the identity (classical PI).  ``gamma`` is even in ``a``: a
    negative rate gives the same function as ``|a|``.  Its range is the open interval
    ``(c - 1/|a|, c + 1/|a|)``.

    Parameters
    ----------
    rate : float
        Envelope rate ``a`` in 1/V, finite.  ``0`` disables the envelope.
    center : float
        Envelope center ``c`` in V, finite.

    """

    rate: float = 0.0
    center: float = 0.0

    def __post_init__(self) -> None:
        """Validate and normalise the parameters to Python floats."""
        object.__setattr__(self, 'rate', finite_float('envelope_rate', self.rate))
        object.__setattr__(self, 'center', finite_float('envelope_center', self.center))

    def value(self, v: float) -> float:
        """Return ``gamma(v)`` (V) of one voltage ``v`` (V), without input checks."""
        a = self.rate
        if a == 0.0:
            return v
        c = self.center
        return c + math.tanh(a * (v - c)) / a

    def inverse_value(self, u: float) -> float:
        """Return ``gamma^-1(u)`` (V) of one gamma-space value ``u`` (V), without checks."""
        a = self.rate
        if a == 0.0:
            return u
        c = self.center
        x = a * (u - c)
        if x > ATANH_CLIP:
            x = ATANH_CLIP
        elif x < -ATANH_CLIP:
            x = -ATANH_CLIP
        return c + math.atanh(x) / a

    def __call__(self, v: ArrayLike) -> float | np.ndarray:
        """
        Evaluate ``u = gamma(v)``.

        Parameters
        ----------
        v : float or array_like
            Voltage(s) in V.

        Returns
        -------
        float or numpy.ndarray
            ``gamma(v)`` in V (gamma-space); float for scalar input.

        """
        if np.ndim(v) == 0:
            return self.value(float(cast(SupportsFloat, v)))  # a 0-d array_like
        arr = np.asarray(v, dtype=float)
        a, c = self.rate, self.center
        if a == 0.0:
            return arr.copy()
        return c + np.tanh(a * (arr - c)) / a

    def derivative(self, v: ArrayLike) -> float | np.ndarray:
        """
        Evaluate the slope ``gamma'(v) = sech^2(a (v - c))`` (dimensionless).

        Parameters
        ----------
        v : float or array_like
            Voltage(s) in V.

        Returns
        -------
        float or numpy.ndarray
            ``d gamma / d v`` in (0, 1]; float for scalar input.

        """
        a, c = self.rate, self.center
        if np.ndim(v) == 0:
            if a == 0.0:
                return 1.0
            return 1.0 / math.cosh(a * (float(cast(SupportsFloat, v)) - c)) ** 2  # 0-d array_like
        arr = np.asarray(v, dtype=float)
        if a == 0.0:
            return np.ones_like(arr)
        return 1.0 / np.cosh(a * (arr - c)) ** 2

    def inverse(self, u: ArrayLike) -> float | np.ndarray:
        r"""
        Evaluate the analytic inverse ``v = gamma^-1(u)``.

        .. math::

            \gamma^{-1}(u) = c + \frac{\operatorname{atanh}(\operatorname{clip}(a (u - c),
            -1 + 10^{-12}, 1 - 10^{-12}))}{a}

        The inverse exists only on the range ``|a (u - c)| < 1``.  Outside of it the
        argument of ``atanh`` is clipped to ``+/-(1 - 1e-12)``, which returns a finite but
        very large voltage (``|v - c| ~ 14.2/|a|``) of the correct sign; in closed loop that
        is covered by the amplifier saturation (see ``HysteresisCompensator``).

        Parameters
        ----------
        u : float or array_like
            Gamma-space value(s) in V.

        Returns
        -------
        float or numpy.ndarray
            Voltage(s) in V; float for scalar input.

        """
        if np.ndim(u) == 0:
            return self.inverse_value(float(cast(SupportsFloat, u)))  # a 0-d array_like
        arr = np.asarray(u, dtype=float)
        a, c = self.rate, self.center
        if a == 0.0:
            return arr.copy()
        return c + np.arctanh(np.clip(a * (arr - c), -ATANH_CLIP, ATANH_CLIP)) / a
