"""
Generalized Prandtl-Ishlinskii hysteresis model of a piezoelectric stage.

The model maps the amplifier output voltage ``v`` (V) to the actuator
displacement ``y`` (m).  It is the composition of a static, strictly
increasing *envelope* (input) function ``gamma`` and a classical
Prandtl-Ishlinskii (PI) operator ``Pi``::

    H = Pi o gamma,        y(t) = q + sum_i p_i F_{r_i}[gamma(v)](t)

where ``F_r`` is the play (backlash) operator with threshold ``r`` (V, in
gamma-space), ``p_i`` are the weights (m/V) and ``q`` is an offset (m).
Because the same envelope acts on ascending and descending branches, the
loops are asymmetric in ``v`` while the inverse stays analytic::

    H^-1 = gamma^-1 o Pi^-1

with ``Pi^-1`` again a PI operator (Kuhnen's inverse) whose thresholds and
weights follow in closed form from ``r_i`` and ``p_i``.

Contents
--------
play
    One step of the play operator, vectorised over thresholds.
TanhEnvelope
    The envelope ``gamma(v) = c + tanh(a (v - c)) / a`` and its inverse.
PrandtlIshlinskii, InversePrandtlIshlinskii
    Forward model ``v -> y`` and its analytic inverse ``y -> v``.
HysteresisCompensator
    Fast, stateful inverse-model feedforward ``y_ref -> v`` used by the
    controllers (one call per control period).
identify, FitReport
    Identification of a model from measured ``(v, y)`` data.
to_params, from_params, save_yaml, load_yaml
    Conversion to flat ROS 2 parameters and YAML parameter files.
representative_model
    Representative (not identified) P-615 NanoCube-class parameters.

All quantities are SI: voltages in V, displacements in m, weights in m/V.
The module is ROS-free; only numpy, scipy (identification) and PyYAML
(file I/O) are needed.

"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
from typing import Any, Mapping, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    'play',
    'TanhEnvelope',
    'PrandtlIshlinskii',
    'InversePrandtlIshlinskii',
    'HysteresisCompensator',
    'CompensationResult',
    'FitReport',
    'identify',
    'to_params',
    'from_params',
    'save_yaml',
    'load_yaml',
    'representative_model',
    'PARAM_PREFIX',
]

#: Prefix of the flat ROS 2 parameter names (``hysteresis.thresholds`` ...).
PARAM_PREFIX = 'hysteresis'

_ATANH_CLIP = 1.0 - 1e-12
_CHUNK_ROWS = 32768


# ---------------------------------------------------------------------------
# Play operator
# ---------------------------------------------------------------------------

def play(u: ArrayLike, r: ArrayLike, z: ArrayLike) -> float | np.ndarray:
    """
    Advance the backlash (play) operator by one input sample.

    The play operator ``F_r`` with threshold ``r >= 0`` has the output
    (state) ``z`` that follows the input ``u`` only when ``u`` leaves the
    band ``[z - r, z + r]``::

        z[k] = max(u[k] - r, min(u[k] + r, z[k-1]))

    i.e. while ``|u - z| <= r`` the output holds, on an ascending input it
    follows ``u - r`` and on a descending input ``u + r``.

    Parameters
    ----------
    u : float or array_like
        New input sample (same unit as ``z``, e.g. V).
    r : float or array_like
        Threshold(s), ``r >= 0`` (same unit as ``u``).  An array evaluates
        a bank of play operators driven by the same input.
    z : float or array_like
        Previous output(s) of the operator(s).

    Returns
    -------
    float or numpy.ndarray
        New output(s); a Python float when all arguments are scalars,
        otherwise an array broadcast from ``u``, ``r`` and ``z``.

    Examples
    --------
    >>> play(1.0, 0.5, 0.0)   # leaves the band upwards: u - r
    0.5
    >>> play(0.2, 0.5, 0.0)   # inside the band: holds
    0.0

    """
    if np.ndim(u) == 0 and np.ndim(r) == 0 and np.ndim(z) == 0:
        uf, rf, zf = float(u), float(r), float(z)  # type: ignore[arg-type]
        return max(uf - rf, min(uf + rf, zf))
    u_arr = np.asarray(u, dtype=float)
    r_arr = np.asarray(r, dtype=float)
    return np.maximum(u_arr - r_arr, np.minimum(u_arr + r_arr, np.asarray(z, dtype=float)))


def _play_bank(u: np.ndarray, r: np.ndarray, z0: np.ndarray) -> np.ndarray:
    """
    Run a bank of play operators over a whole input history.

    Each step ``z[k] = clip(z[k-1], u[k] - r, u[k] + r)`` is a clamp map;
    compositions of clamp maps are clamp maps, ``clip(clip(z, a1, b1), a2,
    b2) = clip(z, clip(a1, a2, b2), clip(b1, a2, b2))``, so the recursion is
    an associative prefix scan evaluated in ``log2(N)`` vectorised passes
    (Hillis-Steele).  Only min/max selections are involved, hence the result
    is bit-identical to the sequential loop.

    Parameters
    ----------
    u : numpy.ndarray, shape (N,)
        Input history.
    r : numpy.ndarray, shape (n,)
        Thresholds.
    z0 : numpy.ndarray, shape (n,)
        Operator states before ``u[0]``.

    Returns
    -------
    numpy.ndarray, shape (N, n)
        Operator outputs after each input sample.

    """
    n_samples = u.shape[0]
    out = np.empty((n_samples, r.shape[0]))
    z = z0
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


# ---------------------------------------------------------------------------
# Envelope function
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class TanhEnvelope:
    r"""
    Strictly increasing envelope (input) function of the generalized PI model.

    .. math::

        \gamma(v) = c + \frac{\tanh(a (v - c))}{a}, \qquad
        \gamma'(v) = \operatorname{sech}^2(a (v - c)) \in (0, 1]

    with rate ``a`` (1/V) and center ``c`` (V); ``gamma(c) = c`` and
    ``gamma'(c) = 1``.  For ``a == 0`` it is the identity (classical PI).
    ``gamma`` is even in ``a``: a negative rate gives the same function as
    ``|a|``.  Its range is the open interval ``(c - 1/|a|, c + 1/|a|)``.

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
        for name in ('rate', 'center'):
            value = getattr(self, name)
            try:
                fval = float(value)
            except (TypeError, ValueError):
                raise ValueError(f'envelope {name} must be a real number, got {value!r}')
            if not math.isfinite(fval):
                raise ValueError(f'envelope {name} must be finite, got {fval!r}')
            object.__setattr__(self, name, fval)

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
        a, c = self.rate, self.center
        if np.ndim(v) == 0:
            vf = float(v)  # type: ignore[arg-type]
            return vf if a == 0.0 else c + math.tanh(a * (vf - c)) / a
        arr = np.asarray(v, dtype=float)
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
            return 1.0 if a == 0.0 else 1.0 / math.cosh(a * (float(v) - c)) ** 2  # type: ignore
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

        The inverse exists only on the range ``|a (u - c)| < 1``.  Outside
        of it the argument of ``atanh`` is clipped to ``+/-(1 - 1e-12)``,
        which returns a finite but very large voltage
        (``|v - c| ~ 14.2/|a|``) of the correct sign; in closed loop that
        is covered by the amplifier saturation (see
        :class:`HysteresisCompensator`).

        Parameters
        ----------
        u : float or array_like
            Gamma-space value(s) in V.

        Returns
        -------
        float or numpy.ndarray
            Voltage(s) in V; float for scalar input.

        """
        a, c = self.rate, self.center
        if np.ndim(u) == 0:
            uf = float(u)  # type: ignore[arg-type]
            if a == 0.0:
                return uf
            x = a * (uf - c)
            x = _ATANH_CLIP if x > _ATANH_CLIP else (-_ATANH_CLIP if x < -_ATANH_CLIP else x)
            return c + math.atanh(x) / a
        arr = np.asarray(u, dtype=float)
        if a == 0.0:
            return arr.copy()
        return c + np.arctanh(np.clip(a * (arr - c), -_ATANH_CLIP, _ATANH_CLIP)) / a


# ---------------------------------------------------------------------------
# Validation helpers
# ---------------------------------------------------------------------------

def _as_float_tuple(name: str, values: Any) -> tuple[float, ...]:
    """Convert a 1-D sequence to a tuple of finite floats or raise ValueError."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a sequence of real numbers, got {values!r}')
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f'{name} must be a non-empty 1-D sequence, got shape {arr.shape}')
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f'{name}[{i}] = {arr[i]!r} is not finite')
    return tuple(float(x) for x in arr)


def _as_finite_float(name: str, value: Any) -> float:
    """Convert a scalar to a finite float or raise ValueError naming it."""
    try:
        fval = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a real number, got {value!r}')
    if not math.isfinite(fval):
        raise ValueError(f'{name} must be finite, got {fval!r}')
    return fval


def _as_history(name: str, values: ArrayLike) -> np.ndarray:
    """Convert a signal history to a finite 1-D float array."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ValueError(f'{name} must be 1-D, got shape {arr.shape}')
    if arr.size and not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ValueError(f'{name}[{i}] = {arr[i]!r} is not finite')
    return arr


def _as_state(name: str, state: ArrayLike, n: int) -> np.ndarray:
    """Convert a play-state vector to a finite float array of length ``n``."""
    arr = np.array(state, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f'{name} must have {n} elements, got {arr.size}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name} must be finite, got {arr!r}')
    return arr


def _check_range(v_min: float, v_max: float) -> tuple[float, float]:
    lo = _as_finite_float('v_min', v_min)
    hi = _as_finite_float('v_max', v_max)
    if not lo < hi:
        raise ValueError(f'v_min = {lo!r} must be smaller than v_max = {hi!r}')
    return lo, hi


# ---------------------------------------------------------------------------
# Forward model
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class PrandtlIshlinskii:
    r"""
    Generalized Prandtl-Ishlinskii model from voltage (V) to displacement (m).

    .. math::

        y(t) = q + \sum_{i=0}^{n} p_i\, F_{r_i}[\gamma(v)](t)

    with play operators ``F_r`` (see :func:`play`), thresholds
    ``0 = r_0 < r_1 < ... < r_n`` (V, in gamma-space), weights ``p_0 > 0``,
    ``p_i >= 0`` (m/V), offset ``q`` (m) and envelope ``gamma``
    (:class:`TanhEnvelope`).  The state of the model is the vector of play
    outputs ``z_i`` (V, gamma-space); ``z_0 = gamma(v)`` always.

    Parameters
    ----------
    thresholds : sequence of float
        ``r_i`` in V, strictly increasing with ``r_0 = 0``.
    weights : sequence of float
        ``p_i`` in m/V, ``p_0 > 0`` and ``p_i >= 0``.
    offset : float, optional
        ``q`` in m (default 0).
    envelope : TanhEnvelope, optional
        Input function (default: identity, the classical PI model).  Its
        rate must satisfy ``|a| r_n < 1`` so that every operator can be
        traversed inside the envelope's range ``2/|a|``.

    Raises
    ------
    ValueError
        If a field is non-finite, the lengths differ, the thresholds are not
        strictly increasing from 0, ``p_0 <= 0``, a weight is negative or
        ``|a| r_n >= 1``.  The message names the field and the value.

    """

    thresholds: tuple[float, ...]
    weights: tuple[float, ...]
    offset: float = 0.0
    envelope: TanhEnvelope = field(default_factory=TanhEnvelope)

    def __post_init__(self) -> None:
        """Validate the parameters and cache derived arrays."""
        r = _as_float_tuple('thresholds', self.thresholds)
        p = _as_float_tuple('weights', self.weights)
        q = _as_finite_float('offset', self.offset)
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
        for i, pi in enumerate(p):
            if pi < 0.0:
                raise ValueError(f'weights[{i}] = {pi!r} must be >= 0')
        env = self.envelope
        if not isinstance(env, TanhEnvelope):
            raise ValueError(f'envelope must be a TanhEnvelope, got {env!r}')
        if abs(env.rate) * r[-1] >= 1.0:
            raise ValueError(
                f'envelope rate = {env.rate!r} 1/V is too large: |rate| * thresholds[-1] = '
                f'{abs(env.rate) * r[-1]!r} must be < 1')
        object.__setattr__(self, 'thresholds', r)
        object.__setattr__(self, 'weights', p)
        object.__setattr__(self, 'offset', q)
        r_arr = np.array(r)
        p_arr = np.array(p)
        cum = np.cumsum(p_arr)
        rhat = np.array([float(np.dot(p_arr[:i + 1], r_arr[i] - r_arr[:i + 1]))
                         for i in range(len(r))])
        phat = np.empty_like(p_arr)
        phat[0] = 1.0 / p_arr[0]
        phat[1:] = -p_arr[1:] / (cum[1:] * cum[:-1])
        for name, value in (('_r', r_arr), ('_p', p_arr), ('_cum', cum),
                            ('_rhat', rhat), ('_phat', phat)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    # -- basic properties ---------------------------------------------------

    @property
    def n_operators(self) -> int:
        """Return the number of play operators ``n + 1`` (including the linear one)."""
        return len(self.thresholds)

    @property
    def inverse_thresholds(self) -> np.ndarray:
        r"""
        Thresholds of Kuhnen's inverse PI operator (m).

        .. math:: \hat r_i = \sum_{j \le i} p_j (r_i - r_j)
        """
        return self._rhat.copy()

    @property
    def inverse_weights(self) -> np.ndarray:
        r"""
        Weights of Kuhnen's inverse PI operator (V/m).

        .. math::

            \hat p_0 = \frac{1}{p_0}, \qquad
            \hat p_i = -\frac{p_i}{(p_0 + \dots + p_i)(p_0 + \dots + p_{i-1})}
        """
        return self._phat.copy()

    # -- state --------------------------------------------------------------

    def initial_state(self, v0: float = 0.0) -> np.ndarray:
        """
        Return the demagnetised play states at the input voltage ``v0``.

        All plays equal ``gamma(v0)`` (V); the model output is then
        ``q + gamma(v0) * sum_i p_i``.

        Parameters
        ----------
        v0 : float
            Voltage in V at which the stage rests (default 0 V).

        Returns
        -------
        numpy.ndarray, shape (n_operators,)
            Play states in V (gamma-space).

        """
        u0 = self.envelope(_as_finite_float('v0', v0))
        return np.full(self.n_operators, u0)

    def output(self, state: ArrayLike) -> float:
        """Return the displacement ``y = q + sum_i p_i z_i`` (m) of a play state."""
        z = _as_state('state', state, self.n_operators)
        return self.offset + float(np.dot(self._p, z))

    def inverse_state(self, state: ArrayLike) -> np.ndarray:
        r"""
        Map forward play states to the states of the inverse model.

        For a state reachable from a demagnetised start the play outputs
        are 1-Lipschitz in the threshold, ``|z_i - z_j| <= |r_i - r_j|``,
        and the inverse operator (driven by ``w = y - q``) has the states

        .. math::

            \hat z_i = (p_0 + \dots + p_i)\, z_i + \sum_{j > i} p_j z_j

        with ``|w - \hat z_i| <= \hat r_i`` and
        ``\sum_i \hat p_i \hat z_i = z_0 = \gamma(v)``, so that the inverse
        continues exactly from the forward model's current point.  The
        offset is handled by the input ``w = y - q`` of the inverse model,
        so ``\hat z`` carries no offset; ``\hat z_0 = w``.

        Parameters
        ----------
        state : array_like, shape (n_operators,)
            Forward play states ``z_i`` in V (gamma-space).

        Returns
        -------
        numpy.ndarray, shape (n_operators,)
            Inverse play states ``zhat_i`` in m (offset-free).

        """
        z = _as_state('state', state, self.n_operators)
        pz = self._p * z
        tail = np.concatenate((np.cumsum(pz[::-1])[::-1][1:], [0.0]))
        return self._cum * z + tail

    # -- evaluation ---------------------------------------------------------

    def evaluate(self, v_history: ArrayLike,
                 state: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
        """
        Simulate the displacement for a voltage history.

        Parameters
        ----------
        v_history : array_like, shape (N,)
            Voltages in V, one per sample.
        state : array_like, optional
            Play states (V, gamma-space) before the first sample; default
            :meth:`initial_state` at ``v_history[0]``.

        Returns
        -------
        y : numpy.ndarray, shape (N,)
            Displacement in m after each sample.
        state : numpy.ndarray, shape (n_operators,)
            Play states after the last sample (pass back to continue).

        """
        v = _as_history('v_history', v_history)
        if state is None:
            z0 = self.initial_state(float(v[0])) if v.size else self.initial_state()
        else:
            z0 = _as_state('state', state, self.n_operators)
        if v.size == 0:
            return np.empty(0), z0
        u = np.asarray(self.envelope(v), dtype=float)
        zs = _play_bank(u, self._r, z0)
        return self.offset + zs @ self._p, zs[-1].copy()

    def __call__(self, v_history: ArrayLike, state: ArrayLike | None = None) -> np.ndarray:
        """Return only the displacement (m) of :meth:`evaluate`."""
        return self.evaluate(v_history, state)[0]

    def inverse(self) -> InversePrandtlIshlinskii:
        """Return the analytic inverse model ``H^-1 = gamma^-1 o Pi^-1``."""
        return InversePrandtlIshlinskii(
            thresholds=tuple(float(x) for x in self._rhat),
            weights=tuple(float(x) for x in self._phat),
            offset=self.offset,
            envelope=self.envelope)

    # -- major-loop facts ---------------------------------------------------

    def _loop_states(self, v_min: float, v_max: float
                     ) -> tuple[float, float, np.ndarray, np.ndarray]:
        """
        Return ``(u_min, u_max, z_top, z_bottom)`` of the periodic major loop.

        Starting demagnetised at ``v_min`` and sweeping to ``v_max``, the
        plays reach ``z_top = max(u_max - r, u_min)``; sweeping back down
        gives ``z_bottom = min(u_min + r, z_top)``, after which the loop is
        periodic.
        """
        lo, hi = _check_range(v_min, v_max)
        u_lo = float(self.envelope(lo))
        u_hi = float(self.envelope(hi))
        z_top = np.maximum(u_hi - self._r, u_lo)
        z_bot = np.minimum(u_lo + self._r, z_top)
        return u_lo, u_hi, z_top, z_bot

    def major_loop(self, v_min: float, v_max: float,
                   n_points: int = 201) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Return the ascending and descending branches of the major loop.

        The major loop is the periodic loop of a full sweep between
        ``v_min`` and ``v_max`` after a demagnetised start at ``v_min``.
        Ascending branch: ``z_i = max(gamma(v) - r_i, zb_i)``; descending
        branch: ``z_i = min(gamma(v) + r_i, zt_i)``.

        Parameters
        ----------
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
        u_lo, u_hi, z_top, z_bot = self._loop_states(v_min, v_max)
        v = np.linspace(float(v_min), float(v_max), int(n_points))
        u = np.asarray(self.envelope(v))[:, None]
        asc = np.maximum(u - self._r, z_bot) @ self._p + self.offset
        desc = np.minimum(u + self._r, z_top) @ self._p + self.offset
        return v, asc, desc

    def stroke(self, v_min: float, v_max: float) -> float:
        r"""
        Return the displacement range (m) of the major loop over ``[v_min, v_max]``.

        .. math::

            s = \sum_i p_i (z^{top}_i - z^{bot}_i)
              = \sum_{r_i \le A} 2 p_i (A - r_i), \quad
            A = (\gamma(v_{max}) - \gamma(v_{min})) / 2

        Parameters
        ----------
        v_min, v_max : float
            Sweep limits in V, ``v_min < v_max``.

        Returns
        -------
        float
            ``y(v_max) - y(v_min)`` on the periodic major loop, in m.

        """
        _, _, z_top, z_bot = self._loop_states(v_min, v_max)
        return float(np.dot(self._p, z_top - z_bot))

    def max_loop_width(self, v_min: float, v_max: float) -> float:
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
        v_min, v_max : float
            Sweep limits in V, ``v_min < v_max``.

        Returns
        -------
        float
            Maximum hysteresis width in m; divide by :meth:`stroke` for the
            relative width.

        """
        u_lo, u_hi, z_top, z_bot = self._loop_states(v_min, v_max)
        cand = np.concatenate(([u_lo, u_hi], z_top - self._r, z_bot + self._r))
        u = np.clip(cand, u_lo, u_hi)[:, None]
        width = (np.minimum(u + self._r, z_top) - np.maximum(u - self._r, z_bot)) @ self._p
        return float(np.max(width))

    def slope_bounds(self, v_min: float, v_max: float) -> tuple[float, float]:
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
        v_min, v_max : float
            Voltage interval in V, ``v_min < v_max``.

        Returns
        -------
        tuple of float
            ``(k_min, k_max)`` in m/V.

        """
        lo, hi = _check_range(v_min, v_max)
        env = self.envelope
        du = float(env(hi)) - float(env(lo))
        c = min(max(env.center, lo), hi)
        g_max = float(env.derivative(c))
        g_min = min(float(env.derivative(lo)), float(env.derivative(hi)))
        active = float(np.sum(self._p[self._r < du]))
        return self.weights[0] * g_min, active * g_max


# ---------------------------------------------------------------------------
# Inverse model
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class InversePrandtlIshlinskii:
    r"""
    Analytic inverse of a generalized PI model, displacement (m) to voltage (V).

    .. math::

        v(t) = \gamma^{-1}\Big(\sum_{i=0}^{n} \hat p_i\,
               F_{\hat r_i}[y - q](t)\Big)

    Normally obtained from :meth:`PrandtlIshlinskii.inverse`.  The weights
    ``phat_i`` (V/m) for ``i >= 1`` are negative; the thresholds ``rhat_i``
    (m) are strictly increasing from 0.  The state ``zhat`` (m) is the
    vector of play outputs driven by ``w = y - q``.

    Parameters
    ----------
    thresholds : sequence of float
        ``rhat_i`` in m.
    weights : sequence of float
        ``phat_i`` in V/m, ``phat_0 > 0``.
    offset : float
        Offset ``q`` (m) of the forward model.
    envelope : TanhEnvelope
        Envelope of the forward model (its inverse is applied last).

    """

    thresholds: tuple[float, ...]
    weights: tuple[float, ...]
    offset: float = 0.0
    envelope: TanhEnvelope = field(default_factory=TanhEnvelope)

    def __post_init__(self) -> None:
        """Validate the parameters and cache arrays."""
        r = _as_float_tuple('thresholds', self.thresholds)
        p = _as_float_tuple('weights', self.weights)
        if len(r) != len(p):
            raise ValueError(
                f'weights has {len(p)} elements but thresholds has {len(r)}; they must match')
        if r[0] != 0.0:
            raise ValueError(f'thresholds[0] = {r[0]!r} must be 0')
        for i in range(1, len(r)):
            if not r[i] > r[i - 1]:
                raise ValueError(
                    f'thresholds[{i}] = {r[i]!r} is not greater than thresholds[{i - 1}] = '
                    f'{r[i - 1]!r}; thresholds must be strictly increasing')
        if not p[0] > 0.0:
            raise ValueError(f'weights[0] = {p[0]!r} must be > 0')
        if not isinstance(self.envelope, TanhEnvelope):
            raise ValueError(f'envelope must be a TanhEnvelope, got {self.envelope!r}')
        object.__setattr__(self, 'thresholds', r)
        object.__setattr__(self, 'weights', p)
        object.__setattr__(self, 'offset', _as_finite_float('offset', self.offset))
        for name, value in (('_r', np.array(r)), ('_p', np.array(p))):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n_operators(self) -> int:
        """Return the number of play operators."""
        return len(self.thresholds)

    def initial_state(self, y0: float) -> np.ndarray:
        """
        Return the demagnetised inverse states at displacement ``y0`` (m).

        All plays equal ``y0 - q``; this matches the forward state
        :meth:`PrandtlIshlinskii.initial_state` at the voltage producing
        ``y0``.
        """
        return np.full(self.n_operators, _as_finite_float('y0', y0) - self.offset)

    def evaluate(self, y_history: ArrayLike,
                 state: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
        """
        Compute the voltage history that produces a displacement history.

        Parameters
        ----------
        y_history : array_like, shape (N,)
            Desired displacements in m.
        state : array_like, optional
            Inverse play states (m, offset-free) before the first sample,
            e.g. from :meth:`PrandtlIshlinskii.inverse_state`; default
            :meth:`initial_state` at ``y_history[0]``.

        Returns
        -------
        v : numpy.ndarray, shape (N,)
            Voltages in V.  Requests outside the envelope's range yield the
            clipped, very large voltages described in
            :meth:`TanhEnvelope.inverse`.
        state : numpy.ndarray, shape (n_operators,)
            Inverse play states after the last sample.

        """
        y = _as_history('y_history', y_history)
        if state is None:
            z0 = self.initial_state(float(y[0])) if y.size else np.zeros(self.n_operators)
        else:
            z0 = _as_state('state', state, self.n_operators)
        if y.size == 0:
            return np.empty(0), z0
        zs = _play_bank(y - self.offset, self._r, z0)
        v = np.asarray(self.envelope.inverse(zs @ self._p), dtype=float)
        return v, zs[-1].copy()

    def __call__(self, y_history: ArrayLike, state: ArrayLike | None = None) -> np.ndarray:
        """Return only the voltage (V) of :meth:`evaluate`."""
        return self.evaluate(y_history, state)[0]


# ---------------------------------------------------------------------------
# Compensator
# ---------------------------------------------------------------------------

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

    Holds the play states ``z`` of the forward model, the single source of
    truth.  Each :meth:`command` call

    1. maps ``z`` to inverse states ``zhat`` (see
       :meth:`PrandtlIshlinskii.inverse_state`),
    2. evaluates ``v = gamma^-1(sum_i phat_i F_{rhat_i}[y - q])`` for the
       requested displacement,
    3. clamps ``v`` to ``[voltage_min, voltage_max]`` and
    4. advances the forward state with the clamped voltage, so the inverse
       never winds up during saturation; ``applied_displacement = H(v)``.

    The arithmetic is done with plain Python floats because numpy's per-call
    overhead dominates for the ~10-16 operators used here.

    Parameters
    ----------
    model : PrandtlIshlinskii
        Forward hysteresis model.
    voltage_min, voltage_max : float
        Amplifier output limits in V, ``voltage_min < voltage_max``.
    initial_voltage : float, optional
        Voltage (V) of the demagnetised initial state; default
        ``voltage_min``.

    """

    def __init__(self, model: PrandtlIshlinskii, voltage_min: float, voltage_max: float,
                 initial_voltage: float | None = None) -> None:
        """Create the compensator and reset it to ``initial_voltage``."""
        if not isinstance(model, PrandtlIshlinskii):
            raise ValueError(f'model must be a PrandtlIshlinskii, got {type(model).__name__}')
        vmin = _as_finite_float('voltage_min', voltage_min)
        vmax = _as_finite_float('voltage_max', voltage_max)
        if not vmin < vmax:
            raise ValueError(
                f'voltage_min = {vmin!r} must be smaller than voltage_max = {vmax!r}')
        self._model = model
        self._vmin = vmin
        self._vmax = vmax
        n = model.n_operators
        r = [float(x) for x in model._r]
        p = [float(x) for x in model._p]
        cum = [float(x) for x in model._cum]
        rhat = [float(x) for x in model._rhat]
        phat = [float(x) for x in model._phat]
        self._fwd = tuple(zip(r, p))
        self._rev = tuple((i, p[i], cum[i], rhat[i], phat[i]) for i in reversed(range(n)))
        self._q = model.offset
        self._rate = model.envelope.rate
        self._center = model.envelope.center
        self._initial_voltage = vmin if initial_voltage is None else _as_finite_float(
            'initial_voltage', initial_voltage)
        self._z: list[float] = []
        self.voltage = 0.0
        self.applied_displacement = 0.0
        self.clamped = False
        self.reset(self._initial_voltage)

    # -- properties ---------------------------------------------------------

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
        return np.array(self._z)

    # -- state handling -----------------------------------------------------

    def reset(self, v0: float | None = None) -> None:
        """
        Reset to the demagnetised state at ``v0`` (V, default initial voltage).

        ``v0`` is clamped to the voltage limits; :attr:`voltage`,
        :attr:`applied_displacement` and :attr:`clamped` are updated.
        """
        v = self._initial_voltage if v0 is None else _as_finite_float('v0', v0)
        v = min(max(v, self._vmin), self._vmax)
        u = float(self._model.envelope(v))
        self._z = [u] * len(self._fwd)
        self.voltage = v
        self.applied_displacement = self._q + u * float(np.sum(self._model._p))
        self.clamped = False

    def set_state(self, state: ArrayLike) -> None:
        """
        Overwrite the forward play states (V, gamma-space), e.g. to resynchronise.

        The state must be reachable from a demagnetised start for the
        inverse-state relation to hold.
        """
        z = _as_state('state', state, len(self._fwd))
        self._z = [float(x) for x in z]
        self.applied_displacement = self._q + float(np.dot(self._model._p, z))
        u = self._z[0]
        self.voltage = float(self._model.envelope.inverse(u))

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
        v = self._vmin if v < self._vmin else (self._vmax if v > self._vmax else v)
        self.voltage = v
        self.applied_displacement = self._step_forward(v, self._z)
        return self.applied_displacement

    # -- core ---------------------------------------------------------------

    def _step_forward(self, v: float, z: list[float]) -> float:
        """Update ``z`` in place with voltage ``v``; return ``H(v)`` in m."""
        a = self._rate
        if a == 0.0:
            u = v
        else:
            c = self._center
            u = c + math.tanh(a * (v - c)) / a
        acc = self._q
        i = 0
        for r, p in self._fwd:
            zi = z[i]
            lo = u - r
            if zi < lo:
                zi = lo
            else:
                hi = u + r
                if zi > hi:
                    zi = hi
            z[i] = zi
            acc += p * zi
            i += 1
        return acc

    def _inverse_voltage(self, y: float) -> float:
        """Return the unclamped ``H^-1(y)`` (V) from the current forward state."""
        w = y - self._q
        z = self._z
        s = 0.0
        u = 0.0
        for i, p, cum, rh, ph in self._rev:
            zi = z[i]
            zh = cum * zi + s
            s += p * zi
            lo = w - rh
            if zh < lo:
                zh = lo
            else:
                hi = w + rh
                if zh > hi:
                    zh = hi
            u += ph * zh
        a = self._rate
        if a == 0.0:
            return u
        c = self._center
        x = a * (u - c)
        if x > _ATANH_CLIP:
            x = _ATANH_CLIP
        elif x < -_ATANH_CLIP:
            x = -_ATANH_CLIP
        return c + math.atanh(x) / a

    def command(self, displacement_m: float) -> float:
        """
        Return the voltage for a desired displacement and commit the step.

        Computes ``v = H^-1(y)`` from the current state, clamps it to
        ``[voltage_min, voltage_max]``, advances the forward state with the
        clamped voltage and stores :attr:`voltage`,
        :attr:`applied_displacement` (``H(v)``, m; equal to the request to
        rounding when not clamped) and :attr:`clamped`.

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
        y = float(displacement_m)
        if not y - y == 0.0:
            raise ValueError(f'displacement_m must be finite, got {y!r}')
        v = self._inverse_voltage(y)
        if v < self._vmin:
            v = self._vmin
            self.clamped = True
        elif v > self._vmax:
            v = self._vmax
            self.clamped = True
        else:
            self.clamped = False
        self.voltage = v
        self.applied_displacement = self._step_forward(v, self._z)
        return v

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
        y = float(displacement_m)
        if not y - y == 0.0:
            raise ValueError(f'displacement_m must be finite, got {y!r}')
        v = self._inverse_voltage(y)
        clamped = v < self._vmin or v > self._vmax
        v = self._vmin if v < self._vmin else (self._vmax if v > self._vmax else v)
        return CompensationResult(v, self._step_forward(v, list(self._z)), clamped)

    def peek(self, displacement_m: float) -> float:
        """Return the (clamped) voltage (V) :meth:`command` would return, without committing."""
        return self.peek_detailed(displacement_m).voltage


# ---------------------------------------------------------------------------
# Identification
# ---------------------------------------------------------------------------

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

    zs = _play_bank(u, r, np.full(r.shape[0], u[0]))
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

    v = _as_history('voltage', voltage)
    y = _as_history('displacement', displacement)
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
        r_max = _as_finite_float('max_threshold', max_threshold)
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


# ---------------------------------------------------------------------------
# Parameters and YAML
# ---------------------------------------------------------------------------

def to_params(model: PrandtlIshlinskii, prefix: str = PARAM_PREFIX) -> dict[str, Any]:
    """
    Convert a model to flat ROS 2 parameters.

    Parameters
    ----------
    model : PrandtlIshlinskii
        The model.
    prefix : str
        Parameter-name prefix (default ``'hysteresis'``).

    Returns
    -------
    dict
        ``{prefix + '.thresholds': [V], '.weights': [m/V], '.offset': m,
        '.envelope_rate': 1/V, '.envelope_center': V}`` with Python floats.

    """
    return {
        f'{prefix}.thresholds': [float(x) for x in model.thresholds],
        f'{prefix}.weights': [float(x) for x in model.weights],
        f'{prefix}.offset': float(model.offset),
        f'{prefix}.envelope_rate': float(model.envelope.rate),
        f'{prefix}.envelope_center': float(model.envelope.center),
    }


def from_params(params: Mapping[str, Any], prefix: str = PARAM_PREFIX) -> PrandtlIshlinskii:
    """
    Build a model from flat ROS 2 parameters (see :func:`to_params`).

    ``offset``, ``envelope_rate`` and ``envelope_center`` default to 0 when
    absent; ``thresholds`` and ``weights`` are required.

    Raises
    ------
    ValueError
        If a required key is missing or a value is invalid (the message
        names the parameter).

    """
    def get(key: str, default: Any = None) -> Any:
        name = f'{prefix}.{key}'
        if name in params:
            return params[name]
        if default is None:
            raise ValueError(f'missing parameter {name!r}')
        return default

    return PrandtlIshlinskii(
        thresholds=_as_float_tuple(f'{prefix}.thresholds', get('thresholds')),
        weights=_as_float_tuple(f'{prefix}.weights', get('weights')),
        offset=_as_finite_float(f'{prefix}.offset', get('offset', 0.0)),
        envelope=TanhEnvelope(
            _as_finite_float(f'{prefix}.envelope_rate', get('envelope_rate', 0.0)),
            _as_finite_float(f'{prefix}.envelope_center', get('envelope_center', 0.0))))


def save_yaml(model: PrandtlIshlinskii, path: str | os.PathLike[str],
              node_name: str = '/**') -> None:
    """
    Write a model as a ROS 2 parameter file.

    Layout::

        <node_name>:
          ros__parameters:
            hysteresis:
              thresholds: [...]   # V
              weights: [...]      # m/V
              offset: ...         # m
              envelope_rate: ...  # 1/V
              envelope_center: ...  # V

    Floats are written with ``repr`` precision, so :func:`load_yaml` returns
    an equal model.
    """
    import yaml

    block = {key.split('.', 1)[1]: value for key, value in to_params(model).items()}
    doc = {node_name: {'ros__parameters': {PARAM_PREFIX: block}}}
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(doc, stream, default_flow_style=None, sort_keys=False)


def _find_blocks(node: Any, found: list[Mapping[str, Any]]) -> None:
    if isinstance(node, Mapping):
        for key, value in node.items():
            if key == PARAM_PREFIX and isinstance(value, Mapping):
                found.append(value)
            else:
                _find_blocks(value, found)


def load_yaml(path: str | os.PathLike[str], node_name: str | None = None) -> PrandtlIshlinskii:
    """
    Read a model from a YAML file.

    Accepts a ROS 2 parameter file (``{node: {ros__parameters: {hysteresis:
    {...}}}}``), any nesting containing a ``hysteresis`` block, or flat
    ``hysteresis.*`` keys under ``ros__parameters`` / at top level.

    Parameters
    ----------
    path : str or os.PathLike
        File to read.
    node_name : str, optional
        Take the block of this node only; by default the single
        ``hysteresis`` block in the file (an error if there are several
        different ones).

    Raises
    ------
    ValueError
        If no (or an ambiguous) ``hysteresis`` block is found, or values are
        invalid.

    """
    import yaml

    with open(path, 'r', encoding='utf-8') as stream:
        doc = yaml.safe_load(stream)
    if node_name is not None:
        if not isinstance(doc, Mapping) or node_name not in doc:
            raise ValueError(f'node {node_name!r} not found in {os.fspath(path)!r}')
        doc = doc[node_name]
    found: list[Mapping[str, Any]] = []
    _find_blocks(doc, found)
    flat: list[Mapping[str, Any]] = []

    def find_flat(node: Any) -> None:
        if isinstance(node, Mapping):
            if f'{PARAM_PREFIX}.thresholds' in node:
                flat.append(node)
            for value in node.values():
                find_flat(value)

    find_flat(doc)
    models = [from_params({f'{PARAM_PREFIX}.{k}': v for k, v in b.items()}) for b in found]
    models += [from_params(b) for b in flat]
    if not models:
        raise ValueError(f'no {PARAM_PREFIX!r} parameter block found in {os.fspath(path)!r}')
    if any(m != models[0] for m in models[1:]):
        raise ValueError(
            f'several different {PARAM_PREFIX!r} blocks in {os.fspath(path)!r}; '
            'pass node_name')
    return models[0]


# ---------------------------------------------------------------------------
# Representative model
# ---------------------------------------------------------------------------

def representative_model() -> PrandtlIshlinskii:
    """
    Return a representative P-615 NanoCube-class hysteresis model.

    These are representative, not identified, values chosen to reproduce
    the data-sheet class of behaviour of a P-615 NanoCube-type stage:

    * stroke about 420 um over -20 V .. 120 V on the major loop,
    * major-loop hysteresis width about 12.5 % of the stroke,
    * mildly asymmetric loop: envelope rate 0.005 1/V, center 45 V,
    * 14 operators, thresholds ``r_i = 5 i V`` (gamma-space), weights
      ``p_i`` proportional to a smoothly decaying density
      ``exp(-r_i / 25 V)``, plus a larger linear weight ``p_0``,
    * offset such that ``H(-20 V) = 0`` on the initial loading curve from a
      demagnetised state at -20 V.

    Identify the real stage with :func:`identify` before relying on the
    numbers.
    """
    n = 14
    step = 5.0
    r = np.arange(n) * step
    p = np.zeros(n)
    p[0] = 2.05e-6
    p[1:] = 0.385e-6 * np.exp(-r[1:] / 25.0)
    env = TanhEnvelope(0.005, 45.0)
    q = -float(np.sum(p)) * float(env(-20.0))
    return PrandtlIshlinskii(tuple(float(x) for x in r), tuple(float(x) for x in p), q, env)
