"""
The play (backlash) operator: one step, and a bank of them over a whole input history.

``F_r`` with threshold ``r >= 0`` holds its output ``z`` while the input ``u`` stays in the
band ``[z - r, z + r]`` and follows ``u - r`` (ascending) or ``u + r`` (descending) outside::

    z[k] = max(u[k] - r, min(u[k] + r, z[k-1]))

Units follow the input (V in the forward model's gamma-space, m in the inverse model).
"""

from __future__ import annotations

from typing import cast, SupportsFloat

import numpy as np
from numpy.typing import ArrayLike

_CHUNK_ROWS = 32768


def play(u: ArrayLike, r: ArrayLike, z: ArrayLike) -> float | np.ndarray:
    """
    Advance the play operator by one input sample.

    Parameters
    ----------
    u : float or array_like
        New input sample (same unit as ``z``, e.g. V).
    r : float or array_like
        Threshold(s), ``r >= 0`` (same unit as ``u``).  An array evaluates a bank of play
        operators driven by the same input.
    z : float or array_like
        Previous output(s) of the operator(s).

    Returns
    -------
    float or numpy.ndarray
        New output(s) ``max(u - r, min(u + r, z))``; a Python float when all arguments are
        scalars, otherwise an array broadcast from ``u``, ``r`` and ``z``.

    Examples
    --------
    >>> play(1.0, 0.5, 0.0)   # leaves the band upwards: u - r
    0.5
    >>> play(0.2, 0.5, 0.0)   # inside the band: holds
    0.0

    """
    if np.ndim(u) == 0 and np.ndim(r) == 0 and np.ndim(z) == 0:
        # 0-d array_likes: numbers or 0-d arrays
        uf, rf = float(cast(SupportsFloat, u)), float(cast(SupportsFloat, r))
        zf = float(cast(SupportsFloat, z))
        return max(uf - rf, min(uf + rf, zf))
    u_arr = np.asarray(u, dtype=float)
    r_arr = np.asarray(r, dtype=float)
    return np.maximum(u_arr - r_arr, np.minimum(u_arr + r_arr, np.asarray(z, dtype=float)))


def play_bank(u: ArrayLike, r: ArrayLike, z0: ArrayLike) -> np.ndarray:
    """
    Run a bank of play operators over a whole input history (identification's regressors).

    Each step ``z[k] = clip(z[k-1], u[k] - r, u[k] + r)`` is a clamp map; compositions of
    clamp maps are clamp maps, ``clip(clip(z, a1, b1), a2, b2) = clip(z, clip(a1, a2, b2),
    clip(b1, a2, b2))``, so the recursion is an associative prefix scan evaluated in
    ``log2(N)`` vectorised passes (Hillis-Steele).  Only min/max selections are involved,
    hence the result is bit-identical to stepping :func:`play` sample by sample.

    Parameters
    ----------
    u : array_like, shape (N,)
        Input history.
    r : array_like, shape (n,)
        Thresholds.
    z0 : array_like, shape (n,)
        Operator states before ``u[0]``.

    Returns
    -------
    numpy.ndarray, shape (N, n)
        Operator outputs after each input sample.

    """
    u = np.asarray(u, dtype=float)
    r = np.asarray(r, dtype=float)
    z = np.asarray(z0, dtype=float)
    n_samples = u.shape[0]
    out = np.empty((n_samples, r.shape[0]))
    for start in range(0, n_samples, _CHUNK_ROWS):
        uc = u[start:start + _CHUNK_ROWS, None]
        lo = uc - r
        hi = uc + r
        d = 1
        m = lo.shape[0]
        while d < m:
            a_out = lo[d:]
            b_out = hi[d:]
            new_lo = np.minimum(np.maximum(lo[:-d], a_out), b_out)
            new_hi = np.minimum(np.maximum(hi[:-d], a_out), b_out)
            lo[d:] = new_lo
            hi[d:] = new_hi
            d *= 2
        block = out[start:start + m]
        np.minimum(np.maximum(z, lo, out=block), hi, out=block)
        z = block[-1]
    return out
