"""Physics of the disturbance observer (paper eq. 33) on the simulated stage."""

import math

import numpy as np
from piezo_force_control.hysteresis import representative_model
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.observer import DisturbanceObserver, observer_stability_limit
from piezo_sim.plant import Environment, HarmonicDisturbance, PiezoPlant, PlantConfig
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


def test_gain_change_keeps_the_estimate_continuous():
    observer = DisturbanceObserver(MODEL, 1000.0)
    sample = Measurement(1e-6, 2e-3, 0.0)
    observer.step(sample, 0.0, PERIOD)
    before = observer.step(Measurement(1.1e-6, 2.5e-3, 0.0), 0.1, PERIOD)
    observer.gain = 3000.0
    # d_hat = z1 + L m x' at the last sample must not jump with L.
    assert observer._z1 + observer.gain * MODEL.mass * 2.5e-3 == pytest.approx(before)
    values = {'model.mass': 0.03, 'model.damping': MODEL.damping,
              'model.stiffness': MODEL.stiffness, 'observer_gain': 2000.0}
    observer.apply_params(values)  # a new mass and gain together: still no jump
    assert observer._z1 + 2000.0 * 0.03 * 2.5e-3 == pytest.approx(before)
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
    """A voltage ramp with the exact model: T = k H(v) explains all motion, so d_hat ~ 0."""
    from piezo_force_control.hysteresis import HysteresisCompensator
    plant = _free_plant(HarmonicDisturbance())
    believed = HysteresisCompensator(representative_model(), -20.0, 120.0)
    observer = DisturbanceObserver(MODEL, 2000.0)
    effort, worst = 0.0, 0.0
    for k in range(3000):
        sample = plant.sample()
        estimate = observer.step(Measurement(sample.position, sample.velocity, sample.force),
                                 effort, PERIOD)
        worst = max(worst, abs(estimate))
        voltage = -20.0 + 60.0 * min(1.0, k / 1000)
        effort = MODEL.stiffness * believed.advance(voltage)
        plant.step(voltage)
    assert effort > 10.0  # the stage really was driven (about 12 N of effort)
    assert worst < 0.01 * effort, worst
