"""Time-varying scenario elements (disturbances.py) and every task scenario file."""

import dataclasses
import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.resources import config_path
from piezo_sim.offline.paper_scenarios import main as paper_scenarios
from piezo_sim.offline.runner import ideal_sensors, load_system_params, TASK_SCENARIOS
from piezo_sim.plant.config import config_from_params
from piezo_sim.plant.disturbances import EnvironmentSchedule, InputDisturbance, SensorFault
from piezo_sim.plant.simulator import PiezoPlant
import pytest


def test_input_disturbance_is_the_sum_its_definition_gives():
    d = InputDisturbance((0.1, 0.2), (5.0, 20.0), (0.0, 1.0), (0.3, 1.0, 11.0, 0.5, 1.0),
                         (0.2, 0.4), (0.05, -0.02))
    t = 0.7
    harmonics = 0.1 * math.sin(2 * math.pi * 5 * t) + 0.2 * math.sin(2 * math.pi * 20 * t + 1)
    # Linear sweep from 1 Hz to 11 Hz over 1 s from 0.5 s: phase 2 pi (t' + 5 t'^2).
    sweep = 0.3 * math.sin(2 * math.pi * (0.2 + 5 * 0.2 ** 2))
    assert d(t) == pytest.approx(harmonics + sweep - 0.02, rel=1e-12)
    assert d(0.1) == pytest.approx(0.1 * math.sin(math.pi) + 0.2 * math.sin(4 * math.pi + 1),
                                   abs=1e-15)  # before the steps and the sweep
    assert d(0.3) - (0.1 * math.sin(2 * math.pi * 5 * 0.3)
                     + 0.2 * math.sin(2 * math.pi * 20 * 0.3 + 1)) == pytest.approx(0.05)
    with pytest.raises(ValueError, match='equal length'):
        InputDisturbance(step_times=(0.1,), step_values=())


def _plant(**plant_overrides):
    values = load_system_params('nominal', 'proposed', (ideal_sensors(),),  # exact readings
                                overrides={params.NODE_PLANT: plant_overrides})
    return PiezoPlant(config_from_params(values[params.NODE_PLANT]))


def _drive(plant, voltage, steps):
    samples = []
    for _ in range(steps):
        samples.append(plant.sample())
        plant.step(voltage)
    return samples


def test_a_static_object_offset_is_a_moved_object():
    """Twin run: motion schedule holding +5 um from t = 0 against contact_position + 5 um."""
    moved = _plant(**{'environment.motion_times': [0.0], 'environment.motion_offsets': [5e-6]})
    twin = _plant(**{'environment.contact_position': 25e-6})
    a, b = _drive(moved, 60.0, 300), _drive(twin, 60.0, 300)
    assert [s.contact_force for s in a] == pytest.approx([s.contact_force for s in b],
                                                         rel=1e-12, abs=1e-15)
    assert max(s.contact_force for s in a) > 0.01  # it really presses


def test_a_stiffness_change_keeps_the_force_and_then_acts_as_the_new_object():
    values = {'environment.stiffness_times': [0.15], 'environment.stiffness_values': [6000.0]}
    plant = _plant(**values)
    samples = _drive(plant, 50.0, 2500)  # at rest in contact by 0.15 s (decay 9 ms)
    k = np.searchsorted([s.time for s in samples], 0.15)
    before, after = samples[k - 1].contact_force, samples[k + 1].contact_force
    assert after == pytest.approx(before, rel=1e-3)  # no jump
    # At rest on the new object: k x + F_e = k H(v) with F_e = 6000 (x - x_c'): compare with
    # a plant whose object is 6000 N/m from the start and that holds the same force.
    # Then the object answers with its new stiffness: F = k_e (x - x_c') gives dF/dx = 6000 N/m
    # between two rest states of two voltages.
    rest = samples[-1]
    moved = _drive(plant, 52.0, 2500)[-1]
    slope = (moved.contact_force - rest.contact_force) / (moved.position - rest.position)
    assert slope == pytest.approx(6000.0, rel=1e-6)


def test_sensor_faults_read_what_they_say():
    stuck = _plant(**{'sensor.fault': 'stuck', 'sensor.fault_window': [0.01, 0.02]})
    samples = _drive(stuck, 60.0, 300)
    inside = [s for s in samples if 0.01 <= s.time < 0.02]
    last_good = [s for s in samples if s.time < 0.01][-1].force
    assert all(s.force == last_good for s in inside)
    assert any(s.contact_force != last_good for s in inside)
    offset = _plant(**{'sensor.fault': 'offset', 'sensor.fault_window': [0.01, 0.02],
                       'sensor.fault_offset': 0.005})
    for s in _drive(offset, 60.0, 300):
        expected = 0.005 if 0.01 <= s.time < 0.02 else 0.0
        assert s.force - s.contact_force == pytest.approx(expected, abs=1e-15)


def test_schedule_and_fault_reject_bad_values_with_the_parameter_name():
    with pytest.raises(ValueError, match='environment.stiffness_values'):
        EnvironmentSchedule(stiffness_times=(0.1,), stiffness_values=(0.0,))
    with pytest.raises(ValueError, match='sensor.fault_window'):
        SensorFault('stuck', 0.2, 0.1)
    with pytest.raises(ValueError, match='disturbance.sweep'):
        InputDisturbance(sweep=(0.1, 1.0, 2.0))


def test_empty_elements_leave_the_plant_as_it_was():
    """Twin run: the paper scenario against the same with empty (but present) new elements."""
    config = config_from_params(load_system_params('disturbance_20hz', 'proposed')[
        params.NODE_PLANT])
    assert (config.extra_disturbance, config.schedule, config.sensor_fault) == (None,) * 3
    twin = dataclasses.replace(config, extra_disturbance=InputDisturbance(),
                               schedule=EnvironmentSchedule())
    a, b = _drive(PiezoPlant(config), 50.0, 300), _drive(PiezoPlant(twin), 50.0, 300)
    assert [s.force for s in a] == [s.force for s in b]
    assert max(s.force for s in a) > 0.0


@pytest.mark.parametrize('scenario', TASK_SCENARIOS)
def test_every_task_scenario_is_a_file_the_loader_and_the_cli_accept(scenario, capsys):
    assert config_path('scenarios', f'{scenario}.yaml').is_file()
    load_system_params(scenario, 'proposed_2dof')  # validates every node's set
    assert paper_scenarios(['--scenario', scenario, '--controller', 'pi', '--duration',
                            '0.002', '--quiet']) == 0
    assert f'| {scenario} | pi |' in capsys.readouterr().out
