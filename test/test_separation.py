"""Contact lost and regained: two separation scenarios keep their targets (separation.py)."""

from piezo_sim.reports import separation
import pytest


@pytest.mark.parametrize('scenario', ['contact_loss', 'separation_fast'])
def test_the_best_mode_of_the_family_beats_pi_and_adrc_after_a_separation(scenario):
    """RMS <= 0.8 x PI's and <= ADRC's (each with or without supervision), overshoot <= PI's."""
    found, runs = separation.verdict(scenario)
    assert found.best == 'proposed_2dof'
    assert found.met == (True, True, True), separation.table([(found, runs)])
    for run in runs.values():
        assert run.trace.meta['faults'] == 0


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
