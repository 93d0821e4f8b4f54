"""
The stability limits of the discrete loops: the one place that validation and docs use.

Each function returns the largest gain (or rate) a loop tolerates at a control period (s);
``params.cross_check`` rejects a parameter set at or above it, and the laws' docstrings refer
here. The derivations are in DEVELOPERS.md ("Discrete time").
"""

from __future__ import annotations

import math


def observer_stability_limit(period: float) -> float:
    """
    Return the largest observer gain L (1/s) the forward-Euler observer tolerates.

    Eq. 33 by forward Euler gives ``d_hat[k+1] = (1 - L dt) d_hat[k] + L dt d[k]``, stable
    for ``0 < L dt < 2`` and free of sign-alternating ringing for ``L dt <= 1``.
    """
    return 2.0 / period


def sliding_stability_limit(period: float) -> float:
    """
    Return the largest linear sliding rate ``eta1 + eta2 / eps`` (1/s) of the paper's law.

    Inside the boundary layer ``S' = -(eta1 + eta2 / eps) S + ...`` (eq. 14); forward Euler
    keeps it stable while that rate times the period stays below 2.
    """
    return 2.0 / period


def discrete_sliding_limit(period: float, delay: int) -> float:
    """
    Return the largest linear sliding rate ``eta1 + eta2 / eps`` (1/s) of the discrete form.

    ``S[k+1] = S[k] - g S[k-D]`` is stable for ``g < 2`` (D = 0) and ``g < 2 cos(pi D /
    (2 D + 1))`` in general (D = 1: g < 1), the Jury bound of ``z^(D+1) - z^D + g``.
    """
    return 2.0 * math.cos(math.pi * delay / (2 * delay + 1)) / period


def adrc_controller_limit(period: float) -> float:
    """
    Return the largest ADRC controller bandwidth omega_c (rad/s) for a control period (s).

    The discrete loop of ``y'' = u0`` (ZOH over ``h``) with ``u0 = -omega_c^2 y - 2 omega_c y'``
    has its largest eigenvalue modulus equal to 1 at ``omega_c h = 1``, and below 1 under it.
    """
    return 1.0 / period
