"""The safety layer's core: limits, watchdog, fault latch, slew limit and anti-windup (no ROS)."""

import copy
import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.hysteresis import from_params as hysteresis_from_params
from piezo_force_control.laws.chain import PIForceController, RobustImpedanceController
from piezo_force_control.laws.slew import SlewLimiter
from piezo_force_control.model import Measurement
from piezo_force_control.params import ParameterError
from piezo_force_control.supervision.safety import SafetyConfig, SafetySupervisor, WATCHED
from piezo_force_control.supervision.status import Level, summarize
from piezo_force_control.supervision.watchdog import Watchdog
from piezo_sim.offline.runner import ideal_sensors, load_system_params, simulate, System
import pytest

IDEAL = [ideal_sensors()]  # the safety physics is pinned on exact sensors
F_D = params.defaults(params.NODE_CONTROLLER)['force_setpoint']  # N, the default setpoint
PERIOD = 1e-4


def _config(**kw):
    values = dict(force_limit=0.5, safe_voltage=-20.0, voltage_min=-20.0, voltage_max=120.0,
                  watchdog_timeout=0.01)
    values.update(kw)
    return SafetyConfig(**values)


def _armed(now=0.0, **kw):
    """Return a supervisor that has seen one normal value of every input at ``now``."""
    supervisor = SafetySupervisor(_config(**kw))
    for name, value in (('force', 0.05), ('position', 2e-5), ('velocity', 0.0),
                        ('disturbance', 0.0), ('force_setpoint', F_D)):
        assert supervisor.observe(name, value, now) is None
    return supervisor


# -- slew limiter -----------------------------------------------------------------------------

def test_slew_limiter_bounds_the_step_both_ways_and_is_off_at_zero():
    limiter = SlewLimiter(1000.0)  # 0.1 V per 0.1 ms
    assert limiter.limit(0.0, 5.0, PERIOD) == (pytest.approx(0.1), True)
    assert limiter.limit(0.0, -5.0, PERIOD) == (pytest.approx(-0.1), True)
    assert limiter.limit(0.0, 0.05, PERIOD) == (0.05, False)
    off = SlewLimiter(0.0)
    assert not off.enabled and off.limit(0.0, 100.0, PERIOD) == (100.0, False)
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match='slew_rate'):
            SlewLimiter(bad)


# -- watchdog ---------------------------------------------------------------------------------

def test_watchdog_ages_and_staleness():
    watchdog = Watchdog(('a', 'b'), timeout=0.01)
    assert not watchdog.complete and watchdog.missing() == ['a', 'b']
    watchdog.feed('a', 1.0)
    watchdog.feed('b', 1.005)
    assert watchdog.complete
    assert watchdog.ages(1.012) == {'a': pytest.approx(0.012), 'b': pytest.approx(0.007)}
    assert [name for name, _ in watchdog.stale(1.012)] == ['a']
    assert watchdog.stale(1.009) == []


# -- supervisor -------------------------------------------------------------------------------

@pytest.mark.parametrize('name', [*WATCHED, 'force_setpoint'])
@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf])
def test_a_non_finite_value_on_any_input_latches_with_its_name(name, value):
    supervisor = _armed()
    reason = supervisor.observe(name, value, 0.001)
    assert supervisor.latched and reason == supervisor.reason
    assert name in reason and 'non-finite' in reason
    # Refused while that input's latest value is not finite, accepted after a finite one.
    ok, message = supervisor.reset(0.002)
    assert not ok and name in message
    supervisor.observe(name, 0.0 if name != 'force_setpoint' else F_D, 0.003)
    for other in WATCHED:  # keep the watchdog happy
        supervisor.observe(other, 0.0, 0.003)
    ok, message = supervisor.reset(0.004)
    assert ok and name in message and not supervisor.latched


def test_force_above_the_limit_latches_and_blocks_the_reset_while_it_lasts():
    supervisor = _armed()
    supervisor.observe('force', 0.5, 0.001)  # at the limit: allowed
    assert supervisor.check_step(0.001) is None and supervisor.conditions(0.001) == []
    supervisor.observe('force', 0.5001, 0.002)
    reason = supervisor.check_step(0.002)
    assert supervisor.latched and 'force_limit' in reason and '0.5001' in reason
    supervisor.observe('force', 0.7, 0.003)
    assert supervisor.check_step(0.003) is None  # latched already: first reason kept
    assert supervisor.reason == reason and supervisor.faults == 1
    ok, message = supervisor.reset(0.003)
    assert not ok and 'force 0.7 N above force_limit' in message
    for name in WATCHED:
        supervisor.observe(name, 0.04 if name == 'force' else 0.0, 0.004)
    assert supervisor.reset(0.004)[0]
    assert supervisor.reset(0.005) == (True, 'no fault latched')


def test_stale_inputs_trip_only_once_every_input_has_arrived():
    supervisor = SafetySupervisor(_config())
    supervisor.observe('force', 0.0, 0.0)
    # Not armed (nothing is sent yet): a force 10 s old trips nothing, latches nothing.
    assert supervisor.check_watchdog(10.0) is None
    assert not any(reason.startswith('stale') for reason in supervisor.conditions(10.0))
    # The last missing input arms it: the same old force now trips at once.
    for name in ('position', 'velocity', 'disturbance'):
        supervisor.observe(name, 0.0, 10.0)
    reason = supervisor.check_watchdog(10.0)
    assert supervisor.latched and reason.startswith('stale force') and '1e+04 ms' in reason
    supervisor = _armed()
    for name in ('force', 'position', 'disturbance'):
        supervisor.observe(name, 0.0, 0.009)
    assert supervisor.check_watchdog(0.0099) is None
    reason = supervisor.check_watchdog(0.0101)  # velocity is 10.1 ms old
    assert supervisor.latched and reason.startswith('stale velocity') and '10 ms' in reason
    ok, message = supervisor.reset(0.0102)
    assert not ok and 'stale velocity' in message and 'stale force' not in message
    supervisor.observe('velocity', 0.0, 0.0103)
    assert supervisor.reset(0.0104)[0]
    # When everything is stale, the reason names the input that stopped first.
    for name in ('force', 'velocity', 'disturbance'):
        supervisor.observe(name, 0.0, 0.02)
    assert supervisor.check_watchdog(0.05).startswith('stale position')


def test_a_never_seen_input_blocks_the_reset():
    supervisor = SafetySupervisor(_config())
    supervisor.trip('test', 0.0)
    ok, message = supervisor.reset(0.0)
    assert not ok and 'force, position, velocity, disturbance' in message


def test_new_limits_apply_to_the_next_check():
    supervisor = _armed()
    supervisor.observe('force', 0.3, 0.001)
    assert supervisor.check_step(0.001) is None
    supervisor.apply(_config(force_limit=0.2, watchdog_timeout=0.1))
    assert 'force_limit 0.2 N' in supervisor.check_step(0.002)
    assert supervisor.watchdog.timeout == 0.1


def test_config_rejects_inconsistent_limits_and_builds_from_params():
    for kw, words in (({'safe_voltage': 121.0}, 'safe_voltage'),
                      ({'force_limit': 0.0}, 'force_limit'),
                      ({'force_limit': math.nan}, 'force_limit'),
                      ({'watchdog_timeout': -1.0}, 'watchdog_timeout'),
                      ({'voltage_min': 200.0}, 'voltage_min')):
        with pytest.raises(ValueError, match=words):
            _config(**kw)
    values = params.defaults(params.NODE_CONTROLLER)
    assert values['lockstep']  # lockstep: wall seconds from watchdog_lockstep_timeout
    lockstep = dict(values, watchdog_lockstep_timeout=3.5)
    assert SafetyConfig.from_params(lockstep).watchdog_timeout == 3.5
    # Real time: T = max(watchdog_periods / control_rate, watchdog_min_time), either side.
    values.update(lockstep=False, control_rate=1000.0, watchdog_periods=20,
                  watchdog_min_time=0.25)
    config = SafetyConfig.from_params(values)
    assert config.watchdog_timeout == 0.25  # the floor: 20 periods are only 20 ms
    values.update(control_rate=50.0)
    assert SafetyConfig.from_params(values).watchdog_timeout == pytest.approx(0.4)  # 20 / 50 Hz
    values.update(watchdog_min_time=0.0)  # no floor: periods alone
    values.update(control_rate=1000.0)
    assert SafetyConfig.from_params(values).watchdog_timeout == pytest.approx(0.02)
    assert config.safe_voltage == values['voltage_min'] == -20.0  # default: full retract


def test_summary_levels_and_reasons():
    supervisor = SafetySupervisor(_config())
    status = summarize(supervisor, 0, 0, 0)
    assert status.level == Level.WARN and 'waiting for inputs: force' in status.message
    supervisor = _armed()
    assert summarize(supervisor, 1000, 0, 0).level == Level.OK
    status = summarize(supervisor, 1000, 37, 2, ['setpoint ignored'])
    assert status.level == Level.WARN
    assert all(words in status.message for words in ('37 of 1000', 'slew-limited in 2',
                                                     'setpoint ignored'))
    supervisor.observe('force', 0.9, 0.0)
    supervisor.check_step(0.0)
    status = summarize(supervisor, 1000, 37, 0)
    assert status.level == Level.ERROR and 'force_limit' in status.message
    assert int(Level.ERROR) == 2 and int(Level.WARN) == 1 and int(Level.OK) == 0


# -- parameters -------------------------------------------------------------------------------

@pytest.mark.parametrize('changes, name, words', [
    ({'force_limit': 0.05}, 'force_limit',
     'force_limit = 0.05 N rejected: must stay above force_setpoint = 0.05 N'),
    ({'force_setpoint': 0.6}, 'force_setpoint',
     'force_setpoint = 0.6 N rejected: must stay below force_limit = 0.5 N'),
    ({'force_limit': -1.0}, 'force_limit', 'must be > 0'),
    ({'force_limit': math.inf}, 'force_limit', 'finite'),
    ({'safe_voltage': -21.0}, 'safe_voltage', 'amplifier range'),
    ({'voltage_min': -10.0}, 'voltage_min', '[-10, 120] V'),
    ({'safe_voltage': math.nan}, 'safe_voltage', 'finite'),
    ({'watchdog_periods': 0}, 'watchdog_periods', 'must be >= 1'),
    ({'watchdog_periods': 2.5}, 'watchdog_periods', 'integer'),
    ({'watchdog_lockstep_timeout': 0.0}, 'watchdog_lockstep_timeout', 'must be > 0'),
    ({'watchdog_min_time': -0.1}, 'watchdog_min_time', 'must be >= 0'),
    ({'watchdog_min_time': math.nan}, 'watchdog_min_time', 'finite'),
    ({'slew_rate': -1.0}, 'slew_rate', 'must be >= 0'),
    ({'slew_rate': math.nan}, 'slew_rate', 'finite'),
])
def test_safety_parameters_are_checked_with_name_value_and_limit(changes, name, words):
    """The error names the parameter just set, also where a cross-check of two fails."""
    values = dict(params.defaults(params.NODE_CONTROLLER), **changes)
    with pytest.raises(ParameterError) as info:
        params.validate(params.NODE_CONTROLLER, values, changes)
    assert info.value.name == name and words in str(info.value), str(info.value)


def test_consistent_safety_changes_are_accepted():
    values = dict(params.defaults(params.NODE_CONTROLLER), voltage_min=-10.0,
                  safe_voltage=-10.0, force_limit=0.2, slew_rate=1e4, watchdog_periods=5)
    params.validate(params.NODE_CONTROLLER, values)


# -- the controller's clamp, slew limit, hold and all-or-nothing parameter sets ---------------

def _system(mode='proposed', scenario='nominal', **controller):
    return System.from_params(load_system_params(
        scenario, mode, IDEAL, overrides={params.NODE_CONTROLLER: controller}))


def _replayed_efforts(values, voltages):
    """Return k H(v) of the identified forward model for the voltages sent, from a fresh state."""
    model = hysteresis_from_params(values)
    return values['model.stiffness'] * model(voltages, model.initial_state(values['voltage_min']))


@pytest.mark.parametrize('mode', ['proposed', 'pi'])
def test_slew_limit_bounds_every_step_and_the_loop_still_settles(mode):
    rate = 2000.0  # V/s: 0.2 V per period; unlimited, the laws step up to 0.3 / 5.8 V
    values = load_system_params('nominal', mode, IDEAL,
                                overrides={params.NODE_CONTROLLER: {'slew_rate': rate}})
    trace = simulate(System.from_params(values), 0.4)
    steps = np.abs(np.diff(np.concatenate([[-20.0], trace.voltage])))
    assert steps.max() <= rate * PERIOD * (1 + 1e-12)
    assert steps.max() == pytest.approx(rate * PERIOD)  # it did act
    # The efforts fed back (anti-windup, observer) are those of the voltages really sent.
    efforts = _replayed_efforts(values[params.NODE_CONTROLLER], trace.voltage)
    assert np.max(np.abs(trace.effort - efforts)) < 1e-12
    assert trace.contact_force[-1] == pytest.approx(F_D, rel=1e-6)


def test_slew_limited_steps_are_flagged():
    system = _system(slew_rate=2000.0)
    sample = system.plant.sample()
    command = system.controller.step(Measurement(sample.position, sample.velocity,
                                                 sample.force), F_D, 0.0, PERIOD)
    assert command.slew_limited and command.voltage == pytest.approx(-20.0 + 0.2)
    unlimited = _system().controller.step(Measurement(sample.position, sample.velocity,
                                                      sample.force), F_D, 0.0, PERIOD)
    assert not unlimited.slew_limited and unlimited.voltage > command.voltage


def test_slew_limit_off_changes_nothing():
    plain = simulate(_system('pi'), 0.05)
    off = simulate(_system('pi', slew_rate=0.0), 0.05)
    assert np.array_equal(plain.voltage, off.voltage)


def _restarts_from_scratch(law, measurement):
    """
    Tell from a copy's next step whether a law's state is that of a reset.

    A reset robust law starts with S = 0 (z2 = -m x'); a reset PI law starts with a zero
    integrator that the first step does not advance (there is no previous error yet).
    """
    probe = copy.deepcopy(law)
    probe.step(measurement, F_D, 0.0, 0.0, PERIOD)
    if isinstance(probe, RobustImpedanceController):
        return probe.sliding_surface == 0.0
    if isinstance(probe, PIForceController):
        return probe.integral == 0.0
    return True  # the impedance law has no state


@pytest.mark.parametrize('mode', ['proposed', 'pi'])
def test_hold_resets_every_integrator_and_keeps_the_hysteresis_state_true(mode):
    system = _system(mode)
    simulate(system, 0.1)  # in contact, integrators loaded
    controller = system.controller
    sample = system.plant.sample()
    measurement = Measurement(sample.position, sample.velocity, sample.force)
    assert not _restarts_from_scratch(controller.laws[mode], measurement)
    command = controller.hold(-20.0)
    assert command.voltage == -20.0 and not command.clamped
    assert all(_restarts_from_scratch(law, measurement) for law in controller.laws.values())
    assert controller.last_effort == command.effort
    # The forward state followed the voltage: holding again changes nothing.
    assert controller.hold(-20.0).effort == command.effort
    # After the hold the law restarts from scratch and brings the force back.
    trace = simulate(system, 0.15)
    assert trace.contact_force[-1] == pytest.approx(F_D, rel=1e-3)


def test_apply_params_is_all_or_nothing():
    system = _system()
    simulate(system, 0.05)
    controller = system.controller
    twin = _system()
    simulate(twin, 0.05)
    good = load_system_params('nominal', 'proposed')[params.NODE_CONTROLLER]
    before = (controller.model, controller.compensator, controller.mode,
              controller.laws['proposed'].sliding_gain, controller.slew.rate)
    for bad in ({'desired_mass': -1.0}, {'sliding_gain': math.nan}, {'mode': 'bang'},
                {'slew_rate': -5.0}, {'hysteresis.weights': [1.0, -1.0]},
                {'voltage_min': 200.0}):
        with pytest.raises(ValueError):  # the core refuses even what params would catch
            controller.apply_params({**good, 'sliding_gain': 1.0, 'slew_rate': 50.0, **bad})
        assert (controller.model, controller.compensator, controller.mode,
                controller.laws['proposed'].sliding_gain, controller.slew.rate) == before
    # Unchanged means: the next steps equal those of a twin that saw no failed set.
    assert np.array_equal(simulate(system, 0.01).voltage, simulate(twin, 0.01).voltage)


def test_a_new_voltage_range_keeps_the_hysteresis_memory():
    system, twin = _system('impedance'), _system('impedance')
    simulate(system, 0.2)
    simulate(twin, 0.2)
    values = dict(load_system_params('nominal', 'impedance')[params.NODE_CONTROLLER])
    state = system.controller.compensator.state
    system.controller.apply_params(dict(values, voltage_max=100.0))
    assert system.controller.compensator.voltage_max == 100.0
    assert np.array_equal(system.controller.compensator.state, state)
    # The loop never asks for 100 V, so it goes on exactly as a twin that kept the old range.
    # Impedance-only control has no integral action: a demagnetised compensator (the memory
    # lost) would apply another effort and settle on another force.
    trace, reference = simulate(system, 0.2), simulate(twin, 0.2)
    assert reference.voltage.max() < 100.0
    assert np.array_equal(trace.contact_force, reference.contact_force)


# -- anti-windup: every integrator sees the applied effort -------------------------------------

class _Recording:
    """Remember the effort a law commanded (what a naive loop would feed back)."""

    def __init__(self, law):
        self.law = law
        self.commanded = 0.0
        step = law.step

        def recorded(*args):
            self.commanded = step(*args)
            return self.commanded

        law.step = recorded  # on the instance: the law keeps its type


def _saturated_run(mode, naive):
    """
    Run 0.3 s with voltage_max too low for F_d, then 0.3 s with the full range.

    ``naive`` feeds the commanded instead of the applied effort back to the law and the
    observer: the wind-up these tests must be able to see.
    """
    values = load_system_params('nominal', mode, IDEAL,
                                overrides={params.NODE_CONTROLLER: {'voltage_max': -1.0}})
    system = System.from_params(values)
    controller, observer, plant = system.controller, system.observer, system.plant
    recording = _Recording(controller.laws[mode])
    effort, rows = 0.0, []
    for k in range(6000):
        if k == 3000:
            controller.apply_params(dict(values[params.NODE_CONTROLLER], voltage_max=120.0))
        sample = plant.sample()
        measurement = Measurement(sample.position, sample.velocity, sample.force)
        estimate = observer.step(measurement, effort, PERIOD)
        command = controller.step(measurement, F_D, estimate, PERIOD)
        effort = command.effort
        if naive:
            effort = controller.last_effort = recording.commanded
        rows.append((sample.contact_force, sample.disturbance, estimate, command.clamped,
                     recording.law.sliding_surface if mode == 'proposed'
                     else recording.law.integral))
        plant.step(command.voltage)
    return np.array(rows).T


@pytest.mark.parametrize('mode', ['proposed', 'pi'])
def test_no_integrator_winds_up_while_the_amplifier_saturates(mode):
    force, disturbance, estimate, clamped, state = _saturated_run(mode, naive=False)
    assert clamped[1000:3000].mean() > 0.9  # really saturated
    assert force[2999] < 0.9 * F_D
    observer_error = np.max(np.abs(estimate - disturbance)[1000:3000])
    drift = np.ptp(state[1000:3000])  # S or the PI integral over the saturated 0.2 s
    assert observer_error < 1e-6 and drift < 1e-6, (observer_error, drift)
    # Released, the loop reaches F_d without the overshoot of an unwound integrator.
    assert force[3000:].max() < 1.02 * F_D and force[-1] == pytest.approx(F_D, rel=1e-4)
    # The same run with the commanded effort fed back winds up: these checks can fail.
    force, disturbance, estimate, clamped, state = _saturated_run(mode, naive=True)
    assert np.max(np.abs(estimate - disturbance)[1000:3000]) > 1e-3
    assert np.ptp(state[1000:3000]) > 1e-3
