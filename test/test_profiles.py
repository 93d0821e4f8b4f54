"""Setpoint profiles (profiles.py): values, validation, and how the ControlLoop plays them."""

import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.loop import profiles
from piezo_force_control.loop.control_loop import ControlLoop
from piezo_sim.offline.runner import load_system_params, simulate, System
import pytest


def _controller(**overrides):
    values = params.defaults(params.NODE_CONTROLLER)
    values.update(overrides)
    return params.validate(params.NODE_CONTROLLER, values)


def test_shapes_have_the_values_their_definitions_give():
    step = profiles.step(0.05, 0.08, 0.1)
    assert (step(0.0), step(0.0999), step(0.1), step(1.0)) == (0.05, 0.05, 0.08, 0.08)
    ramp = profiles.ramp(0.02, 0.06, 0.1, 0.04)  # 1 N/s from 0.1 s to 0.14 s
    assert ramp(0.1) == 0.02 and ramp(0.14) == 0.06
    assert ramp(0.12) == pytest.approx(0.04, rel=1e-12)
    assert ramp.max_rate() == pytest.approx(1.0, rel=1e-12)
    cycle = profiles.load_hold_unload(0.08, 0.05, 0.1, 0.05, start=0.1, rest=0.01)
    assert cycle(0.125) == pytest.approx(0.045, rel=1e-12)  # half way up
    assert cycle(0.2) == 0.08 and cycle(0.275) == pytest.approx(0.045, rel=1e-12)
    assert cycle(1.0) == 0.01
    wave = profiles.sine(0.05, 0.02, 5.0)
    assert wave(0.05) == pytest.approx(0.07, rel=1e-12)  # a quarter period of 5 Hz
    assert wave.max_rate() == pytest.approx(2 * math.pi * 5.0 * 0.02, rel=1e-12)
    assert step.max_rate() == 0.0  # a step is not a ramp


@pytest.mark.parametrize('overrides, words', [
    ({'profile.times': [0.0, 0.1], 'profile.forces': [0.05, 0.6]}, ('0.6 N', 'force_limit')),
    ({'profile.times': [0.0, 0.001], 'profile.forces': [0.0, 0.05]},
     ('50 N/s', 'profile.max_rate')),
    ({'profile.sine_amplitude': 0.02, 'profile.sine_frequency': 100.0},
     ('faster than the stage',)),
    ({'profile.times': [0.0, 0.1], 'profile.forces': [0.05]}, ('equal length',)),
    ({'profile.times': [0.2, 0.1], 'profile.forces': [0.05, 0.06]}, ('never decrease',)),
    ({'profile.times': [0.0], 'profile.forces': [math.nan]}, ('finite',)),
])
def test_a_profile_the_stage_cannot_play_is_rejected_before_it_starts(overrides, words):
    with pytest.raises(params.ParameterError) as error:
        _controller(**overrides)
    for word in words:
        assert word in str(error.value)


def test_the_loop_plays_the_profile_by_step_stamp():
    """The trace's setpoint is the profile at the step's stamp t_k = k * 100000 ns."""
    shape = {'profile.times': [0.0, 0.01, 0.02, 0.03, 0.03],
             'profile.forces': [0.05, 0.05, 0.07, 0.07, 0.04]}
    values = load_system_params('nominal', 'pi',
                                overrides={params.NODE_CONTROLLER: shape})
    system = System.from_params(values)
    trace = simulate(system, 0.04)
    expected = profiles.Profile(tuple(shape['profile.times']), tuple(shape['profile.forces']))
    stamps = [k * 100_000 for k in range(len(trace))]  # ns
    assert np.array_equal(trace.setpoint, [expected(stamp * 1e-9) for stamp in stamps])


def test_a_setpoint_message_ends_the_profile_and_a_nan_message_changes_nothing():
    loop = ControlLoop(_controller(**{'profile.times': [0.0, 1.0],
                                      'profile.forces': [0.05, 0.07]}))
    assert loop.profile_setpoint(0) == 0.05
    assert loop.profile_setpoint(500_000_000) == pytest.approx(0.06, rel=1e-12)
    loop.on_setpoint(math.nan, 0.0)  # ignored with a warning
    assert loop.profile is not None and loop.setpoint == 0.05 and not loop.safety.latched
    assert loop.notes == ['force_setpoint message nan ignored: not finite (holding 0.05 N)']
    loop.on_setpoint(0.03, 0.0)
    assert loop.profile is None and loop.profile_setpoint(900_000_000) == 0.03


def test_profile_changed_live_restarts_at_the_next_step():
    values = _controller(**{'profile.times': [0.0, 1.0], 'profile.forces': [0.05, 0.07]})
    loop = ControlLoop(values)
    loop.profile_setpoint(0)
    changed = dict(values, **{'profile.forces': [0.02, 0.04]})
    loop.apply_params(params.validate(params.NODE_CONTROLLER, changed), {'profile.forces'})
    assert loop.profile_setpoint(2_000_000_000) == 0.02  # t = 0 again
    assert loop.profile_setpoint(2_500_000_000) == pytest.approx(0.03, rel=1e-12)


def test_the_same_profile_set_again_plays_on():
    """A load of the controller's own dump sets every parameter again: nothing restarts."""
    values = _controller(**{'profile.times': [0.0, 1.0], 'profile.forces': [0.05, 0.07]})
    loop = ControlLoop(values)
    loop.profile_setpoint(0)
    loop.apply_params(values, set(values))
    assert loop.profile_setpoint(500_000_000) == pytest.approx(0.06, rel=1e-12)  # t = 0.5 s
