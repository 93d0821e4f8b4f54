"""
Identification of a generalized Prandtl-Ishlinskii model from measured (voltage, displacement).

Fixed threshold grid, weights by non-negative least squares, envelope by a variable-projection
search over its rate and center (coarse grid, then bounded Powell).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from piezo_force_control.hysteresis.envelope import TanhEnvelope
from piezo_force_control.hysteresis.forward import PrandtlIshlinskii
from piezo_force_control.hysteresis.operators import play_bank
from piezo_force_control.hysteresis.validation import finite_float, history


@dataclass(frozen=True)
class FitReport:
    """
    Quality of an identified model on its identification data.

    Attributes
    ----------
    rms_error_m : float
        Root-mean-square displacement error in m.
    max_error_m : float
        Maximum absolute displacement error in m.
    stroke_m : float
        Displacement range of the data, ``max(y) - min(y)``, in m.
    rms_error_pct_of_stroke : float
        ``100 * rms_error_m / stroke_m`` (%).
    max_error_pct_of_stroke : float
        ``100 * max_error_m / stroke_m`` (%).
    n_samples : int
        Number of samples used.

    """

    rms_error_m: float
    max_error_m: float
    stroke_m: float
    rms_error_pct_of_stroke: float
    max_error_pct_of_stroke: float
    n_samples: int


def _nnls_fit(u: np.ndarray, y: np.ndarray, r: np.ndarray,
              p0_min: float) -> tuple[np.ndarray, float, float]:
    """
    Fit weights (NNLS, ``p_0 >= p0_min``) and a free offset for fixed ``u``.

    The offset is eliminated by centring the regressors (exact for a free
    intercept): ``y - mean(y) = (Z - mean(Z)) p``.

    Returns
    -------
    weights, offset, sum of squared residuals

    """
    from scipy.optimize import nnls

    zs = play_bank(u, r, np.full(r.shape[0], u[0]))
    z_mean = zs.mean(axis=0)
    zc = zs - z_mean
    y_mean = float(y.mean())
    target = (y - y_mean) - p0_min * zc[:, 0]
    scale = float(np.max(np.abs(target))) or 1.0
    sol, _ = nnls(zc, target / scale, maxiter=50 * zc.shape[1])
    p = sol * scale
    p[0] += p0_min
    q = y_mean - float(np.dot(z_mean, p))
    resid = y - (q + zs @ p)
    return p, q, float(np.dot(resid, resid))


def identify(voltage: ArrayLike, displacement: ArrayLike, n_operators: int = 10,
             max_threshold: float | None = None,
             fit_envelope: bool = True) -> tuple[PrandtlIshlinskii, FitReport]:
    r"""
    Identify a generalized PI model from measured voltage/displacement data.

    The stage is assumed demagnetised at ``voltage[0]`` when the record
    starts.  Thresholds are fixed on the grid

    .. math:: r_i = \frac{i}{n} r_{max}, \quad i = 0, \dots, n - 1

    (``n = n_operators``).  For a given envelope ``gamma`` the output is
    linear in the weights, ``y = q + Z p`` with ``Z_{ki} = F_{r_i}[gamma(v)]
    (t_k)``; ``p`` is found by non-negative least squares
    (``scipy.optimize.nnls``) with the free offset ``q`` eliminated by
    centring.  ``p_0`` is kept ``>= 1e-3`` times the mean slope of the data
    (substitution ``p_0 = p_min + p_0'``, ``p_0' >= 0``) so that the
    inverse exists.  With ``fit_envelope`` the envelope rate ``a`` and
    center ``c`` minimise the NNLS residual (variable projection): a coarse
    grid followed by a bounded Powell search
    (``scipy.optimize.minimize``) over
    ``0 <= a <= min(1.5 / span, 0.95 / r_{n-1})`` and ``c`` within the
    voltage range.  The procedure is deterministic.

    Parameters
    ----------
    voltage : array_like, shape (N,)
        Applied voltage in V.
    displacement : array_like, shape (N,)
        Measured displacement in m.
    n_operators : int
        Number of play operators including the linear one (>= 1).
    max_threshold : float, optional
        ``r_max`` in V (gamma-space); default half the voltage span
        ``(max(v) - min(v)) / 2``.
    fit_envelope : bool
        Fit the envelope; otherwise ``gamma`` is the identity (classical
        PI).

    Returns
    -------
    model : PrandtlIshlinskii
        Identified model.
    report : FitReport
        Fit errors on the identification data.

    Raises
    ------
    ValueError
        On non-finite, mismatched, too short or constant input data, or
        invalid ``n_operators`` / ``max_threshold``.

    """
    from scipy.optimize import minimize

    v = history('voltage', voltage)
    y = history('displacement', displacement)
    if v.shape != y.shape:
        raise ValueError(
            f'voltage has {v.size} samples but displacement has {y.size}; they must match')
    n = int(n_operators)
    if n != n_operators or n < 1:
        raise ValueError(f'n_operators = {n_operators!r} must be an integer >= 1')
    if v.size < n + 2:
        raise ValueError(f'need at least n_operators + 2 = {n + 2} samples, got {v.size}')
    v_lo, v_hi = float(v.min()), float(v.max())
    span = v_hi - v_lo
    if not span > 0.0:
        raise ValueError('voltage is constant; the data must excite the stage')
    if max_threshold is None:
        r_max = 0.5 * span
    else:
        r_max = finite_float('max_threshold', max_threshold)
        if not r_max > 0.0:
            raise ValueError(f'max_threshold = {r_max!r} must be > 0')
    r = np.arange(n) / n * r_max
    y_span = float(y.max() - y.min())
    p0_min = 1e-3 * max(y_span, np.finfo(float).tiny) / span

    rate, center = 0.0, 0.5 * (v_lo + v_hi)
    if fit_envelope:
        half = 0.5 * span
        mid = 0.5 * (v_lo + v_hi)
        a_max = min(1.5 / span, 0.95 / r[-1]) * half if n > 1 else 1.5 / span * half
        y_norm = max(y_span, np.finfo(float).tiny) ** 2 * v.size

        def cost(x: np.ndarray) -> float:
            env = TanhEnvelope(x[0] / half, mid + x[1] * half)
            u = np.asarray(env(v), dtype=float)
            return _nnls_fit(u, y, r, p0_min)[2] / y_norm

        best_x = np.array([0.0, 0.0])
        best_f = cost(best_x)
        for a_n in np.linspace(0.0, a_max, 5)[1:]:
            for c_n in np.linspace(-1.0, 1.0, 5):
                x = np.array([a_n, c_n])
                f = cost(x)
                if f < best_f:
                    best_x, best_f = x, f
        res = minimize(cost, best_x, method='Powell',
                       bounds=[(0.0, a_max), (-1.0, 1.0)],
                       options={'xtol': 1e-10, 'ftol': 1e-14, 'maxfev': 2000})
        if res.fun < best_f:
            best_x = np.asarray(res.x, dtype=float)
        rate, center = float(best_x[0]) / half, mid + float(best_x[1]) * half
        if rate == 0.0:
            center = mid
    env = TanhEnvelope(rate, center)
    u = np.asarray(env(v), dtype=float)
    p, q, _ = _nnls_fit(u, y, r, p0_min)
    model = PrandtlIshlinskii(tuple(float(x) for x in r), tuple(float(x) for x in p),
                              float(q), env)
    err = model(v) - y
    rms = float(np.sqrt(np.mean(err ** 2)))
    mx = float(np.max(np.abs(err)))
    denom = y_span if y_span > 0.0 else float('nan')
    report = FitReport(rms_error_m=rms, max_error_m=mx, stroke_m=y_span,
                       rms_error_pct_of_stroke=100.0 * rms / denom,
                       max_error_pct_of_stroke=100.0 * mx / denom,
                       n_samples=int(v.size))
    return model, report
