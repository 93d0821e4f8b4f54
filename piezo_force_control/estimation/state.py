"""
State estimation: position and velocity from the measured position, force and known effort.

A real stage measures position (noise, quantisation) and force, not velocity; the observer and
the laws need x and x'. :class:`StateEstimator` is the one step object both nodes (and the
offline runner) run on the same inputs, so that they agree bit for bit. Its kinds
(parameter ``estimator.kind``):

- ``kalman``: steady-state Kalman filter on the ZOH-discretised m-c-k model with the lumped
  disturbance as a random-walk state, the measured force F_e and the applied effort T as known
  inputs (valid in free space and in contact: the environment acts through the measured F_e);
- ``difference``: model-free backward difference of the position and a first-order low-pass;
- ``measured``: the sensor's own velocity and position, unchanged (the paper's ideal sensors).

Conventions of :meth:`StateEstimator.step` at sample k: ``position`` (and ``velocity``) are the
sensors of sample k; ``force`` is the measured force of the previous sample F_{k-1}, taken as
held over ``[t_{k-1}, t_k]``; ``effort`` is the effort computed at the previous sample T_{k-1}
(``command`` vector.y), of which the estimator takes T_{k-1-D} as the one applied over
that period (D = ``transport_delay``, :class:`~piezo_force_control.zoh.EffortDelay`). The first
step after :meth:`~StateEstimator.reset` ignores force, effort and dt.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

import numpy as np
from piezo_force_control.model import ActuatorModel
from piezo_force_control.params.spec import p as _p, ParamSpec
from piezo_force_control.zoh import EffortDelay, whole_periods, zoh_model, ZohModel
from scipy.linalg import solve_discrete_are


PARAMS: tuple[ParamSpec, ...] = (
    _p('estimator.kind', 'kalman', '', 'Position/velocity estimate fed to the observer and the '
       'laws: kalman (steady-state Kalman filter on the ZOH m-c-k model with a disturbance '
       'state), difference (backward difference + first-order low-pass), measured (the '
       'sensor\'s own velocity; needs sensor.velocity_measured)',
       choices=('kalman', 'difference', 'measured'), read_only=True),
    _p('estimator.position_noise', 0.5e-9, 'm', 'Kalman: position-sensor noise assumed '
       '(standard deviation, incl. quantisation)', low=1e-15, high=1e-3, read_only=True),
    _p('estimator.force_noise', 1e-5, 'N', 'Kalman: force-sensor noise assumed (standard '
       'deviation), enters as input noise', low=0.0, high=10.0, read_only=True),
    _p('estimator.disturbance_rate', 1.0, 'N/s^0.5', 'Kalman: random-walk intensity of the '
       'lumped disturbance state (larger: faster disturbance tracking, noisier velocity)',
       low=1e-6, high=1e6, read_only=True),
    _p('estimator.bandwidth', 2000.0, 'Hz', 'Difference: cut-off of the first-order low-pass '
       'on the backward-difference velocity', low=1.0, high=1e6, read_only=True),
)
"""The ``estimator.*`` rows, shared by the observer and the controller (one estimator, same
inputs)."""

KINDS = ('kalman', 'difference', 'measured')
"""Names of the estimators, as the parameter ``estimator.kind`` spells them."""


def kalman_design(zoh: ZohModel, position_noise: float, force_noise: float,
                  disturbance_rate: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Return ``(A, K)``: transition matrix and steady-state Kalman (update) gain.

    State ``s = [x, x', d]`` (m, m/s, N) of ``m x'' + c x' + k x = u + d`` with the input
    ``u = T - F_e`` held over the period and d a random walk::

        s[k+1] = A s[k] + B u[k] + w[k],   y[k] = x[k] + n[k]
        A = [[a11, a12, b1], [a21, a22, b2], [0, 0, 1]],  B = [b1, b2, 0]
        Q = force_noise^2 B B^T + diag(0, 0, disturbance_rate^2 dt),  R = position_noise^2

    P solves the discrete algebraic Riccati equation of the prediction covariance and
    ``K = P C^T / (C P C^T + R)`` with ``C = [1, 0, 0]`` (solved on a scaled state, see the
    code, and scaled back).

    Parameters
    ----------
    zoh : ZohModel
        ZOH model of the identified m, c, k at the design period.
    position_noise : float
        Standard deviation of the position measurement (m), > 0.
    force_noise : float
        Standard deviation of the measured force (N), >= 0: input noise.
    disturbance_rate : float
        Random-walk intensity of d (N / s^0.5), > 0.

    """
    a = np.array([[zoh.a11, zoh.a12, zoh.b1],
                  [zoh.a21, zoh.a22, zoh.b2],
                  [0.0, 0.0, 1.0]])
    b = np.array([zoh.b1, zoh.b2, 0.0])
    q = force_noise ** 2 * np.outer(b, b)
    q[2, 2] += disturbance_rate ** 2 * zoh.period
    # Solve in scaled units (x / sigma, v dt / sigma, d b1 / sigma): in SI the entries span
    # 30 decades and the Riccati solver loses digits.
    scale = np.array([1.0, zoh.period, abs(zoh.b1)]) / position_noise
    a_s = a * scale[:, None] / scale[None, :]
    q_s = q * np.outer(scale, scale)
    c_s = np.array([[1.0 / scale[0], 0.0, 0.0]])
    r = np.array([[position_noise ** 2]])
    p = solve_discrete_are(a_s.T, c_s.T, q_s, r)
    gain = (p @ c_s.T / (c_s @ p @ c_s.T + r)).ravel() / scale
    return a, gain


class StateEstimator:
    """
    Position and velocity estimate from the measured position (see the module docstring).

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    model : ActuatorModel
        Identified m (kg), c (N s/m), k (N/m) (``kalman`` only).
    period : float
        Design control period (s), > 0.
    position_noise, force_noise, disturbance_rate : float
        Kalman tuning: m, N, N/s^0.5 (see :func:`kalman_design`), validated for every kind.
        No defaults here: the parameter table's ``estimator.*`` rows are their one place
        (:meth:`from_params` takes a parameter set).
    bandwidth : float
        ``difference``: low-pass cut-off f_c (Hz), > 0 (``estimator.bandwidth``).
    transport_delay : int
        D (control periods) between the sample an effort is computed from and the period it
        is applied over.

    Notes
    -----
    ``kalman``, at sample k with ``u = T_{k-1-D} - F_{k-1}``::

        s_pred = A s[k-1] + B u,   s[k] = s_pred + K (y_k - s_pred[0])

    ``difference``: ``v_raw = (y_k - y_{k-1}) / dt``, ``v[k] = a v[k-1] + (1 - a) v_raw`` with
    ``a = exp(-2 pi f_c dt)`` (the exact pole of the first-order low-pass); x_hat = y_k.

    A step with a non-finite input changes nothing and returns the held estimate.

    """

    def __init__(self, kind: str, model: ActuatorModel, period: float, position_noise: float,
                 force_noise: float, disturbance_rate: float, bandwidth: float,
                 transport_delay: int = 0) -> None:
        if kind not in KINDS:
            raise ValueError(f'estimator.kind = {kind!r} must be one of {", ".join(KINDS)}')
        for name, value, low in (('estimator.position_noise', position_noise, 0.0),
                                 ('estimator.disturbance_rate', disturbance_rate, 0.0),
                                 ('estimator.bandwidth', bandwidth, 0.0)):
            if not (math.isfinite(value) and value > low):
                raise ValueError(f'{name} = {value!r} must be finite and > {low:g}')
        if not (math.isfinite(force_noise) and force_noise >= 0.0):
            raise ValueError(f'estimator.force_noise = {force_noise!r} must be finite and >= 0')
        self.kind = kind
        self.model = model
        self.period = float(period)
        self.position_noise = float(position_noise)
        self.force_noise = float(force_noise)
        self.disturbance_rate = float(disturbance_rate)
        self.bandwidth = float(bandwidth)
        self.delay = EffortDelay(transport_delay)
        self._designs: dict[float, tuple[ZohModel, np.ndarray, np.ndarray]] = {}
        self._design_for(self.period)
        self.reset()

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> StateEstimator:
        """Build from a parameter set holding the shared ``estimator.*`` parameters."""
        return cls(values['estimator.kind'], ActuatorModel.from_params(values),
                   1.0 / float(values['control_rate']),
                   float(values['estimator.position_noise']),
                   float(values['estimator.force_noise']),
                   float(values['estimator.disturbance_rate']),
                   float(values['estimator.bandwidth']),
                   int(values.get('transport_delay', 0)))

    def _design_for(self, dt: float) -> tuple[ZohModel, np.ndarray, np.ndarray]:
        dt = whole_periods(dt, self.period)  # jitter ignored: one design per whole period
        design = self._designs.get(dt)
        if design is None:
            zoh = zoh_model(self.model, dt)
            if self._designs:
                # A gap of several periods (a missed or stalled sample): the exact ZOH model
                # of the gap with the design period's steady-state gain. A Riccati solve per
                # new gap took ~50 ms, a stall that made the next gap longer still (real
                # time started with a cascade of them, 0.1-0.6 s without a sample answered).
                a = np.array([[zoh.a11, zoh.a12, zoh.b1], [zoh.a21, zoh.a22, zoh.b2],
                              [0.0, 0.0, 1.0]])
                gain = self._designs[self.period][2]
            else:
                a, gain = kalman_design(zoh, self.position_noise, self.force_noise,
                                        self.disturbance_rate)
            design = self._designs[dt] = (zoh, a, gain)
        return design

    @property
    def gain(self) -> np.ndarray:
        """Steady-state Kalman gain K at the design period (1, 1/s, N/m)."""
        return self._designs[self.period][2].copy()

    def reset(self) -> None:
        """Forget all state; the next step starts from its position at rest."""
        self.delay.reset()
        self._state: list[float] | None = None  # [x, v, d] (kalman) or [x, v] (others)
        self.position = math.nan
        self.velocity = math.nan
        self.disturbance = 0.0

    def step(self, position: float, force: float, effort: float, dt: float,
             velocity: float = math.nan, applied: float = math.nan) -> tuple[float, float]:
        """
        Advance to sample k and return ``(x_hat, v_hat)`` (m, m/s).

        Parameters
        ----------
        position : float
            Measured position y_k (m).
        force : float
            Measured contact force F_{k-1} (N) of the previous sample, held over the period.
        effort : float
            Effort T_{k-1} (N) computed at the previous sample.
        dt : float
            Time since the previous sample (s), > 0.
        velocity : float
            Measured velocity (m/s), used by ``measured`` only (NaN: not measured).
        applied : float
            Effort (N) the stage reports it applies over the period starting at sample k
            (:meth:`piezo_force_control.zoh.EffortDelay.applies_next`; NaN: no report).

        """
        if self.kind == 'measured':
            if math.isfinite(position) and math.isfinite(velocity):
                self.position, self.velocity = float(position), float(velocity)
                self._state = [self.position, self.velocity]
            return self.position, self.velocity
        state = self._state
        first = state is None
        if not math.isfinite(position) or (not first and not (
                math.isfinite(force) and math.isfinite(effort)
                and math.isfinite(dt) and dt > 0.0)):
            return self.position, self.velocity  # hold (also NaN before the first sample)
        if state is None:
            self._state = [float(position), 0.0, 0.0]
        elif self.kind == 'kalman':
            zoh, _, gain = self._design_for(dt)
            x, v, d = state
            u = self.delay.push(effort) - force + d
            self.delay.applies_next(applied)  # the stage's report of the next period
            x_pred, v_pred = zoh.predict(x, v, u)
            innovation = position - x_pred
            self._state = [x_pred + gain[0] * innovation, v_pred + gain[1] * innovation,
                           d + gain[2] * innovation]
        else:
            x, v, _ = state
            a = math.exp(-2.0 * math.pi * self.bandwidth * dt)
            raw = (position - x) / dt
            self._state = [float(position), a * v + (1.0 - a) * raw, 0.0]
        self.position, self.velocity, self.disturbance = self._state
        return self.position, self.velocity
