"""
Checks of hysteresis inputs: each raises ValueError naming the field, the value and the limit.

:func:`operator_parameters` is the one validation of a Prandtl-Ishlinskii operator's
parameters, used by the forward model, its inverse and (through them) the parameter reader.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike


def finite_float(name: str, value: Any) -> float:
    """Convert a scalar to a finite float or raise ValueError naming it."""
    try:
        fval = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a real number, got {value!r}') from None
    if not math.isfinite(fval):
        raise ValueError(f'{name} must be finite, got {fval!r}')
    return fval


def float_tuple(name: str, values: Any) -> tuple[float, ...]:
    """Convert a non-empty 1-D sequence to a tuple of finite floats or raise ValueError."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a sequence of real numbers, got {values!r}') from None
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f'{name} must be a non-empty 1-D sequence, got shape {arr.shape}')
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f'{name}[{i}] = {arr[i]!r} is not finite')
    return tuple(float(x) for x in arr)


def history(name: str, values: ArrayLike) -> np.ndarray:
    """Convert a signal history to a finite 1-D float array (a scalar is one sample)."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ValueError(f'{name} must be 1-D, got shape {arr.shape}')
    if arr.size and not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ValueError(f'{name}[{i}] = {arr[i]!r} is not finite')
    return arr


def state_vector(name: str, state: ArrayLike, n: int) -> np.ndarray:
    """Convert a play-state vector to a finite float array of length ``n``."""
    arr = np.array(state, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f'{name} must have {n} elements, got {arr.size}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name} must be finite, got {arr!r}')
    return arr


def interval(low: Any, high: Any, names: tuple[str, str] = ('v_min', 'v_max')
             ) -> tuple[float, float]:
    """Return ``(low, high)`` as finite floats with ``low < high`` (e.g. a voltage range, V)."""
    lo = finite_float(names[0], low)
    hi = finite_float(names[1], high)
    if not lo < hi:
        raise ValueError(f'{names[0]} = {lo!r} must be smaller than {names[1]} = {hi!r}')
    return lo, hi


def operator_parameters(thresholds: Any, weights: Any, offset: Any,
                        nonnegative: bool) -> tuple[tuple[float, ...], tuple[float, ...], float]:
    """
    Check the parameters of a (forward or inverse) Prandtl-Ishlinskii operator.

    Parameters
    ----------
    thresholds : sequence of float
        ``r_i``: strictly increasing from ``r_0 = 0``.
    weights : sequence of float
        ``p_i``, as many as thresholds: ``p_0 > 0`` (the minimum slope, so the inverse
        exists); with ``nonnegative`` also ``p_i >= 0`` (forward model; the weights of
        Kuhnen's inverse are negative for ``i >= 1``).
    offset : float
        ``q``, finite.
    nonnegative : bool
        Require ``p_i >= 0``.

    Returns
    -------
    tuple
        ``(thresholds, weights, offset)`` as tuples of Python floats and a float.

    Raises
    ------
    ValueError
        Naming the first field that breaks a rule, its value and the rule.

    """
    r = float_tuple('thresholds', thresholds)
    p = float_tuple('weights', weights)
    q = finite_float('offset', offset)
    if len(r) != len(p):
        raise ValueError(
            f'weights has {len(p)} elements but thresholds has {len(r)}; they must match')
    if r[0] != 0.0:
        raise ValueError(f'thresholds[0] = {r[0]!r} must be 0 (the linear operator)')
    for i in range(1, len(r)):
        if not r[i] > r[i - 1]:
            raise ValueError(
                f'thresholds[{i}] = {r[i]!r} is not greater than thresholds[{i - 1}] = '
                f'{r[i - 1]!r}; thresholds must be strictly increasing')
    if not p[0] > 0.0:
        raise ValueError(f'weights[0] = {p[0]!r} must be > 0 (it sets the minimum slope)')
    if nonnegative:
        for i, pi in enumerate(p):
            if pi < 0.0:
                raise ValueError(f'weights[{i}] = {pi!r} must be >= 0')
    return r, p, q
