r"""
Forward generalized Prandtl-Ishlinskii model ``v -> y`` (paper eq. 30's ``H``) and its state.

.. math::

    y(t) = q + \sum_{i=0}^{n} p_i\, F_{r_i}[\gamma(v)](t)

:meth:`PrandtlIshlinskii.step` is the one implementation of a forward step; the batch
:meth:`PrandtlIshlinskii.evaluate` and :class:`HysteresisState` (the model with its play
state, e.g. a simulated stage's true hysteresis) both run it.
"""

from __future__ import annotations

import copy

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike
from piezo_force_control.hysteresis import loops
from piezo_force_control.hysteresis.envelope import TanhEnvelope
from piezo_force_control.hysteresis.validation import (finite_float, history,
                                                       operator_parameters, state_vector)

if TYPE_CHECKING:  # pragma: no cover
    from piezo_force_control.hysteresis.inverse import InversePrandtlIshlinskii


@dataclass(frozen=True)
class PrandtlIshlinskii:
    r"""
    Generalized Prandtl-Ishlinskii model from voltage (V) to displacement (m).

    .. math::

        y(t) = q + \sum_{i=0}^{n} p_i\, F_{r_i}[\gamma(v)](t)

    with play operators ``F_r`` (see :func:`~.operators.play`), thresholds
    ``0 = r_0 < r_1 < ... < r_n`` (V, in gamma-space), weights ``p_0 > 0``, ``p_i >= 0``
    (m/V), offset ``q`` (m) and envelope ``gamma`` (:class:`TanhEnvelope`).  The state of
    the model is the vector of play outputs ``z_i`` (V, gamma-space); ``z_0 = gamma(v)``.

    Parameters
    ----------
    thresholds : sequence of float
        ``r_i`` in V, strictly increasing with ``r_0 = 0``.
    weights : sequence of float
        ``p_i`` in m/V, ``p_0 > 0`` and ``p_i >= 0``.
    offset : float, optional
        ``q`` in m (default 0).
    envelope : TanhEnvelope, optional
        Input function (default: identity, the classical PI model).  Its rate must satisfy
        ``|a| r_n < 1`` so that every operator can be traversed inside the envelope's range
        ``2/|a|``.

    Raises
    ------
    ValueError
        If a field is non-finite, the lengths differ, the thresholds are not strictly
        increasing from 0, ``p_0 <= 0``, a weight is negative or ``|a| r_n >= 1``.  The
        message names the field and the value.

    """

    thresholds: tuple[float, ...]
    weights: tuple[float, ...]
    offset: float = 0.0
    envelope: TanhEnvelope = field(default_factory=TanhEnvelope)
    if TYPE_CHECKING:  # derived by __post_init__; no fields at run time (no repr, eq, hash)
        _steps: tuple[tuple[float, float], ...] = field(init=False)
        _reverse: tuple[tuple[int, float, float], ...] = field(init=False)
        _weight_sum: float = field(init=False)
        _rhat: tuple[float, ...] = field(init=False)
        _phat: tuple[float, ...] = field(init=False)

    def __post_init__(self) -> None:
        """Validate the parameters and cache derived values."""
        r, p, q = operator_parameters(self.thresholds, self.weights, self.offset, True)
        env = self.envelope
        if not isinstance(env, TanhEnvelope):
            raise ValueError(f'envelope must be a TanhEnvelope, got {env!r}')
        if abs(env.rate) * r[-1] >= 1.0:
            raise ValueError(
                f'envelope_rate = {env.rate!r} 1/V is too large: |rate| * thresholds[-1] = '
                f'{abs(env.rate) * r[-1]!r} must be < 1')
        object.__setattr__(self, 'thresholds', r)
        object.__setattr__(self, 'weights', p)
        object.__setattr__(self, 'offset', q)
        p_arr = np.array(p)
        cum = np.cumsum(p_arr)
        # Kuhnen's inverse: rhat_i = sum_{j<=i} p_j (r_i - r_j),
        # phat_0 = 1 / p_0, phat_i = -p_i / ((p_0 + ... + p_i) (p_0 + ... + p_{i-1})).
        rhat = tuple(float(np.dot(p_arr[:i + 1], r[i] - np.array(r[:i + 1])))
                     for i in range(len(r)))
        phat = np.empty_like(p_arr)
        phat[0] = 1.0 / p_arr[0]
        phat[1:] = -p_arr[1:] / (cum[1:] * cum[:-1])
        object.__setattr__(self, '_steps', tuple(zip(r, p)))
        object.__setattr__(self, '_reverse', tuple(
            (i, p[i], float(cum[i])) for i in reversed(range(len(r)))))
        object.__setattr__(self, '_weight_sum', float(np.sum(p_arr)))
        object.__setattr__(self, '_rhat', rhat)
        object.__setattr__(self, '_phat', tuple(float(x) for x in phat))

    # -- parameters -----------------------------------------------------------------------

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
        return np.array(self._rhat)

    @property
    def inverse_weights(self) -> np.ndarray:
        r"""
        Weights of Kuhnen's inverse PI operator (V/m).

        .. math::

            \hat p_0 = \frac{1}{p_0}, \qquad
            \hat p_i = -\frac{p_i}{(p_0 + \dots + p_i)(p_0 + \dots + p_{i-1})}
        """
        return np.array(self._phat)

    def inverse(self) -> InversePrandtlIshlinskii:
        """Return the analytic inverse model ``H^-1 = gamma^-1 o Pi^-1``."""
        from piezo_force_control.hysteresis.inverse import InversePrandtlIshlinskii
        return InversePrandtlIshlinskii(self._rhat, self._phat, self.offset, self.envelope)

    # -- state ----------------------------------------------------------------------------

    def initial_state(self, v0: float = 0.0) -> np.ndarray:
        """
        Return the demagnetised play states at the input voltage ``v0`` (V).

        All plays equal ``gamma(v0)`` (V); the model output is then
        ``q + gamma(v0) * sum_i p_i`` (:meth:`demagnetised_output`).
        """
        return np.full(self.n_operators, self.envelope.value(finite_float('v0', v0)))

    def demagnetised_output(self, u: float) -> float:
        """Return ``y = q + u sum_i p_i`` (m): the output when every play equals ``u`` (V)."""
        return self.offset + u * self._weight_sum

    def output(self, state: ArrayLike) -> float:
        """Return the displacement ``y = q + sum_i p_i z_i`` (m) of a play state."""
        z = state_vector('state', state, self.n_operators)
        return self.offset + float(np.dot(self.weights, z))

    def inverse_state(self, state: ArrayLike) -> np.ndarray:
        r"""
        Map forward play states to the states of the inverse model.

        For a state reachable from a demagnetised start the play outputs are 1-Lipschitz in
        the threshold, ``|z_i - z_j| <= |r_i - r_j|``, and the inverse operator (driven by
        ``w = y - q``) has the states

        .. math::

            \hat z_i = (p_0 + \dots + p_i)\, z_i + \sum_{j > i} p_j z_j

        with ``|w - \hat z_i| <= \hat r_i`` and ``\sum_i \hat p_i \hat z_i = z_0 =
        \gamma(v)``, so that the inverse continues exactly from the forward model's current
        point.  The offset is handled by the input ``w = y - q`` of the inverse model, so
        ``\hat z`` carries no offset; ``\hat z_0 = w``.

        Parameters
        ----------
        state : array_like, shape (n_operators,)
            Forward play states ``z_i`` in V (gamma-space).

        Returns
        -------
        numpy.ndarray, shape (n_operators,)
            Inverse play states ``zhat_i`` in m (offset-free).

        """
        z = state_vector('state', state, self.n_operators)
        return np.array(self.inverse_state_values(z.tolist()))

    def inverse_state_values(self, z: list[float]) -> list[float]:
        """:meth:`inverse_state` on a list of floats, unchecked (the control loop's path)."""
        zhat = [0.0] * len(z)
        tail = 0.0
        for i, p, cum in self._reverse:
            zi = z[i]
            zhat[i] = cum * zi + tail
            tail += p * zi
        return zhat

    # -- evaluation -----------------------------------------------------------------------

    def step(self, v: float, z: list[float]) -> float:
        """
        Advance the play states ``z`` (V, a list, updated in place) by one voltage ``v`` (V).

        Returns ``y = q + sum_i p_i F_{r_i}[gamma(v)]`` in m.  No input checks (the control
        loop's path; :meth:`evaluate` and :class:`HysteresisState` check).
        """
        u = self.envelope.value(v)
        acc = self.offset
        i = 0
        for r, p in self._steps:
            zi = z[i]
            lo = u - r
            if zi < lo:
                zi = lo
            else:
                hi = u + r
                if zi > hi:
                    zi = hi
            z[i] = zi  # eq. 30's play operator: z = max(u - r, min(u + r, z))
            acc += p * zi
            i += 1
        return acc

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
        v = history('v_history', v_history)
        if state is None:
            z0 = self.initial_state(float(v[0])) if v.size else self.initial_state()
        else:
            z0 = state_vector('state', state, self.n_operators)
        z = z0.tolist()
        y = np.array([self.step(vk, z) for vk in v.tolist()], dtype=float)
        return y, np.array(z)

    def __call__(self, v_history: ArrayLike, state: ArrayLike | None = None) -> np.ndarray:
        """Return only the displacement (m) of :meth:`evaluate`."""
        return self.evaluate(v_history, state)[0]

    # -- major-loop facts (see loops.py) --------------------------------------------------

    def major_loop(self, v_min: float, v_max: float,
                   n_points: int = 201) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(v [V], y_ascending [m], y_descending [m])``: :func:`.loops.major_loop`."""
        return loops.major_loop(self, v_min, v_max, n_points)

    def stroke(self, v_min: float, v_max: float) -> float:
        """Return the major loop's displacement range (m): :func:`.loops.stroke`."""
        return loops.stroke(self, v_min, v_max)

    def max_loop_width(self, v_min: float, v_max: float) -> float:
        """Return the major loop's maximum width (m): :func:`.loops.max_loop_width`."""
        return loops.max_loop_width(self, v_min, v_max)

    def slope_bounds(self, v_min: float, v_max: float) -> tuple[float, float]:
        """Return bounds ``(k_min, k_max)`` (m/V) of ``dy/dv``: :func:`.loops.slope_bounds`."""
        return loops.slope_bounds(self, v_min, v_max)


class HysteresisState:
    """
    A forward model with its play state: the hysteresis of one stage as it evolves.

    Parameters
    ----------
    model : PrandtlIshlinskii
        The hysteresis ``H`` (V -> m).
    v0 : float
        Voltage (V) of the demagnetised start.

    Attributes
    ----------
    displacement : float
        ``H(v)`` (m) after the last :meth:`step` or :meth:`reset`.

    """

    def __init__(self, model: PrandtlIshlinskii, v0: float) -> None:
        """Create the state demagnetised at ``v0``."""
        if not isinstance(model, PrandtlIshlinskii):
            raise ValueError(f'model must be a PrandtlIshlinskii, got {type(model).__name__}')
        self.model = model
        self._z: list[float] = []
        self.displacement = 0.0
        self.reset(v0)

    @property
    def state(self) -> np.ndarray:
        """Copy of the play states (V, gamma-space)."""
        return np.array(self._z)

    def reset(self, v0: float) -> float:
        """Demagnetise at ``v0`` (V); return ``H = q + gamma(v0) sum_i p_i`` (m)."""
        u = self.model.envelope.value(finite_float('v0', v0))
        self._z = [u] * self.model.n_operators
        self.displacement = self.model.demagnetised_output(u)
        return self.displacement

    def set_state(self, state: ArrayLike) -> float:
        """Overwrite the play states (V, gamma-space); return their output (m)."""
        z = state_vector('state', state, self.model.n_operators)
        self._z = z.tolist()
        self.displacement = self.model.output(z)
        return self.displacement

    def step(self, voltage: float) -> float:
        """Advance with ``voltage`` (V, finite); return the displacement ``H(v)`` (m)."""
        v = float(voltage)
        if not v - v == 0.0:
            raise ValueError(f'voltage must be finite, got {v!r}')
        self.displacement = self.model.step(v, self._z)
        return self.displacement

    def peek(self, voltage: float) -> float:
        """Return what :meth:`step` would return (m), without changing the state."""
        return self.model.step(float(voltage), list(self._z))

    def copy(self) -> HysteresisState:
        """Return an independent state equal to this one (the model is shared: immutable)."""
        twin = copy.copy(self)
        twin._z = list(self._z)
        return twin

    def inverse_state(self) -> list[float]:
        """Return the inverse model's play states (m) at this state (unchecked list)."""
        return self.model.inverse_state_values(self._z)
