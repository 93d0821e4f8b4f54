"""Contact lost and regained: two separation scenarios keep their targets (separation.py)."""

from piezo_sim.offline.runner import run_scenario
from piezo_sim.reports import separation
import pytest


@pytest.mark.slow
@pytest.mark.parametrize('scenario', ['contact_loss', 'separation_fast'])
def test_the_best_mode_of_the_family_beats_pi_and_adrc_after_a_separation(scenario):
    """RMS <= 0.8 x PI's and <= ADRC's (each with or without supervision), overshoot <= PI's."""
    found, runs = separation.verdict(scenario)
    assert found.best == 'proposed_2dof'
    assert found.met == (True, True, True), separation.table([(found, runs)])
    for run in runs.values():
        assert run.trace.meta['faults'] == 0


@pytest.mark.slow
def test_the_family_re_contacts_an_object_that_went_out_of_reach_without_winding_up():
    """
    The object is out of the stroke for 100 ms: no law can touch it, every law pushes.

    A law that wound up on the missing force meets the returning object with its wound-up
    effort: PI (supervised or not) overshoots by more than F_d; the family's best mode stays
    below half of that.
    """
    found, runs = separation.verdict('separation_out_of_reach')
    assert found.pi.metrics.overshoot_N > 0.05
    assert found.family.metrics.overshoot_N < 0.5 * found.pi.metrics.overshoot_N


@pytest.mark.parametrize('catch_ratio, stopped', [(3.0, True), (1.0, False)])
def test_an_object_met_again_three_times_stiffer_is_caught(catch_ratio, stopped):
    """
    The tip meets a 6000 N/m object at the speed a 2000 N/m one allowed (separation_harder).

    At w_n the loop cannot stop it within the 7.5 um left to F_d on the stiffer object (the
    speed is three times what that object allows): the force overshoots by more than 30 %.
    The catch (up to 3 w_n) stops it within 10 % of F_d.
    """
    trace = run_scenario('separation_harder', 'proposed_2dof', 0.36,
                         overrides={'force_controller': {'proposed_2dof.catch_ratio':
                                                         catch_ratio}})
    peak = trace.contact_force[trace.time > 0.3205].max()
    assert (peak <= 1.1 * 0.05) == stopped
    assert (peak > 1.3 * 0.05) == (not stopped)
