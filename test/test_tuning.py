"""The PI baseline's tuning is reproducible and its result is what config/ ships."""

import math

from piezo_force_control import params
from piezo_sim.offline.runner import load_system_params, rate_overrides
from piezo_sim.studies.tuning import antiwindup_gain, loop_margins, tune
import pytest


@pytest.mark.slow
def test_shipped_pi_gains_are_what_the_procedure_finds():
    shipped = load_system_params('nominal', 'pi')[params.NODE_CONTROLLER]
    best = tune(workers=None)  # the levels' grids side by side: the same search
    assert best.admissible
    assert shipped['pi.proportional_gain'] == pytest.approx(best.proportional_gain, rel=1e-9)
    assert shipped['pi.integral_gain'] == pytest.approx(best.integral_gain, rel=1e-9)
    assert shipped['pi.antiwindup_gain'] == pytest.approx(
        antiwindup_gain(best.proportional_gain, best.integral_gain), rel=1e-9)


def test_margins_reject_a_destabilising_gain():
    plant = load_system_params('nominal', 'pi')[params.NODE_PLANT]
    gain_margin, _ = loop_margins(1.0, 1000.0, plant)
    assert gain_margin > 2.0
    # Raising Kp by more than the gain margin must make the margin drop below 1.
    too_high, _ = loop_margins(1.0 * gain_margin * 1.5, 1000.0 * gain_margin * 1.5, plant)
    assert too_high < 1.0


def test_rate_scaling_reproduces_the_defaults_at_10_khz():
    scaled = rate_overrides(10000.0)
    for node, values in scaled.items():
        defaults = params.defaults(node)
        for name, value in values.items():
            assert value == pytest.approx(defaults[name], rel=1e-12), (node, name)


def _system():
    from piezo_sim.offline.runner import ideal_sensors, System
    return System.from_params(load_system_params('nominal', 'pi', files=[ideal_sensors()]))


def test_a_run_scored_in_slices_is_the_run_in_one_piece():
    import numpy as np
    from piezo_sim.offline.runner import simulate
    from piezo_force_control.evaluation.trace import SIGNALS
    from piezo_sim.studies.tuning import scored_run
    whole = simulate(_system(), 0.05)
    trace, iae = scored_run(_system(), 0.05)
    for name in ('time', *SIGNALS):
        np.testing.assert_array_equal(getattr(trace, name), getattr(whole, name), name)
    # The IAE is the sum of the whole run, not of the slices (the search compares sums).
    assert iae == float(np.sum(np.abs(whole.contact_force - whole.setpoint)) * 1e-4)


def test_a_run_that_cannot_beat_the_bound_stops_and_one_that_can_does_not():
    from piezo_sim.studies.tuning import scored_run
    _, iae = scored_run(_system(), 0.05)
    assert scored_run(_system(), 0.05, bound=0.5 * iae) is None
    kept = scored_run(_system(), 0.05, bound=iae)  # a tie is no win, but it runs to the end
    assert kept is not None and kept[1] == iae


def test_the_bound_changes_no_candidate_that_could_win():
    from piezo_sim.studies.tuning import evaluate
    free = evaluate(0.5, 3000.0, 0.05)
    assert math.isfinite(free.iae)  # the margins pass it: it ran
    assert free == evaluate(0.5, 3000.0, 0.05, bound=free.iae)
    stopped = evaluate(0.5, 3000.0, 0.05, bound=0.5 * free.iae)
    assert (stopped.iae, stopped.overshoot_pct) == (math.inf, math.inf)
    assert not stopped.admissible
