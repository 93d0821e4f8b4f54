r"""
Kuhnen's analytic inverse of a generalized Prandtl-Ishlinskii model (paper eq. 31's ``H^-1``).

.. math::

    v(t) = \gamma^{-1}\Big(\sum_{i=0}^{n} \hat p_i\, F_{\hat r_i}[y - q](t)\Big)

:meth:`InversePrandtlIshlinskii.step` is the one implementation of the inverse: the batch
:meth:`InversePrandtlIshlinskii.evaluate` loops over it, and the compensator runs it once
per control period.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike
from piezo_force_control.hysteresis.envelope import TanhEnvelope
from piezo_force_control.hysteresis.validation import (finite_float, history,
                                                       operator_parameters, state_vector)


@dataclass(frozen=True)
class InversePrandtlIshlinskii:
    r"""
    Analytic inverse of a generalized PI model, displacement (m) to voltage (V).

    Normally obtained from :meth:`PrandtlIshlinskii.inverse`.  The weights ``phat_i`` (V/m)
    for ``i >= 1`` are negative; the thresholds ``rhat_i`` (m) are strictly increasing from
    0.  The state ``zhat`` (m) is the vector of play outputs driven by ``w = y - q``.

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
    if TYPE_CHECKING:  # derived by __post_init__; no field at run time (no repr, eq, hash)
        _reverse: tuple[tuple[int, float, float], ...] = field(init=False)

    def __post_init__(self) -> None:
        """Validate the parameters and cache the operator table."""
        r, p, q = operator_parameters(self.thresholds, self.weights, self.offset, False)
        if not isinstance(self.envelope, TanhEnvelope):
            raise ValueError(f'envelope must be a TanhEnvelope, got {self.envelope!r}')
        object.__setattr__(self, 'thresholds', r)
        object.__setattr__(self, 'weights', p)
        object.__setattr__(self, 'offset', q)
        # Summed from the widest operator down: the order the compensator has always used,
        # which keeps the closed-loop results bit-identical.
        object.__setattr__(self, '_reverse', tuple(
            (i, r[i], p[i]) for i in reversed(range(len(r)))))

    @property
    def n_operators(self) -> int:
        """Return the number of play operators."""
        return len(self.thresholds)

    def initial_state(self, y0: float) -> np.ndarray:
        """
        Return the demagnetised inverse states at displacement ``y0`` (m).

        All plays equal ``y0 - q``; this matches the forward state
        :meth:`PrandtlIshlinskii.initial_state` at the voltage producing ``y0``.
        """
        return np.full(self.n_operators, finite_float('y0', y0) - self.offset)

    def step(self, y: float, zhat: list[float]) -> float:
        """
        Advance the inverse play states ``zhat`` (m, a list, updated in place) by ``y`` (m).

        Returns the unclamped voltage ``v = gamma^-1(sum_i phat_i F_{rhat_i}[y - q])`` (V);
        a request outside the envelope's range gives the clipped, very large voltage of
        :meth:`TanhEnvelope.inverse`.  No input checks (the control loop's path).
        """
        w = y - self.offset
        u = 0.0
        for i, rh, ph in self._reverse:
            zh = zhat[i]
            lo = w - rh
            if zh < lo:
                zh = lo
            else:
                hi = w + rh
                if zh > hi:
                    zh = hi
            zhat[i] = zh
            u += ph * zh
        return self.envelope.inverse_value(u)  # eq. 31: v = gamma^-1(Pi^-1[y - q])

    def evaluate(self, y_history: ArrayLike,
                 state: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
        """
        Compute the voltage history that produces a displacement history.

        Parameters
        ----------
        y_history : array_like, shape (N,)
            Desired displacements in m.
        state : array_like, optional
            Inverse play states (m, offset-free) before the first sample, e.g. from
            :meth:`PrandtlIshlinskii.inverse_state`; default :meth:`initial_state` at
            ``y_history[0]``.

        Returns
        -------
        v : numpy.ndarray, shape (N,)
            Voltages in V (see :meth:`step` for requests outside the envelope's range).
        state : numpy.ndarray, shape (n_operators,)
            Inverse play states after the last sample.

        """
        y = history('y_history', y_history)
        if state is None:
            z0 = self.initial_state(float(y[0])) if y.size else np.zeros(self.n_operators)
        else:
            z0 = state_vector('state', state, self.n_operators)
        zhat = z0.tolist()
        v = np.array([self.step(yk, zhat) for yk in y.tolist()], dtype=float)
        return v, np.array(zhat)

    def __call__(self, y_history: ArrayLike, state: ArrayLike | None = None) -> np.ndarray:
        """Return only the voltage (V) of :meth:`evaluate`."""
        return self.evaluate(y_history, state)[0]
