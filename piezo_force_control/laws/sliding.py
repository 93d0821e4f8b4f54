"""
The sliding-surface arithmetic shared by the robust laws (paper eq. 34, Remark 2).

Both robust laws, the paper's continuous form (``laws.RobustImpedanceController``)
and the discrete one (``discrete_law.DiscreteRobustController``), end in::

    T = T' - d_hat - eta1 S - eta2 sat(S / eps)                 (eq. 34, sat for sgn)

This module holds the saturation and its inverse, the surface S (N s) that makes this effort
equal a given one (what a bumpless hand-over presets), the parameter rows of eta1, eta2, eps
that every robust law reads (:data:`PARAMS`) and the check of their linear rate against a
law's stability bound (:func:`check_rate`).
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

from piezo_force_control.params.spec import blame, p as _p, ParameterError, ParamSpec

PARAMS: tuple[ParamSpec, ...] = (
    _p('sliding_gain', 6000.0, '1/s', 'Sliding-surface gain eta1 (eq. 34)', low=0.0),
    _p('switching_gain', 0.02, 'N', 'Switching gain eta2 (eq. 34)', low=0.0),
    _p('boundary_layer', 1e-5, 'N s', 'Boundary layer eps of sat(S/eps) (Remark 2)',
       low=0.0, low_open=True),
)
"""The robust term's gains eta1 (1/s), eta2 (N), eps (N s): rows of every robust law."""


def sat(value: float) -> float:
    """Return the unit saturation ``min(1, max(-1, value))`` (paper Remark 2)."""
    return 1.0 if value > 1.0 else (-1.0 if value < -1.0 else value)


def robust_term(surface: float, sliding_gain: float, switching_gain: float,
                boundary_layer: float) -> float:
    """
    Return ``eta1 S + eta2 sat(S / eps)`` (N), the part of eq. 34 that S contributes.

    Parameters
    ----------
    surface : float
        S (N s).
    sliding_gain, switching_gain, boundary_layer : float
        eta1 (1/s), eta2 (N), eps (N s).

    """
    return sliding_gain * surface + switching_gain * sat(surface / boundary_layer)


def surface_for(residual: float, sliding_gain: float, switching_gain: float,
                boundary_layer: float) -> float:
    """
    Return the S (N s) with ``eta1 S + eta2 sat(S / eps) = residual`` (N), or the nearest.

    The inverse of :func:`robust_term`, which rises with slope ``eta1 + eta2 / eps`` inside
    the boundary layer ``|S| <= eps`` and ``eta1`` outside it. A hand-over sets S to
    ``surface_for(T' - d_hat - T_last)`` so that eq. 34 gives ``T = T_last``. Without a linear
    term (``eta1 = 0``) a residual beyond ``eta2`` cannot be reached and S is ``+-eps``; with
    no robust term at all (``eta1 = eta2 = 0``) S is 0.

    Parameters
    ----------
    residual : float
        The part of the effort S must produce (N).
    sliding_gain, switching_gain, boundary_layer : float
        eta1 (1/s) >= 0, eta2 (N) >= 0, eps (N s) > 0.

    """
    inside = sliding_gain * boundary_layer + switching_gain  # robust_term at S = eps
    if inside == 0.0:
        return 0.0
    if abs(residual) <= inside:
        return residual * boundary_layer / inside  # linear zone: rate eta1 + eta2 / eps
    sign = math.copysign(1.0, residual)
    if sliding_gain == 0.0:
        return sign * boundary_layer
    return (residual - sign * switching_gain) / sliding_gain


def check_rate(values: Mapping[str, Any], changed: frozenset[str], limit: float,
               bound: str) -> None:
    """
    Raise unless the linear sliding rate ``eta1 + eta2 / eps`` (1/s) stays below ``limit``.

    ``bound`` states the limit in the message (the value, the law form it belongs to); the
    error names whichever of the gains or ``mode`` was just set.
    """
    rate = values['sliding_gain'] + values['switching_gain'] / values['boundary_layer']
    if not rate < limit:
        name = blame(changed, 'sliding_gain', 'switching_gain', 'boundary_layer', 'mode')
        raise ParameterError(name, values[name],
                             f'sliding_gain + switching_gain / boundary_layer = {rate:g} 1/s '
                             f'must stay below {bound} or the sliding loop diverges')
