"""The model check (``fallback.py``) and its hand-over in the controller's loop."""

import math

from piezo_force_control import params
from piezo_force_control.loop.control_loop import ControlLoop
from piezo_force_control.supervision.fallback import ModelCheck
from piezo_sim.offline.twin import realtime_params
import pytest


def test_the_check_fires_when_the_rms_change_per_period_passes_the_threshold():
    check = ModelCheck('pi', threshold=0.25, window=4)
    # Steps alternating +-a: every change is 2a, so the RMS over the window is 2a.
    estimates = [0.1 * (-1) ** k for k in range(10)]  # 2a = 0.2 N: below 0.25 N
    assert all(check.update(value) is None for value in estimates)
    check.reset()
    reasons = [check.update(0.15 * (-1) ** k) for k in range(10)]  # 2a = 0.3 N
    # The first change comes with the second estimate; the window is full at the fifth.
    assert reasons[:4] == [None] * 4
    assert reasons[4] is not None and '0.3 N RMS per period over 4 periods' in reasons[4]


def test_a_slow_ramp_and_non_finite_estimates_never_fire():
    check = ModelCheck('pi', threshold=0.25, window=10)
    assert all(check.update(0.2 * k) is None for k in range(100))  # 0.2 N a period
    assert check.update(math.nan) is None and check.update(1e9) is None  # gap: no change


def test_none_turns_the_check_off_and_bad_settings_are_refused():
    assert ModelCheck('none', 0.25, 10).update(0.0) is None
    assert not ModelCheck('none', 0.25, 10).enabled
    with pytest.raises(ValueError, match='fallback.threshold'):
        ModelCheck('pi', 0.0, 10)
    with pytest.raises(ValueError, match='fallback.window'):
        ModelCheck('pi', 0.25, 1)
    with pytest.raises(params.ParameterError):
        params.load_params(params.NODE_CONTROLLER, [], {'fallback.mode': 'bogus'})


def _loop():
    values = realtime_params('nominal')[params.NODE_CONTROLLER]  # proposed_discrete, check on
    return ControlLoop(values), values


def test_after_a_hand_over_other_parameters_keep_the_fallback_and_mode_ends_it():
    loop, values = _loop()
    loop.fallback = 'model check: test'
    loop.controller.mode = 'pi'
    loop.apply_params(dict(values, force_setpoint=0.04), {'force_setpoint'})
    assert loop.controller.mode == 'pi' and loop.fallback
    loop.apply_params(dict(values, force_setpoint=0.04), {'mode'})
    assert loop.controller.mode == 'proposed_discrete' and not loop.fallback
    assert loop.task_state()['fallback'] == 'watching'
