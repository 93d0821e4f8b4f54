"""The proposed_2dof law (two_dof.py): derivations of its parts, and the paper law untouched."""

import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.evaluation.task_metrics import task_metrics
from piezo_force_control.laws.chain import ForceController, MODES
from piezo_force_control.laws.two_dof import (impedance_for, ReferenceImpedanceLaw,
                                              StiffnessEstimator)
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_sim.offline.runner import (ideal_sensors, load_system_params, run_scenario, simulate,
                                      System)
import pytest


def test_impedance_places_a_double_root_at_minus_w_n():
    mass, damping = impedance_for(2000.0, 1000.0, 1.0)
    roots = np.roots([mass, damping, 2000.0])
    assert roots == pytest.approx([-1000.0, -1000.0], rel=1e-6)


def test_stiffness_estimate_recovers_k_e_and_ignores_the_damping_term():
    """Samples of F = k_e (x - x_c) + c_e x' along a decaying oscillation."""
    estimator = StiffnessEstimator(2000.0, 0.005)
    k_e, c_e, x_c, dt = 5000.0, 1.0, 20e-6, 1e-4
    for k in range(400):
        t = k * dt
        x = 30e-6 + 5e-6 * math.exp(-20 * t) * math.sin(300 * t)
        v = 5e-6 * math.exp(-20 * t) * (300 * math.cos(300 * t) - 20 * math.sin(300 * t))
        estimate = estimator.update(Measurement(x, v, k_e * (x - x_c) + c_e * v), dt)
    assert estimate == pytest.approx(k_e, rel=1e-6)
    held = estimator.update(Measurement(x, 0.0, 0.0), dt)  # out of contact: keeps it
    assert held == pytest.approx(k_e, rel=1e-6)  # (as learnt one or two time constants ago)


def _oscillation(k_e, x_c, steps, dt, rng=None, start=0):
    """Return samples of F = k_e (x - x_c) + 1 N s/m x' along a decaying oscillation."""
    out = []
    for k in range(start, start + steps):
        t = k * dt
        x = x_c + 10e-6 + 5e-6 * math.exp(-20 * t) * math.sin(300 * t)
        v = 5e-6 * math.exp(-20 * t) * (300 * math.cos(300 * t) - 20 * math.sin(300 * t))
        force = k_e * (x - x_c) + 1.0 * v
        if rng is not None:  # the realistic sensors: 0.5 nm, 0.1 mm/s (estimated), 10 uN
            x, v, force = (x + 0.5e-9 * rng.standard_normal(), v + 1e-4 * rng.standard_normal(),
                           force + 1e-5 * rng.standard_normal())
        out.append(Measurement(x, v, force))
    return out


def test_stiffness_estimate_is_not_biased_by_nanometre_noise():
    """
    Errors in x bias a least-squares slope by var(x) / (var(x) + sigma^2) (attenuation).

    On levels var(x) is the oscillation's, about (3.5 um)^2, against sigma = 0.5 nm: a bias
    below 1e-7, so what remains is the scatter of the noise, well inside 1 %.
    """
    estimator = StiffnessEstimator(2000.0, 0.005)
    for measurement in _oscillation(5000.0, 20e-6, 400, 1e-4, np.random.default_rng(1)):
        estimate = estimator.update(measurement, 1e-4)
    assert estimate == pytest.approx(5000.0, rel=0.01)


def test_stiffness_estimate_holds_on_noise_alone_and_on_a_constant_force():
    rng = np.random.default_rng(2)
    estimator = StiffnessEstimator(2000.0, 0.005)
    for _ in range(2000):  # at rest in contact: noise only
        estimator.update(Measurement(30e-6 + 0.5e-9 * rng.standard_normal(),
                                     1e-4 * rng.standard_normal(),
                                     0.05 + 1e-5 * rng.standard_normal()), 1e-4)
    assert estimator.stiffness == 2000.0
    for k in range(2000):  # the object moves, the force is held: nothing to learn about k_e
        estimator.update(Measurement(30e-6 - k * 1e-8, -1e-4, 0.05), 1e-4)
    assert estimator.stiffness == 2000.0


def test_a_new_contact_on_a_moved_object_is_learnt_afresh():
    """Out of contact the data go (not the estimate): the old intercept does not bias it."""
    estimator = StiffnessEstimator(2000.0, 0.005)
    for measurement in _oscillation(5000.0, 20e-6, 400, 1e-4):
        estimator.update(measurement, 1e-4)
    estimator.update(Measurement(0.0, 0.0, 0.0), 1e-4)  # contact lost
    assert estimator.stiffness == pytest.approx(5000.0, rel=1e-6)
    for measurement in _oscillation(3000.0, 60e-6, 20, 1e-4):  # 40 um further on, softer
        estimate = estimator.update(measurement, 1e-4)
    assert estimate == pytest.approx(3000.0, rel=1e-6)


def test_an_object_knocked_away_does_not_teach_a_stiffness():
    """
    The force falls to 0 in 0.5 ms with the tip still (the object moves away, not the tip).

    The still-object model reads that as a very stiff object; once the contact has ended the
    estimate is the object's again (5000 N/m, learnt before the knock).
    """
    estimator = StiffnessEstimator(2000.0, 0.005)
    samples = _oscillation(5000.0, 20e-6, 400, 1e-4)
    for measurement in samples:
        estimator.update(measurement, 1e-4)
    last = samples[-1]
    for k in range(1, 6):  # the knock: 5 samples of a falling force at the last position
        estimator.update(Measurement(last.position, 0.0, last.force * (1 - k / 5)), 1e-4)
    assert estimator.stiffness == pytest.approx(5000.0, rel=1e-6)


def test_prefilter_is_critically_damped():
    """The prefilter r'' = w^2 (F_d - r) - 2 w r' reaches F_d as 1 - (1 + w t) e^(-w t)."""
    law = ReferenceImpedanceLaw(ActuatorModel(0.02, 4.47, 1e5), 2000.0, 150.0, 1.0, 100.0, 0.0,
                                1.0)
    law.start_from(0.0)
    w, dt = 2 * math.pi * 100.0, 1e-5
    values = []
    for _ in range(5000):
        law.advance(1.0, Measurement(0.0, 0.0, 0.0), dt)
        values.append(law.reference)
    assert max(values) <= 1.0 + 1e-9
    t = 2.0 / w
    assert values[int(round(t / dt)) - 1] == pytest.approx(1 - 3 * math.exp(-2), abs=2e-3)


def test_the_mode_is_listed_and_runs_through_force_controller_step():
    assert 'proposed_2dof' in MODES
    values = params.validate(params.NODE_CONTROLLER, dict(
        params.defaults(params.NODE_CONTROLLER), mode='proposed_2dof'))
    controller = ForceController.from_params(values)
    command = controller.step(Measurement(0.0, 0.0, 0.0), 0.05, 0.0, 1e-4)
    assert math.isfinite(command.voltage) and controller.mode == 'proposed_2dof'


def test_on_the_nominal_object_a_ramp_lags_only_by_the_prefilter():
    """
    The reference motion ``x_r' = r' / k_e`` makes F_e follow the prefiltered r (step 2).

    So the lag behind a ramp of rate a is the prefilter's, ``2 zeta a / w_f = 2 a / w_f``,
    less the ``a dt`` its semi-implicit Euler step (r advanced with the new r') gains; a plain
    impedance would lag by ``a (C_c + c_e) / k_e`` on top.
    """
    rate, prefilter = 1.0, 325.0
    ramp = {'profile.times': [0.0, 0.1, 0.14], 'profile.forces': [0.05, 0.05, 0.09],
            'proposed_2dof.prefilter_bandwidth': prefilter}
    system = System.from_params(load_system_params(
        'nominal', 'proposed_2dof', (ideal_sensors(),), {params.NODE_CONTROLLER: ramp}))
    trace = simulate(system, 0.14)
    late = (trace.time > 0.125) & (trace.time < 0.14)
    lag = trace.setpoint[late] - trace.contact_force[late]
    assert lag == pytest.approx(2 * rate / (2 * math.pi * prefilter) - rate * 1e-4, rel=0.02)


def test_proposed_2dof_gains_do_not_touch_the_paper_law():
    """Twin run: the paper's proposed mode with and without other proposed_2dof values."""
    a = run_scenario('disturbance_20hz', 'proposed', 0.05)
    b = run_scenario('disturbance_20hz', 'proposed', 0.05, overrides={params.NODE_CONTROLLER: {
        'proposed_2dof.bandwidth': 40.0, 'proposed_2dof.estimator_time': 0.0}})
    assert np.array_equal(a.contact_force, b.contact_force)
    assert np.array_equal(a.voltage, b.voltage)


def test_twenty_hertz_result_stays_within_twice_the_paper_law():
    proposed = task_metrics(run_scenario('disturbance_20hz', 'proposed', 0.2))
    two_dof = task_metrics(run_scenario('disturbance_20hz', 'proposed_2dof', 0.2))
    assert two_dof.rms_force_error_N <= 2.0 * proposed.rms_force_error_N


def test_gains_change_live_and_a_bad_one_changes_nothing():
    values = params.validate(params.NODE_CONTROLLER, dict(
        params.defaults(params.NODE_CONTROLLER), mode='proposed_2dof'))
    controller = ForceController.from_params(values)
    law = controller.law
    controller.apply_params(dict(values, **{'proposed_2dof.bandwidth': 99.0}))
    assert controller.law is law and law.reference.bandwidth == 99.0
    with pytest.raises(ValueError, match='proposed_2dof.damping_ratio'):
        controller.apply_params(dict(values, **{'proposed_2dof.damping_ratio': -1.0}))
    assert law.reference.damping_ratio == values['proposed_2dof.damping_ratio']
