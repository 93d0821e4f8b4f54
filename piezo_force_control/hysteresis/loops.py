"""
Closed-form facts of a model's periodic major loop: branches, stroke, width, slope bounds.

The major loop is the periodic loop of full sweeps between ``v_min`` and ``v_max`` (V) after
a demagnetised start at ``v_min``; its play states follow in closed form, so these facts need
no simulation (the tests check them against one).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from piezo_force_control.hysteresis.validation import interval

if TYPE_CHECKING:  # pragma: no cover
    from piezo_force_control.hysteresis.forward import PrandtlIshlinskii


def _loop_states(model: PrandtlIshlinskii, v_min: float, v_max: float
                 ) -> tuple[float, float, np.ndarray, np.ndarray]:
    """
    Return ``(u_min, u_max, z_top, z_bottom)`` of the periodic major loop.

    Starting demagnetised at ``v_min`` and sweeping to ``v_max``, the
    plays reach ``z_top = max(u_max - r, u_min)``; sweeping back down
    gives ``z_bottom = min(u_min + r, z_top)``, after which the loop is
    periodic.
    """
    lo, hi = interval(v_min, v_max)
    r = np.array(model.thresholds)
    u_lo = float(model.envelope(lo))
    u_hi = float(model.envelope(hi))
    z_top = np.maximum(u_hi - r, u_lo)
    z_bot = np.minimum(u_lo + r, z_top)
    return u_lo, u_hi, z_top, z_bot


def major_loop(model: PrandtlIshlinskii, v_min: float, v_max: float,
               n_points: int = 201) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the ascending and descending branches of the major loop.

    The major loop is the periodic loop of a full sweep between
    ``v_min`` and ``v_max`` after a demagnetised start at ``v_min``.
    Ascending branch: ``z_i = max(gamma(v) - r_i, zb_i)``; descending
    branch: ``z_i = min(gamma(v) + r_i, zt_i)``.

    Parameters
    ----------
    model : PrandtlIshlinskii
        The model.
    v_min, v_max : float
        Sweep limits in V, ``v_min < v_max``.
    n_points : int
        Number of voltage samples (>= 2).

    Returns
    -------
    v : numpy.ndarray, shape (n_points,)
        Voltage grid in V (increasing).
    y_ascending, y_descending : numpy.ndarray, shape (n_points,)
        Displacement in m on the ascending / descending branch.

    """
    if int(n_points) < 2:
        raise ValueError(f'n_points = {n_points!r} must be >= 2')
    u_lo, u_hi, z_top, z_bot = _loop_states(model, v_min, v_max)
    r, p = np.array(model.thresholds), np.array(model.weights)
    v = np.linspace(float(v_min), float(v_max), int(n_points))
    u = np.asarray(model.envelope(v))[:, None]
    asc = np.maximum(u - r, z_bot) @ p + model.offset
    desc = np.minimum(u + r, z_top) @ p + model.offset
    return v, asc, desc


def stroke(model: PrandtlIshlinskii, v_min: float, v_max: float) -> float:
    r"""
    Return the displacement range (m) of the major loop over ``[v_min, v_max]``.

    .. math::

        s = \sum_i p_i (z^{top}_i - z^{bot}_i)
          = \sum_{r_i \le A} 2 p_i (A - r_i), \quad
        A = (\gamma(v_{max}) - \gamma(v_{min})) / 2

    Parameters
    ----------
    model : PrandtlIshlinskii
        The model.
    v_min, v_max : float
        Sweep limits in V, ``v_min < v_max``.

    Returns
    -------
    float
        ``y(v_max) - y(v_min)`` on the periodic major loop, in m.

    """
    _, _, z_top, z_bot = _loop_states(model, v_min, v_max)
    p = np.array(model.weights)
    return float(np.dot(p, z_top - z_bot))


def max_loop_width(model: PrandtlIshlinskii, v_min: float, v_max: float) -> float:
    r"""
    Return the maximum vertical width (m) of the major loop.

    .. math::

        w = \max_{v} \left(y_{desc}(v) - y_{asc}(v)\right)

    The branch difference is piecewise linear in ``u = gamma(v)`` with
    break points at ``u = zt_i - r_i`` and ``u = zb_i + r_i``, so the
    maximum is evaluated exactly at those points and the loop ends.  For
    the symmetric loop without envelope this gives
    ``sum_i 2 p_i min(r_i, A - r_i)`` (``r_i <= A``) at mid stroke.

    Parameters
    ----------
    model : PrandtlIshlinskii
        The model.
    v_min, v_max : float
        Sweep limits in V, ``v_min < v_max``.

    Returns
    -------
    float
        Maximum hysteresis width in m; divide by :func:`stroke` for the
        relative width.

    """
    u_lo, u_hi, z_top, z_bot = _loop_states(model, v_min, v_max)
    r, p = np.array(model.thresholds), np.array(model.weights)
    cand = np.concatenate(([u_lo, u_hi], z_top - r, z_bot + r))
    u = np.clip(cand, u_lo, u_hi)[:, None]
    width = (np.minimum(u + r, z_top) - np.maximum(u - r, z_bot)) @ p
    return float(np.max(width))


def slope_bounds(model: PrandtlIshlinskii, v_min: float, v_max: float) -> tuple[float, float]:
    r"""
    Return lower and upper bounds (m/V) of the local gain ``dy/dv``.

    On any branch ``dy/dv = gamma'(v) sum_{i in active} p_i`` where the
    active set always contains ``i = 0`` and only operators with
    ``r_i < gamma(v_max) - gamma(v_min)`` can be active inside the
    interval.  Hence

    .. math::

        p_0 \min_v \gamma'(v) \;\le\; \frac{dy}{dv} \;\le\;
        \max_v \gamma'(v) \sum_{r_i < \Delta u} p_i

    Parameters
    ----------
    model : PrandtlIshlinskii
        The model.
    v_min, v_max : float
        Voltage interval in V, ``v_min < v_max``.

    Returns
    -------
    tuple of float
        ``(k_min, k_max)`` in m/V.

    """
    lo, hi = interval(v_min, v_max)
    r, p = np.array(model.thresholds), np.array(model.weights)
    env = model.envelope
    du = float(env(hi)) - float(env(lo))
    c = min(max(env.center, lo), hi)
    g_max = float(env.derivative(c))
    g_min = min(float(env.derivative(lo)), float(env.derivative(hi)))
    active = float(np.sum(p[r < du]))
    return model.weights[0] * g_min, active * g_max
