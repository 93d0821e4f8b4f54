"""Physics of the disturbance observer (paper eq. 33) on the simulated stage."""

import math

import numpy as np
from piezo_force_control.estimation.observer import DisturbanceObserver
from piezo_force_control.hysteresis import HysteresisCompensator, representative_model
from piezo_force_control.laws.stability import observer_stability_limit
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_sim.plant.config import Environment, HarmonicDisturbance, PlantConfig
from piezo_sim.plant.simulator import PiezoPlant
import pytest

MODEL = ActuatorModel(0.02, 2.0 * 0.05 * math.sqrt(0.02 * 1e5), 1e5)
PERIOD = 1e-4


def _free_plant(disturbance: HarmonicDisturbance) -> PiezoPlant:
    """Stage away from any object, held at -20 V (H = 0, so T = 0)."""
    return PiezoPlant(PlantConfig(MODEL, representative_model(),
                                  Environment(contact_position=1.0),
                                  disturbance=disturbance, period=PERIOD))


def _observe(plant: PiezoPlant, gain: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
    observer = DisturbanceObserver(MODEL, gain)
    estimate, truth = np.empty(steps), np.empty(steps)
    for k in range(steps):
        sample = plant.sample()
        estimate[k] = observer.step(Measurement(sample.position, sample.velocity, sample.force),
                                    0.0, PERIOD)
        truth[k] = sample.disturbance
        plant.step(-20.0)
    return estimate, truth


@pytest.mark.parametrize('d0', [0.3, -0.05])
def test_constant_disturbance_is_recovered_with_time_constant_one_over_l(d0):
    gain = 200.0
    # A sine at zero frequency with phase pi/2 is a constant d0 applied from t = 0.
    plant = _free_plant(HarmonicDisturbance(d0, 0.0, math.pi / 2))
    estimate, truth = _observe(plant, gain, int(6 / gain / PERIOD))
    assert np.allclose(truth, d0, rtol=1e-9)
    at_tau = estimate[int(round(1 / gain / PERIOD))]
    at_5tau = estimate[int(round(5 / gain / PERIOD))]
    assert at_tau / d0 == pytest.approx(1 - math.exp(-1), abs=0.01), at_tau / d0
    assert at_5tau / d0 == pytest.approx(1 - math.exp(-5), abs=0.003), at_5tau / d0
    assert estimate[-1] / d0 == pytest.approx(1.0, abs=0.003)


def test_harmonic_disturbance_is_filtered_as_first_order_low_pass():
    gain, freq = 200.0, 20.0
    plant = _free_plant(HarmonicDisturbance(0.1, freq, 0.0))
    steps = int(1.0 / PERIOD)
    estimate, truth = _observe(plant, gain, steps)
    t = np.arange(steps) * PERIOD
    keep = t > 0.5  # after the observer transient

    def phasor(signal):
        basis = np.column_stack([np.sin(2 * math.pi * freq * t[keep]),
                                 np.cos(2 * math.pi * freq * t[keep])])
        s, c = np.linalg.lstsq(basis, signal[keep], rcond=None)[0]
        return complex(s, c)

    ratio = phasor(estimate) / phasor(truth)
    w = 2 * math.pi * freq
    expected = gain / (1j * w + gain)
    assert abs(ratio) == pytest.approx(abs(expected), rel=0.01), abs(ratio)
    phase_error = math.degrees(np.angle(ratio) - np.angle(expected))
    # The discrete observer adds about one period of delay (0.7 deg at 20 Hz and 10 kHz).
    assert abs(phase_error) < 1.5, phase_error


def _next_estimate(previous: float, model: ActuatorModel, gain: float, last: Measurement,
                   now: Measurement, effort: float) -> float:
    """
    Return ``d_hat[k] = (1 - L dt) d_hat[k-1] + L dt r[k-1]`` (DEVELOPERS.md, discrete time).

    ``r[k-1] = m (x'_k - x'_{k-1}) / dt + c x'_{k-1} + k x_{k-1} - T_{k-1} + F_{k-1}`` is what
    the forward-Euler observer takes for the disturbance; the identity holds for any history
    as long as the estimate ``d_hat[k-1]`` it starts from is the one last returned.
    """
    residual = (model.mass * (now.velocity - last.velocity) / PERIOD
                + model.damping * last.velocity + model.stiffness * last.position
                - effort + last.force)
    return (1.0 - gain * PERIOD) * previous + gain * PERIOD * residual


def test_gain_change_keeps_the_estimate_continuous():
    observer = DisturbanceObserver(MODEL, 1000.0)
    samples = [Measurement(1e-6, 2e-3, 0.0), Measurement(1.1e-6, 2.5e-3, 0.0),
               Measurement(1.3e-6, 2.8e-3, 0.01), Measurement(1.4e-6, 2.2e-3, 0.02)]
    observer.step(samples[0], 0.0, PERIOD)
    before = observer.step(samples[1], 0.1, PERIOD)
    # A new gain takes effect on the next step, starting from the estimate already returned:
    # a jump of d_hat = z1 + L m x' with L would show as (L_old - L_new) m x' (1 - L dt).
    observer.gain = 3000.0
    after = observer.step(samples[2], 0.2, PERIOD)
    assert after == pytest.approx(_next_estimate(before, MODEL, 3000.0, samples[1], samples[2],
                                                 0.2), rel=1e-12, abs=1e-15)
    heavier = ActuatorModel(0.03, MODEL.damping, MODEL.stiffness)
    values = {'model.mass': heavier.mass, 'model.damping': heavier.damping,
              'model.stiffness': heavier.stiffness, 'observer_gain': 2000.0}
    observer.apply_params(values)  # a new mass and gain together: still no jump
    last = observer.step(samples[3], 0.3, PERIOD)
    assert last == pytest.approx(_next_estimate(after, heavier, 2000.0, samples[2], samples[3],
                                                0.3), rel=1e-12, abs=1e-15)
    with pytest.raises(ValueError, match='observer_gain'):
        observer.gain = -1.0
    with pytest.raises(ValueError, match='observer_gain'):
        observer.gain = math.nan


def test_discrete_observer_diverges_beyond_its_stability_limit():
    limit = observer_stability_limit(PERIOD)
    assert limit == pytest.approx(2 / PERIOD)
    plant = _free_plant(HarmonicDisturbance(0.1, 0.0, math.pi / 2))
    stable, _ = _observe(plant, 0.9 * limit, 400)
    plant.reset()
    unstable, _ = _observe(plant, 1.1 * limit, 400)
    assert abs(stable[-1] - 0.1) < 1e-3
    assert abs(unstable[-1]) > 1e3


def test_known_control_effort_is_not_mistaken_for_a_disturbance():
    """
    A voltage ramp with the exact model: T = k H(v) explains all motion but the Euler residue.

    With d = 0 the observer is ``d_hat[k] = (1 - L dt) d_hat[k-1] + L dt r[k-1]``
    (:func:`_next_estimate`). Against the exact (zero-order-hold) stage, forward Euler leaves
    the residue ``r[k-1] = -(1/dt) int (c (x' - x'_{k-1}) + k (x - x_{k-1})) dt`` over the
    period, by the trapezoid rule ``-(c dx' + k dx) / 2`` of the sampled motion, no T in it.
    As ``0 < L dt <= 1`` the filter is a convex combination: ``|d_hat| <= max |r|``, and the
    filtered residue is the estimate itself. Margin 5 %: the trapezoid misses ``dt^2 / 12``
    times the second derivative of the integrand (about 3 % at the ramp's corners here).
    A wrong sign of T would add 2 T (35 N), an effort one period late would add ``k dx``
    (as large as the residue, of the other sign).
    """
    gain = 2000.0
    plant = _free_plant(HarmonicDisturbance())
    believed = HysteresisCompensator(representative_model(), -20.0, 120.0)
    observer = DisturbanceObserver(MODEL, gain)
    effort, rows = 0.0, []
    for k in range(3000):
        sample = plant.sample()
        estimate = observer.step(Measurement(sample.position, sample.velocity, sample.force),
                                 effort, PERIOD)
        rows.append((estimate, sample.position, sample.velocity))
        voltage = -20.0 + 60.0 * min(1.0, k / 1000)
        effort = MODEL.stiffness * believed.advance(voltage)
        plant.step(voltage)
    # The stage really was driven: to k H(40 V) on the initial loading curve from -20 V.
    assert effort == pytest.approx(
        MODEL.stiffness * representative_model()([-20.0, 40.0])[-1], rel=1e-12)
    estimate, position, velocity = np.array(rows).T
    residue = -0.5 * (MODEL.damping * np.diff(velocity) + MODEL.stiffness * np.diff(position))
    filtered = np.zeros_like(estimate)
    for k in range(1, estimate.size):
        filtered[k] = (1.0 - gain * PERIOD) * filtered[k - 1] + gain * PERIOD * residue[k - 1]
    bound = float(np.max(np.abs(residue)))
    assert np.max(np.abs(estimate)) <= 1.05 * bound, (np.max(np.abs(estimate)), bound)
    assert np.max(np.abs(estimate - filtered)) <= 0.05 * bound, np.max(np.abs(estimate - filtered))
