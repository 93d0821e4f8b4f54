"""State estimation from the measured position (piezo_force_control/estimation/state.py)."""

import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.estimation.state import kalman_design, StateEstimator
from piezo_force_control.model import ActuatorModel
from piezo_force_control.zoh import EffortDelay, zoh_model
import pytest
from scipy.signal import cont2discrete

MODEL = ActuatorModel(0.02, 2.0 * 0.05 * math.sqrt(0.02 * 1e5), 1e5)
PERIOD = 1e-4
TUNING = dict(position_noise=0.5e-9, force_noise=1e-5, disturbance_rate=30.0, bandwidth=2000.0)
"""The estimators' tuning in these tests: the sensors of _trajectory, q_d = 30 N/s^0.5."""


def _oracle_zoh(model, dt):
    """ZOH matrices of m x'' + c x' + k x = u from scipy.signal (independent of zoh.py)."""
    a = np.array([[0.0, 1.0], [-model.stiffness / model.mass, -model.damping / model.mass]])
    b = np.array([[0.0], [1.0 / model.mass]])
    ad, bd, *_ = cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), dt, method='zoh')
    return ad, bd.ravel()


def _trajectory(steps, dt=PERIOD, disturbance=0.0, seed=1, noise=0.5e-9):
    """Exact ZOH trajectory under a known effort (N) and measured positions."""
    ad, bd = _oracle_zoh(MODEL, dt)
    rng = np.random.default_rng(seed)
    effort = 2.0 + 1.5 * np.sin(2 * np.pi * 150.0 * dt * np.arange(steps))
    state = np.zeros(2)
    states = np.empty((steps, 2))
    for k in range(steps):
        states[k] = state
        state = ad @ state + bd * (effort[k] + disturbance)
    measured = states[:, 0] + noise * rng.standard_normal(steps)
    return states, measured, effort


@pytest.mark.parametrize('dt', [1e-4, 1e-3])
def test_zoh_model_matches_scipy(dt):
    ad, bd = _oracle_zoh(MODEL, dt)
    zoh = zoh_model(MODEL, dt)
    assert [zoh.a11, zoh.a12, zoh.a21, zoh.a22] == pytest.approx(ad.ravel(), rel=1e-10)
    assert [zoh.b1, zoh.b2] == pytest.approx(bd, rel=1e-10)


def test_kalman_gain_is_the_fixed_point_of_the_riccati_recursion():
    zoh = zoh_model(MODEL, PERIOD)
    a, gain = kalman_design(zoh, 0.5e-9, 1e-5, 1.0)
    # Independent oracle: iterate the covariance recursion of the time-varying filter.
    b = np.array([zoh.b1, zoh.b2, 0.0])
    q = 1e-10 * np.outer(b, b) + np.diag([0.0, 0.0, 1.0 * PERIOD])
    c = np.array([1.0, 0.0, 0.0])
    p = np.eye(3) * 1e-6
    for _ in range(20000):
        k = p @ c / (c @ p @ c + 0.25e-18)
        p = a @ ((np.eye(3) - np.outer(k, c)) @ p) @ a.T + q
    assert gain == pytest.approx(k, rel=1e-6)


def test_kalman_velocity_converges_on_a_known_trajectory_and_beats_the_difference():
    states, measured, effort = _trajectory(10000, disturbance=0.3)
    kalman = StateEstimator('kalman', MODEL, PERIOD, **TUNING)
    difference = StateEstimator('difference', MODEL, PERIOD, **dict(TUNING, bandwidth=5000.0))
    ve, vd, xe, de = [], [], [], []
    for k in range(len(measured)):
        u = effort[k - 1] if k else 0.0
        x, v = kalman.step(measured[k], 0.0, u, PERIOD)
        ve.append(v)
        xe.append(x)
        de.append(kalman.disturbance)
        vd.append(difference.step(measured[k], 0.0, u, PERIOD)[1])
    tail = slice(1000, None)
    true_v = states[tail, 1]
    err_kalman = np.sqrt(np.mean((np.array(ve)[tail] - true_v) ** 2))
    err_diff = np.sqrt(np.mean((np.array(vd)[tail] - true_v) ** 2))
    # The velocity amplitude is ~1e-4 m/s; noise alone differentiated is 0.5 nm * sqrt(2) / dt.
    assert err_kalman < 0.01 * np.std(true_v)
    assert err_kalman < err_diff / 5.0
    # The unknown constant input is absorbed by the disturbance state (on average: with
    # q = 30 N/s^0.5 the noise makes it wander).
    assert np.mean(de[5000:]) == pytest.approx(0.3, rel=0.05)
    # The filtered position is closer to the truth than the measurement.
    assert np.std(np.array(xe)[tail] - states[tail, 0]) < np.std(measured[tail] - states[tail, 0])


def test_difference_estimator_follows_the_first_order_step_response():
    speed, bandwidth = 1e-3, 1000.0
    est = StateEstimator('difference', MODEL, PERIOD, **dict(TUNING, bandwidth=bandwidth))
    a = math.exp(-2 * math.pi * bandwidth * PERIOD)
    est.step(0.0, 0.0, 0.0, PERIOD)
    for n in range(1, 50):
        _, v = est.step(speed * PERIOD * n, 0.0, 0.0, PERIOD)
        assert v == pytest.approx(speed * (1.0 - a ** n), rel=1e-9)


def test_measured_kind_passes_the_sensors_through_unchanged():
    est = StateEstimator('measured', MODEL, PERIOD, **TUNING)
    assert est.step(1.25e-5, 0.1, 3.0, PERIOD, velocity=-2.5e-3) == (1.25e-5, -2.5e-3)


@pytest.mark.parametrize('kind, bad', [
    ('kalman', 'position'), ('kalman', 'force'), ('kalman', 'effort'),
    ('difference', 'position'), ('difference', 'force'), ('difference', 'effort'),
    ('measured', 'position'), ('measured', 'velocity')])
def test_a_non_finite_input_holds_the_estimate(kind, bad):
    states, measured, effort = _trajectory(40)
    held, twin = (StateEstimator(kind, MODEL, PERIOD, **TUNING),
                  StateEstimator(kind, MODEL, PERIOD, **TUNING))
    for k in range(30):
        args = (measured[k], 0.0, effort[k - 1] if k else 0.0, PERIOD, states[k, 1])
        expected = twin.step(*args)
        assert held.step(*args) == expected
    before = (held.position, held.velocity)
    broken = dict(position=measured[30], force=0.0, effort=effort[29], dt=PERIOD,
                  velocity=states[30, 1])
    broken[bad] = math.nan
    assert held.step(**broken) == before
    # The held estimator continues exactly like a twin that never saw the bad sample.
    args = (measured[31], 0.0, effort[30], PERIOD, states[31, 1])
    assert held.step(*args) == twin.step(*args)
    assert all(math.isfinite(v) for v in (held.position, held.velocity))


def test_transport_delay_uses_the_effort_applied_over_the_last_period():
    states, measured, effort = _trajectory(60)
    delayed = StateEstimator('kalman', MODEL, PERIOD, **TUNING, transport_delay=1)
    direct = StateEstimator('kalman', MODEL, PERIOD, **TUNING)
    line = EffortDelay(1)
    for k in range(60):
        computed = effort[k - 1] if k else 0.0
        applied = line.push(computed) if k else 0.0
        assert delayed.step(measured[k], 0.0, computed, PERIOD) == direct.step(
            measured[k], 0.0, applied, PERIOD)


def test_effort_delay_returns_the_effort_computed_d_periods_earlier():
    line = EffortDelay(2)
    assert [line.push(v) for v in (1.0, 2.0, 3.0, 4.0)] == [1.0, 1.0, 1.0, 2.0]
    assert line.pending() == [3.0, 4.0]
    assert EffortDelay(0).push(5.0) == 5.0
    with pytest.raises(ValueError, match='transport_delay'):
        EffortDelay(-1)


@pytest.mark.parametrize('name, value, limit', [
    ('estimator.kind', 'luenberger', 'must be one of kalman, difference, measured'),
    ('estimator.position_noise', 0.0, '>= 1e-15 m'),
    ('estimator.disturbance_rate', -1.0, '>= 1e-06'),
    ('estimator.bandwidth', 0.5, '>= 1.0 Hz'),
    ('estimator.force_noise', math.nan, 'finite'),
    ('transport_delay', 11, '<= 10'),
    ('transport_delay', 1.0, 'integer'),
])
def test_bad_estimator_parameters_are_rejected_with_name_value_and_limit(name, value, limit):
    values = dict(params.defaults(params.NODE_CONTROLLER), **{name: value})
    with pytest.raises(params.ParameterError) as error:
        params.validate(params.NODE_CONTROLLER, values)
    assert error.value.name == name
    assert limit in str(error.value) and repr(value) in str(error.value)
