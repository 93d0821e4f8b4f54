"""Physics of the simulated stage (paper eq. 30) and its environment (eq. 21)."""

import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.hysteresis import representative_model
from piezo_force_control.model import ActuatorModel
from piezo_sim.plant.config import (config_from_params, Environment, HarmonicDisturbance,
                                    PlantConfig, steady_control_input)
from piezo_sim.plant.simulator import PiezoPlant
import pytest

MODEL = ActuatorModel(0.02, 2.0 * 0.05 * math.sqrt(0.02 * 1e5), 1e5)
H = representative_model()


def _plant(**kw):
    return PiezoPlant(PlantConfig(MODEL, H, **kw))


def _hold(plant, voltage, steps):
    for _ in range(steps):
        plant.step(voltage)
    return plant.sample()


def test_free_stage_settles_on_the_hysteresis_output():
    plant = _plant(environment=Environment(contact_position=1.0))
    sample = _hold(plant, 40.0, 20000)
    expected = H.evaluate([-20.0, 40.0])[0][-1]
    assert sample.position == pytest.approx(expected, rel=1e-9)
    assert sample.force == 0.0


def test_contact_force_at_rest_is_the_spring_balance():
    env = Environment(2000.0, 1.0, 0.0, 20e-6)
    plant = _plant(environment=env)
    sample = _hold(plant, 10.0, 20000)
    free = H.evaluate([-20.0, 10.0])[0][-1]
    k, ke = MODEL.stiffness, env.stiffness
    x = (k * free + ke * env.contact_position) / (k + ke)  # k x + k_e (x - x_c) = k H
    assert sample.position == pytest.approx(x, rel=1e-9)
    assert sample.contact_force == pytest.approx(ke * (x - env.contact_position), rel=1e-9)


def test_free_oscillation_has_the_damped_natural_frequency():
    plant = _plant(environment=Environment(contact_position=1.0), substeps=1)
    plant.step(30.0)
    velocity = np.array([(plant.step(30.0), plant.velocity)[1] for _ in range(400)])
    crossings = np.flatnonzero(np.diff(np.sign(velocity)) != 0)
    period = 2 * np.mean(np.diff(crossings)) * plant.config.period
    wd = MODEL.natural_frequency * math.sqrt(1 - MODEL.damping_ratio ** 2)
    assert 2 * math.pi / period == pytest.approx(wd, rel=0.01)


def test_the_object_never_pulls_on_the_tip():
    plant = _plant()
    _hold(plant, 20.0, 3000)   # press hard
    forces = [(plant.step(-20.0), plant.sample().contact_force)[1] for _ in range(3000)]
    assert min(forces) >= 0.0
    assert forces[-1] == 0.0   # retracted: out of contact


def test_an_object_with_mass_never_pulls_and_lets_go_while_still_overlapping():
    # A heavy object (m_e = m) on a fast retract: its inertia m_e x'' would pull (a negative
    # force) if contact lasted while the tip overlaps it. Contact must end at F_e = 0 first.
    env = Environment(2000.0, 1.0, 0.02, 20e-6)
    plant = _plant(environment=env)
    _hold(plant, 20.0, 3000)   # press hard
    samples = [(plant.step(-20.0), plant.sample())[1] for _ in range(3000)]
    forces = np.array([s.contact_force for s in samples])
    overlap = np.array([s.position > env.contact_position for s in samples])
    assert forces.min() >= 0.0
    assert np.any(overlap & (forces == 0.0))   # let go before the tip left the object
    assert forces[-1] == 0.0


def test_sensor_noise_is_seeded_and_has_the_given_deviation():
    def forces(seed):
        plant = _plant(force_noise=1e-3, force_bias=2e-3, seed=seed)
        return np.array([(plant.step(-20.0), plant.sample().force)[1] for _ in range(5000)])
    a, b, c = forces(1), forces(1), forces(2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.mean(a) == pytest.approx(2e-3, abs=1e-4)
    assert np.std(a) == pytest.approx(1e-3, rel=0.05)


def test_harmonic_disturbance_is_sized_from_the_steady_control_input():
    values = params.load_params(params.NODE_PLANT, overrides={
        'disturbance.relative_amplitude': 0.05, 'disturbance.frequency': 20.0})
    config = config_from_params(values)
    steady = steady_control_input(config.model, config.environment, 0.05)
    # T = k (x_c + F / k_e) + F = 1e5 * (20 um + 25 um) + 0.05 N
    assert steady == pytest.approx(1e5 * 45e-6 + 0.05)
    assert config.disturbance.amplitude == pytest.approx(0.05 * steady)
    assert HarmonicDisturbance(1.0, 20.0)(1 / 80) == pytest.approx(1.0)


def test_deviation_scales_the_true_parameters():
    config = PlantConfig(MODEL, H, deviation=(0.2, -0.1, 0.3))
    assert config.true_model.mass == pytest.approx(0.024)
    assert config.true_model.damping == pytest.approx(MODEL.damping * 0.9)
    assert config.true_model.stiffness == pytest.approx(1.3e5)


def test_bad_configuration_is_rejected_with_the_name():
    with pytest.raises(ValueError, match='environment.stiffness'):
        Environment(stiffness=-1.0)
    with pytest.raises(ValueError, match='substeps'):
        PlantConfig(MODEL, H, substeps=0)
    with pytest.raises(ValueError, match='voltage_min'):
        PlantConfig(MODEL, H, voltage_min=10.0, voltage_max=0.0)
    with pytest.raises(ValueError, match='not finite'):
        _plant().step(math.nan)
