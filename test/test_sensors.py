"""Sensor model of the simulated stage (piezo_sim/plant/sensors.py) and the sensors files."""

import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.hysteresis import representative_model
from piezo_force_control.model import ActuatorModel
from piezo_force_control.resources import config_path
from piezo_sim.offline.runner import (ideal_sensors, load_system_params, run_scenario, simulate,
                                      System)
from piezo_sim.plant.config import Environment, PlantConfig
from piezo_sim.plant.simulator import PiezoPlant
import pytest

MODEL = ActuatorModel(0.02, 2.0 * 0.05 * math.sqrt(0.02 * 1e5), 1e5)
H = representative_model()


def _plant(**kw):
    return PiezoPlant(PlantConfig(MODEL, H, **kw))


def _samples(plant, voltages):
    out = []
    for v in voltages:
        plant.step(v)
        out.append(plant.sample())
    return out


def _ramp(steps):
    return np.linspace(-20.0, 60.0, steps)


def test_position_noise_has_the_specified_standard_deviation_and_no_bias():
    sigma = 0.5e-9
    samples = _samples(_plant(position_noise=sigma, seed=3), _ramp(20000))
    error = np.array([s.measured_position - s.position for s in samples])
    assert np.std(error) == pytest.approx(sigma, rel=0.03)  # 20000 samples: 1 % std error
    assert abs(np.mean(error)) < 4 * sigma / math.sqrt(len(error))


def test_quantisation_gives_multiples_of_the_step_within_half_a_step():
    step = 0.4e-9
    samples = _samples(_plant(position_resolution=step), _ramp(3000))
    measured = np.array([s.measured_position for s in samples])
    true = np.array([s.position for s in samples])
    assert np.allclose(measured / step, np.round(measured / step), atol=1e-6)
    assert np.max(np.abs(measured - true)) <= step / 2 * (1 + 1e-9)
    assert np.max(np.abs(measured - true)) > step / 4  # really quantised


def test_force_bandwidth_is_a_first_order_low_pass_of_the_true_force():
    cutoff, period = 300.0, 1e-4
    env = Environment(contact_position=5e-6)
    plain = _samples(_plant(environment=env, period=period), [60.0] * 400)
    filtered = _samples(_plant(environment=env, period=period, force_bandwidth=cutoff),
                        [60.0] * 400)
    a = math.exp(-2 * math.pi * cutoff * period)
    expected = 0.0
    for p, f in zip(plain, filtered):
        expected = a * expected + (1 - a) * p.contact_force
        assert f.force == pytest.approx(expected, rel=1e-9, abs=1e-15)
    # Held at a constant true force, the step response after n periods is 1 - a^n.
    plant = _plant(environment=env, period=period, force_bandwidth=cutoff)
    _samples(plant, [60.0] * 20000)
    steady = plant.sample().contact_force
    assert plant.sample().force == pytest.approx(steady, rel=1e-6)


@pytest.mark.parametrize('delay', [1, 3])
def test_measurement_delay_shifts_every_sensor_by_whole_periods(delay):
    kw = dict(position_noise=1e-9, force_noise=1e-4, seed=7,
              environment=Environment(contact_position=5e-6))
    now = _samples(_plant(**kw), _ramp(200))
    late = _samples(_plant(sensor_delay=delay, **kw), _ramp(200))
    for k in range(delay, 200):
        assert late[k].measured_position == now[k - delay].measured_position
        assert late[k].force == now[k - delay].force
        assert late[k].position == now[k].position  # ground truth is not delayed


def test_velocity_is_exact_when_measured_and_nan_when_not():
    yes = _samples(_plant(), _ramp(50))
    no = _samples(_plant(velocity_measured=False), _ramp(50))
    assert all(s.measured_velocity == s.velocity for s in yes)
    assert all(math.isnan(s.measured_velocity) and math.isfinite(s.velocity) for s in no)


def test_realistic_file_is_the_defaults_and_ideal_file_is_noise_free():
    for node in (params.NODE_PLANT, params.NODE_CONTROLLER):
        defaults = params.defaults(node)
        realistic = params.load_params(node, [config_path('sensors', 'realistic.yaml')])
        assert realistic == defaults
    plant = params.defaults(params.NODE_PLANT)
    assert plant['sensor.position_noise'] >= 0.5e-9 and plant['sensor.force_noise'] >= 10e-6
    assert plant['sensor.velocity_measured'] is False
    ideal = params.load_params(params.NODE_PLANT, [ideal_sensors()])
    noise_free = ('sensor.position_noise', 'sensor.force_noise', 'sensor.position_resolution')
    assert all(ideal[name] == 0.0 for name in noise_free)
    assert ideal['sensor.velocity_measured'] and ideal['estimator.kind'] == 'measured'


@pytest.mark.parametrize('scenario, mode', [('disturbance_20hz', 'proposed'),
                                            ('deviation_20', 'pi'),
                                            ('nominal', 'impedance')])
def test_ideal_sensors_reproduce_the_paper_form_with_exact_velocity(scenario, mode):
    # Twin: the same system without an estimator, fed the plant's true x and x' directly
    # (what the runner did before sensors existed).
    values = load_system_params(scenario, mode, [ideal_sensors()])
    twin = System.from_params(values)
    twin.estimator = None
    expected = simulate(twin, 0.3)
    got = run_scenario(scenario, mode, 0.3, [ideal_sensors()])
    for name in ('force', 'contact_force', 'position', 'velocity', 'disturbance_estimate',
                 'effort', 'voltage'):
        assert np.array_equal(getattr(got, name), getattr(expected, name)), name


@pytest.mark.parametrize('name, value, limit', [
    ('sensor.position_noise', -1e-9, '>= 0.0 m'),
    ('sensor.position_resolution', 1.0, '<= 0.001 m'),
    ('sensor.force_noise', math.inf, 'finite'),
    ('sensor.force_bandwidth', -5.0, '>= 0.0 Hz'),
    ('sensor.delay', -1, '>= 0 periods'),
    ('sensor.delay', 2.0, 'integer'),
    ('sensor.velocity_measured', 1, 'true or false'),
])
def test_bad_sensor_parameters_are_rejected_with_name_value_and_limit(name, value, limit):
    values = dict(params.defaults(params.NODE_PLANT), **{name: value})
    with pytest.raises(params.ParameterError) as error:
        params.validate(params.NODE_PLANT, values)
    assert error.value.name == name
    assert limit in str(error.value) and repr(value) in str(error.value)


def test_measured_velocity_estimator_without_a_velocity_sensor_is_rejected():
    with pytest.raises(params.ParameterError, match='sensor.velocity_measured'):
        System.from_params(load_system_params('nominal', 'proposed', overrides={
            node: {'estimator.kind': 'measured'} for node in (
                params.NODE_PLANT, params.NODE_OBSERVER, params.NODE_CONTROLLER)}))
