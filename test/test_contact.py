"""Approach, contact detection, hand-over, contact loss and retract (contact.py)."""

import numpy as np
from piezo_force_control import params
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.supervision.contact import ContactConfig, ContactSupervisor
from piezo_sim.offline.runner import load_system_params, simulate, System
import pytest

F_D = params.defaults(params.NODE_CONTROLLER)['force_setpoint']  # N, the default setpoint
SPEED = 2e-3  # m/s, the contact.approach_speed default


def _system(scenario, mode, **controller):
    return System.from_params(load_system_params(
        scenario, mode, overrides={params.NODE_CONTROLLER: controller}))


@pytest.mark.parametrize('mode', ['proposed', 'pi', 'proposed_2dof'])
def test_approach_from_20_um_at_the_speed_limit_lands_without_a_force_spike(mode):
    system = _system('approach', mode)
    trace = simulate(system, 0.1)
    first = int(np.flatnonzero(trace.contact_force > 0.0)[0])
    # Free space at the servo's speed once it has caught up (the model-based servo's speed
    # error stays within 5 %, its mean within 1 %), and the impact at that speed.
    moving = (trace.time > 0.003) & (trace.time < trace.time[first])
    assert np.all(np.abs(trace.velocity[moving] - SPEED) < 0.05 * SPEED)
    assert np.mean(trace.velocity[moving]) == pytest.approx(SPEED, rel=0.01)
    assert abs(trace.velocity[first] - SPEED) < 0.05 * SPEED
    assert trace.contact_force.max() <= 1.1 * F_D  # the target: 10 % overshoot at most
    assert trace.contact_force[-1] == pytest.approx(F_D, rel=1e-3)
    contact = system.control_loop.contact
    assert (contact.phase, contact.contacts, contact.losses) == ('contact', 1, 0)


def test_without_supervision_the_impedance_law_hits_faster_than_the_limit():
    """The paper's free-space behaviour the supervisor exists for: x' -> F_d / C_c."""
    system = _system('approach', 'proposed', **{'contact.enabled': False})
    trace = simulate(system, 0.02)
    first = int(np.flatnonzero(trace.contact_force > 0.0)[0])
    assert trace.velocity[first] > 2 * SPEED


def _catch_speed(stiffness, bandwidth, latency):
    """
    Return the re-contact speed without overshoot (critically damped loop on the object).

    On ``M_c s^2 + C_c s + k_e`` at zeta = 1 the response to the contact met at speed v with
    x_f = (F_d - detect) / k_e of indentation left has no overshoot while v <= w_n x_f; the tip
    goes on at v for the latency before the law acts: v (latency + 1 / w_n) = x_f.
    """
    margin = F_D - params.defaults(params.NODE_CONTROLLER)['contact.detect_force']
    return margin / stiffness / (latency + 1.0 / (2 * np.pi * bandwidth))


def test_a_lost_contact_is_re_approached_at_the_approach_speed_by_a_law_without_a_model():
    system = _system('contact_loss', 'pi')
    trace = simulate(system, 0.45)
    contact = system.control_loop.contact
    assert (contact.contacts, contact.losses, contact.phase) == (2, 1, 'contact')
    again = (trace.time > 0.33) & (trace.contact_force > 0.0)
    second = int(np.flatnonzero(again)[0])
    assert abs(trace.velocity[second] - SPEED) < 0.05 * SPEED
    assert trace.contact_force[trace.time > 0.33].max() <= 1.1 * F_D
    assert trace.contact_force[-1] == pytest.approx(F_D, rel=1e-3)


def test_proposed_2dof_re_approaches_at_the_speed_it_can_catch_without_overshoot():
    """The object (2000 N/m, still while away) is met at the speed of the derivation."""
    system = _system('contact_loss', 'proposed_2dof')
    trace = simulate(system, 0.45)
    contact = system.control_loop.contact
    assert (contact.contacts, contact.losses, contact.phase) == (2, 1, 'contact')
    values = load_system_params('contact_loss', 'proposed_2dof')[params.NODE_CONTROLLER]
    expected = _catch_speed(2000.0, values['proposed_2dof.bandwidth'],
                            1.0 / values['control_rate'])
    again = (trace.time > 0.321) & (trace.contact_force > 0.0)
    second = int(np.flatnonzero(again)[0])
    assert trace.velocity[second] == pytest.approx(expected, rel=0.02)
    assert expected > 5 * SPEED  # far faster than the first approach
    before_push = (trace.time > 0.321) & (trace.time < 0.45)
    assert trace.contact_force[before_push].max() <= 1.01 * F_D  # no overshoot
    assert trace.contact_force[-1] == pytest.approx(F_D, rel=1e-3)


def test_a_re_approach_at_twice_the_catch_speed_overshoots_at_w_n():
    """The other side of the derivation: the speed limit of the loop at w_n is not loose."""
    values = load_system_params('contact_loss', 'proposed_2dof')[params.NODE_CONTROLLER]
    speed = 2 * _catch_speed(2000.0, values['proposed_2dof.bandwidth'],
                             1.0 / values['control_rate'])
    no_catch = {'contact.reapproach_speed': speed, 'proposed_2dof.catch_ratio': 1.0}
    system = _system('contact_loss', 'proposed_2dof', **no_catch)
    trace = simulate(system, 0.45)
    before_push = (trace.time > 0.321) & (trace.time < 0.45)
    assert trace.contact_force[before_push].max() > 1.05 * F_D


def _supervisor(catch, **contact):
    values = dict(params.defaults(params.NODE_CONTROLLER), **{'contact.enabled': True},
                  **contact)
    return ContactSupervisor(ContactConfig.from_params(values), ActuatorModel(0.02, 4.5, 1e5),
                             catch_speed=catch)


def _lose_contact(supervisor):
    """Press, then no force for longer than the release time; return the asked latency."""
    supervisor.update(Measurement(1e-6, 0.0, 0.03, 0.0), F_D, 1e-4)
    for _ in range(10):
        supervisor.update(Measurement(1e-6, 0.0, 0.0, 0.0), F_D, 1e-4)
    assert (supervisor.phase, supervisor.losses) == ('approach', 1)


@pytest.mark.parametrize('law_speed, contact, expected', [
    (None, {}, SPEED),  # no object model: the approach speed
    (0.015, {}, 0.015),  # the law's speed
    (0.001, {}, SPEED),  # never below the approach speed
    (0.015, {'contact.reapproach_speed': 0.004}, 0.004),  # the user's speed
])
def test_the_re_approach_speed_after_a_loss(law_speed, contact, expected):
    asked = []

    def catch(margin, latency):
        asked.append((margin, latency))
        return law_speed

    supervisor = _supervisor(catch, transport_delay=2, **contact)
    _lose_contact(supervisor)
    assert supervisor.servo.speed == pytest.approx(expected)
    margin, latency = asked[-1]
    assert margin == pytest.approx(F_D - 5e-3) and latency == pytest.approx(3e-4)
    supervisor.update(Measurement(2e-6, 0.0, 0.03, 0.0), F_D, 1e-4)  # contact again
    supervisor.retract()
    supervisor.update(Measurement(2e-6, 0.0, 0.0, 0.0), F_D, 1e-4)
    supervisor.approach()  # a new approach, not a re-approach: the approach speed
    assert supervisor.servo.speed == pytest.approx(SPEED)


def test_retract_goes_home_and_approach_comes_back():
    system = _system('approach', 'pi')
    loop = system.control_loop
    simulate(system, 0.06)
    home = loop.contact.home
    assert loop.retract() == 'retracting'
    trace = simulate(system, 0.06)  # 25 um back at 2 mm/s: 12.5 ms
    assert loop.contact.phase == 'retracted'
    # Home is the rest position at voltage_min; the amplifier clamp and the hysteresis model
    # error leave the tip a few um short of it, far clear of the object 20 um away.
    assert home <= trace.position[-1] < home + 6e-6
    assert np.all(trace.contact_force[-100:] == 0.0)
    assert loop.approach() == 'approaching'
    trace = simulate(system, 0.06)
    assert loop.contact.phase == 'contact' and loop.contact.contacts == 2
    assert trace.contact_force.max() <= 1.1 * F_D


def test_diagnostics_show_the_task_state():
    system = _system('contact_loss', 'pi')
    loop = system.control_loop
    assert loop.task_state()['contact_phase'] == 'starting'
    simulate(system, 0.33)
    assert loop.task_state() == {'contact_phase': 'approach', 'contacts': '1',
                                 'contact_losses': '1', 'profile': 'off',
                                 'law': 'pi', 'fallback': 'off'}


def test_commands_say_when_supervision_is_off():
    system = _system('nominal', 'pi')
    assert 'contact.enabled false' in system.control_loop.retract()


@pytest.mark.parametrize('values, words', [
    ({'contact.enabled': True, 'contact.release_force': 0.005}, 'hysteresis'),
    ({'contact.enabled': True, 'contact.detect_force': 0.06}, 'below force_setpoint'),
])
def test_thresholds_without_hysteresis_are_rejected(values, words):
    merged = dict(params.defaults(params.NODE_CONTROLLER), **values)
    with pytest.raises(params.ParameterError, match=words):
        params.validate(params.NODE_CONTROLLER, merged)


def _enable_supervision_live(system, values):
    """Set contact.enabled true as a parameter set does (the node's ParameterBinding)."""
    values = params.validate(params.NODE_CONTROLLER, dict(values, **{'contact.enabled': True}),
                             {'contact.enabled'})
    system.control_loop.apply_params(values, {'contact.enabled'})


def test_retract_after_enabling_the_supervision_in_contact_leaves_the_object():
    """Home is the first position out of contact, not the first sample after enabling."""
    values = load_system_params('approach', 'pi',
                                overrides={params.NODE_CONTROLLER: {'contact.enabled': False}})
    system = System.from_params(values)
    loop = system.control_loop
    trace = simulate(system, 0.1)
    assert trace.contact_force[-1] == pytest.approx(F_D, rel=1e-3)  # pressing at F_d
    _enable_supervision_live(system, values[params.NODE_CONTROLLER])
    simulate(system, 0.001)
    assert loop.contact.phase == 'contact'
    assert loop.retract() == 'retracting'
    trace = simulate(system, 0.06)  # ~20 um back at 2 mm/s: 10 ms
    assert np.all(trace.contact_force[-100:] == 0.0)  # it pressed 29.7 mN before the fix
    assert loop.contact.phase == 'retracted'
    assert loop.contact.home == 0.0  # the first sample, x = H(initial_voltage) = 0


def test_retract_refuses_without_a_position_out_of_contact():
    """In contact from the first sample (the simulated stage cannot start so): a refusal."""
    config = ContactConfig.from_params(dict(params.defaults(params.NODE_CONTROLLER),
                                            **{'contact.enabled': True}))
    supervisor = ContactSupervisor(config, ActuatorModel(0.02, 4.5, 1e5))
    pressed = Measurement(1e-6, 0.0, 0.03, 0.0)  # 30 mN, above detect_force
    for _ in range(3):
        supervisor.update(pressed, 0.05, 1e-4)
    assert supervisor.phase == 'contact' and supervisor.home is None
    assert 'nowhere to retract to' in supervisor.retract()
    assert supervisor.phase == 'contact'
    supervisor.update(Measurement(-1e-6, 0.0, 0.0, 0.0), 0.05, 1e-4)  # out of contact once: a home
    assert supervisor.retract() == 'retracting'
    assert supervisor.home == -1e-6


def test_setting_every_parameter_again_keeps_a_retracted_stage_retracted():
    """As a load of the controller's own dump does: the phase machine goes on."""
    values = load_system_params('approach', 'pi')
    system = System.from_params(values)
    loop = system.control_loop
    simulate(system, 0.06)
    assert loop.retract() == 'retracting'
    simulate(system, 0.03)
    assert loop.contact.phase == 'retracted'
    controller = values[params.NODE_CONTROLLER]
    loop.apply_params(controller, set(controller))
    trace = simulate(system, 0.03)  # a new approach at 2 mm/s would touch within 15 ms
    assert loop.contact.phase == 'retracted' and np.all(trace.contact_force == 0.0)
