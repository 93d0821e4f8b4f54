"""Closed-loop physics of the force controllers (paper eqs. 17-23 and 34-36)."""

import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_force_control.hysteresis import representative_model, to_params
from piezo_force_control.laws.chain import (ForceController, ImpedanceLaw, PIForceController,
                                            RobustImpedanceController, sat)
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_sim.offline.runner import (ideal_sensors, load_system_params, run_scenario, simulate,
                                      System)
import pytest

IDEAL = [ideal_sensors()]  # these tests pin the paper's physics: exact sensors
F_D = params.defaults(params.NODE_CONTROLLER)['force_setpoint']  # N, the default setpoint


def _exact_hysteresis() -> dict:
    """Return overrides that give the controller the true hysteresis (no residue)."""
    true = to_params(representative_model())
    return {params.NODE_CONTROLLER: dict(true),
            params.NODE_PLANT: {'reference_hysteresis.weights': [],
                                'reference_hysteresis.thresholds': []}}


def _run(scenario, mode, duration=1.0, overrides=None):
    system = System.from_params(load_system_params(scenario, mode, IDEAL, overrides))
    return simulate(system, duration)


@pytest.mark.parametrize('scenario', ['nominal', 'deviation_20'])
def test_proposed_settles_on_the_setpoint_without_steady_state_error(scenario):
    metrics = compute_metrics(run_scenario(scenario, 'proposed', 1.2, IDEAL), window=(0.6, 1.2))
    assert abs(metrics.mean_force_error_N) < 1e-6 * F_D, metrics
    assert metrics.max_force_error_N < 1e-5 * F_D, metrics
    assert metrics.settling_time_s < 0.05, metrics
    assert metrics.overshoot_pct < 5.0, metrics


def test_impedance_only_shows_the_steady_state_error_deviation_predicts():
    """
    Without observer, k, c, m all 20 % high give F_e = r mu F_d / (1 - r + r mu).

    At rest ``k_t x + F_e = r T`` with ``r = k_t / k = 1.2`` and ``T = k x + F_e +
    (m / M_c)(F_d - F_e)``; the k x terms cancel, leaving the formula with ``mu = m / M_c``.
    """
    trace = _run('deviation_20', 'impedance', 1.0, _exact_hysteresis())
    values = load_system_params('deviation_20', 'impedance', IDEAL)[params.NODE_CONTROLLER]
    r, mu = 1.2, values['model.mass'] / values['desired_mass']
    predicted = r * mu * F_D / (1 - r + r * mu)
    final = trace.contact_force[-1]
    assert final == pytest.approx(predicted, rel=1e-4), (final, predicted)
    assert abs(final - F_D) > 0.05 * F_D  # a real error: the paper's Figure 6


def test_impedance_only_is_exact_when_the_model_is():
    trace = _run('nominal', 'impedance', 0.5, _exact_hysteresis())
    assert trace.contact_force[-1] == pytest.approx(F_D, rel=1e-9)


def test_a_constant_disturbance_is_rejected_and_estimated_with_its_sign():
    overrides = _exact_hysteresis()
    overrides[params.NODE_PLANT].update({'disturbance.amplitude': 0.4,
                                         'disturbance.phase': math.pi / 2})
    trace = _run('nominal', 'proposed', 0.6, overrides)
    assert trace.disturbance[-1] == pytest.approx(0.4, rel=1e-9)
    assert trace.disturbance_estimate[-1] == pytest.approx(trace.disturbance[-1], rel=1e-6)
    assert trace.contact_force[-1] == pytest.approx(F_D, rel=1e-6)


def test_proposed_beats_pi_by_a_wide_margin_at_20_hz():
    proposed = compute_metrics(run_scenario('disturbance_20hz', 'proposed', 1.5),
                               window=(0.5, 1.5))
    pi = compute_metrics(run_scenario('disturbance_20hz', 'pi', 1.5), window=(0.5, 1.5))
    assert proposed.rms_force_error_N * 10 < pi.rms_force_error_N, (proposed, pi)


def test_the_robust_term_removes_what_the_observer_misses():
    """With a slow observer, the sliding term still cancels a step disturbance."""
    overrides = {params.NODE_PLANT: {'disturbance.amplitude': 0.2,
                                     'disturbance.phase': math.pi / 2},
                 params.NODE_OBSERVER: {'observer_gain': 5.0}}
    with_sliding = _run('nominal', 'proposed', 0.4, overrides)
    overrides[params.NODE_CONTROLLER] = {'sliding_gain': 0.0, 'switching_gain': 0.0}
    without = _run('nominal', 'proposed', 0.4, overrides)
    late = with_sliding.time > 0.3
    error_with = np.max(np.abs(with_sliding.contact_force[late] - F_D))
    error_without = np.max(np.abs(without.contact_force[late] - F_D))
    assert error_with < 0.01 * error_without, (error_with, error_without)


def test_sat_is_the_unit_saturation():
    assert [sat(v) for v in (-3.0, -0.25, 0.0, 0.5, 2.0)] == [-1.0, -0.25, 0.0, 0.5, 1.0]


MODEL = ActuatorModel(0.02, 4.47, 1e5)


def _clamp(effort):
    """Clamp the effort to [0, 1] N, as the amplifier does (the PI law has no clamp)."""
    return min(1.0, max(0.0, effort))


def test_pi_back_calculation_bounds_the_integrator_while_clamped():
    pi = PIForceController(1.0, 1000.0, 500.0)
    sample = Measurement(0.0, 0.0, 0.0)
    applied = 0.0
    for _ in range(20000):
        applied = _clamp(pi.step(sample, 10.0, 0.0, applied, 1e-4))
    assert applied == 1.0
    # Equilibrium of I' = Ki e + Kb (T_applied - T_cmd): T_cmd - T_applied = Ki e / Kb.
    excess = pi.proportional_gain * 10.0 + pi.integral - 1.0
    assert excess == pytest.approx(1000.0 * 10 / 500, rel=1e-3)
    pi_no_aw = PIForceController(1.0, 1000.0, 0.0)
    for _ in range(20000):
        pi_no_aw.step(sample, 10.0, 0.0, 1.0, 1e-4)
    assert pi_no_aw.integral > 100 * pi.integral


def test_pi_bumpless_transfer_continues_from_the_given_effort():
    pi = PIForceController(2.0, 1000.0, 0.0)
    sample = Measurement(1e-5, 0.0, 0.03)
    pi.start_from(4.2, sample, F_D)
    assert pi.step(sample, F_D, 0.0, 4.2, 1e-4) == pytest.approx(4.2)


def test_robust_law_sliding_surface_starts_at_zero():
    law = RobustImpedanceController(ImpedanceLaw(MODEL, 0.01, 8.0), 100.0, 0.0, 1e-5)
    sample = Measurement(1e-6, 3e-3, 0.0)
    effort = law.step(sample, F_D, 0.0, 0.0, 1e-4)
    assert law.sliding_surface == 0.0
    assert effort == pytest.approx(law.impedance.desired_effort(sample, F_D))


def test_invalid_gains_raise_errors_naming_the_parameter():
    with pytest.raises(ValueError, match='desired_mass'):
        ImpedanceLaw(MODEL, 0.0, 8.0)
    with pytest.raises(ValueError, match='desired_damping'):
        ImpedanceLaw(MODEL, 0.01, math.nan)
    with pytest.raises(ValueError, match='boundary_layer'):
        RobustImpedanceController(ImpedanceLaw(MODEL, 0.01, 8.0), 1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match='pi.integral_gain'):
        PIForceController(1.0, -1.0, 0.0)
    with pytest.raises(ValueError, match='model.mass'):
        ActuatorModel(math.inf, 1.0, 1.0)


def _controller(mode='proposed'):
    return ForceController.from_params(load_system_params(None, mode)[params.NODE_CONTROLLER])


def test_controller_reports_the_clamped_effort():
    controller = _controller('impedance')
    command = controller.step(Measurement(0.0, 0.0, 0.0), 1e3, 0.0, 1e-4)  # absurd setpoint
    assert command.clamped and command.voltage == 120.0
    assert command.effort < 1e3 * 0.02 / 0.01  # the applied effort, not the requested one
    with pytest.raises(ValueError, match='mode'):
        controller.mode = 'bang-bang'


@pytest.mark.parametrize('first, second', [('proposed', 'pi'), ('pi', 'proposed'),
                                           ('impedance', 'proposed')])
def test_mode_switch_mid_run_settles_on_the_setpoint(first, second):
    system = System.from_params(load_system_params('deviation_20', first))
    before = simulate(system, 0.3)
    system.controller.mode = second
    after = simulate(system, 0.3)
    assert after.contact_force[-1] == pytest.approx(F_D, rel=1e-3)
    # The handover itself does not kick the object: no more than 20 % of F_d off the setpoint
    # beyond what the first law left.
    prior = abs(before.contact_force[-1] - F_D)
    assert np.max(np.abs(after.contact_force - F_D)) < prior + 0.2 * F_D


@pytest.mark.parametrize('mode, good, bad', [
    ('proposed', {'sliding_gain': 1.0}, {'boundary_layer': 0.0}),
    ('impedance', {'desired_mass': 0.02}, {'desired_damping': -1.0}),
    ('pi', {'proportional_gain': 2.0}, {'integral_gain': math.nan}),
    ('adrc', {'input_gain': 2.0}, {'controller_bandwidth': 5e4}),  # above omega_o
    ('proposed_discrete', {'sliding_gain': 1.0}, {'desired_mass': 0.0}),
    ('proposed_2dof', {'damping_ratio': 2.0}, {'boundary_layer': 0.0}),  # across both parts
])
def test_retune_validates_the_whole_set_before_changing_anything(mode, good, bad):
    law = _controller(mode).laws[mode]
    before = law.gains
    with pytest.raises(ValueError, match=next(iter(bad))):
        law.retune(**good, **bad)
    assert law.gains == before  # the valid entry was not applied either
    law.retune(**good)
    assert law.gains == dict(before, **good)


def test_a_plan_goes_through_a_fork_of_the_compensator_and_only_the_discrete_law_plans():
    values = dict(params.load_params(params.NODE_CONTROLLER), mode='proposed_discrete',
                  transport_delay=1, sliding_gain=500.0, switching_gain=0.0)
    controller = ForceController.from_params(values)
    measurement = Measurement(2e-5, 1e-4, 0.04, math.nan)
    assert controller.plan(3) == []  # nothing before the first step
    controller.step(measurement, 0.05, 0.1, 1e-3)
    state, voltage = controller.compensator.state, controller.compensator.voltage
    plan = controller.plan(3)
    # the controller's own hysteresis state is untouched ...
    assert np.array_equal(controller.compensator.state, state)
    assert controller.compensator.voltage == voltage
    # ... and each planned command is what the compensator gives for the law's planned
    # effort, in turn, from the state after the last command
    efforts = controller.law.plan(3, controller.last_effort)
    fork = controller.compensator.fork()
    stiffness = controller.model.stiffness
    for command, effort in zip(plan, efforts):
        assert command.voltage == pytest.approx(fork.command(effort / stiffness), rel=1e-9)
        assert command.effort == pytest.approx(effort, rel=1e-6)
    controller.hold(-20.0)  # the safe state plans nothing
    assert controller.plan(3) == []
    controller.mode = 'pi'
    controller.step(measurement, 0.05, 0.1, 1e-3)
    assert controller.plan(3) == []
