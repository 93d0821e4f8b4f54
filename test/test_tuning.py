"""The PI baseline's tuning is reproducible and its result is what config/ ships."""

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
