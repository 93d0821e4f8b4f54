"""The LADRC baseline: its discrete ESO, its stability bounds, its tuning and the shipped gains."""

import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.laws.adrc import ActiveDisturbanceRejectionController, observer_gains
from piezo_force_control.laws.chain import ForceController
from piezo_force_control.laws.stability import adrc_controller_limit as controller_stability_limit
from piezo_force_control.model import Measurement
from piezo_sim.offline.runner import load_system_params, run_scenario
from piezo_sim.studies.tuning_adrc import adrc_margins, feedback_response, tune
import pytest


def test_observer_error_poles_are_the_image_of_the_bandwidth():
    # Oracle: the characteristic polynomial of (I - L C) Phi must be (z - exp(-wo h))^3.
    h = 1e-4
    for wo in (500.0, 8000.0, 40000.0):
        phi = np.array([[1.0, h, h * h / 2], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
        gains = np.array(observer_gains(wo, h)).reshape(3, 1)
        error = (np.eye(3) - gains @ np.array([[1.0, 0.0, 0.0]])) @ phi
        beta = math.exp(-wo * h)
        assert np.poly(error) == pytest.approx(np.poly([beta] * 3), abs=1e-9)


def test_eso_recovers_a_constant_total_disturbance():
    # Twin: y'' = b0 T + f integrated exactly (ZOH) for a constant f; the ESO's z3 -> f,
    # and under the control law the output reaches the setpoint.
    b0, f, h = 2.0e5, -3.0e5, 1e-4
    law = ActiveDisturbanceRejectionController(800.0, 6000.0, b0)
    y, yd, effort = 0.0, 0.0, 0.0
    for _ in range(4000):
        effort = law.step(Measurement(0.0, 0.0, y), 0.05, 0.0, effort, h)
        acc = b0 * effort + f
        y, yd = y + h * yd + 0.5 * h * h * acc, yd + h * acc
    assert law.state[2] == pytest.approx(f, rel=1e-6)
    assert y == pytest.approx(0.05, rel=1e-6)


def test_bumpless_start_returns_the_given_effort():
    law = ActiveDisturbanceRejectionController(1000.0, 5000.0, 1e5)
    sample = Measurement(4.4e-5, 0.0, 0.048)
    law.start_from(4.3, sample, 0.05)
    assert law.step(sample, 0.05, 0.0, 4.3, 1e-4) == pytest.approx(4.3, rel=1e-12)


@pytest.mark.parametrize('overrides, name', [
    ({'adrc.controller_bandwidth': 6000.0, 'adrc.observer_bandwidth': 5000.0},
     'adrc.controller_bandwidth'),
    ({'adrc.controller_bandwidth': 12000.0, 'adrc.observer_bandwidth': 60000.0},
     'adrc.controller_bandwidth'),
    ({'adrc.input_gain': 0.0}, 'adrc.input_gain'),
])
def test_unstable_or_invalid_gains_are_rejected_by_name(overrides, name):
    with pytest.raises(params.ParameterError) as info:
        params.load_params(params.NODE_CONTROLLER, overrides=overrides)
    assert info.value.name == name


def test_controller_bound_is_where_the_discrete_loop_turns_unstable():
    # y'' = u0 under ZOH with the PD law: spectral radius 1 at wc h = 1 (derived), < 1 below.
    h = 1e-4
    a = np.array([[1.0, h], [0.0, 1.0]])
    b = np.array([[h * h / 2], [h]])
    for factor, stable in ((0.95, True), (1.05, False)):
        wc = factor * controller_stability_limit(h)
        radius = max(abs(np.linalg.eigvals(a - b @ np.array([[wc * wc, 2 * wc]]))))
        assert bool(radius < 1.0) is stable


def test_margin_check_agrees_with_the_simulated_loop():
    # A gain set with gain margin < 1 must diverge in the simulation, one with > 2 settle.
    plant = load_system_params('nominal', 'adrc')[params.NODE_PLANT]
    unstable, stable = (2000.0, 10000.0, 1e5), (1000.0, 5000.0, 1e5)
    assert adrc_margins(*unstable, plant)[0] < 1.0
    assert adrc_margins(*stable, plant)[0] > 2.0
    for gains, ok in ((unstable, False), (stable, True)):
        trace = run_scenario('nominal', 'adrc', 0.2, overrides={params.NODE_CONTROLLER: dict(
            zip(('adrc.controller_bandwidth', 'adrc.observer_bandwidth', 'adrc.input_gain'),
                gains))})
        error = abs(trace.contact_force[-1] - trace.setpoint[-1])
        assert bool(error < 1e-4) is ok


def test_feedback_response_at_dc_has_integral_action():
    # The ESO's extended state makes the feedback integrate: |C| grows without bound at DC.
    w = np.array([1e-2, 1e-1])
    response = np.abs(feedback_response(1000.0, 5000.0, 1e5, 1e-4, w))
    assert response[0] > 5 * response[1]


@pytest.mark.slow
def test_shipped_adrc_gains_are_what_the_procedure_finds():
    shipped = load_system_params('nominal', 'adrc')[params.NODE_CONTROLLER]
    best = tune(workers=None)  # the levels' grids side by side: the same search
    assert best.admissible
    assert shipped['adrc.controller_bandwidth'] == pytest.approx(best.controller_bandwidth,
                                                                 rel=1e-9)
    assert shipped['adrc.observer_bandwidth'] == pytest.approx(best.observer_bandwidth,
                                                               rel=1e-9)
    assert shipped['adrc.input_gain'] == pytest.approx(best.input_gain, rel=1e-9)


def test_adrc_runs_through_the_force_controller_and_switches_bumplessly():
    values = load_system_params('nominal', 'adrc')[params.NODE_CONTROLLER]
    controller = ForceController.from_params(values)
    sample = Measurement(4.5e-5, 0.0, 0.05)
    controller.mode = 'pi'
    first = controller.step(sample, 0.05, 0.0, 1e-4).effort
    controller.mode = 'adrc'
    second = controller.step(sample, 0.05, 0.0, 1e-4).effort
    assert second == pytest.approx(first, rel=1e-6)


def test_run_time_parameter_change_reaches_the_adrc_law():
    values = load_system_params('nominal', 'adrc')[params.NODE_CONTROLLER]
    controller = ForceController.from_params(values)
    law = controller.laws['adrc']
    changed = dict(values, **{'adrc.controller_bandwidth': 900.0,
                              'adrc.observer_bandwidth': 4500.0, 'adrc.input_gain': 2e5})
    controller.apply_params(params.validate(params.NODE_CONTROLLER, changed))
    assert controller.laws['adrc'] is law
    assert (law.controller_bandwidth, law.observer_bandwidth, law.input_gain) == (
        900.0, 4500.0, 2e5)
