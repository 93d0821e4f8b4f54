"""
Bumpless mode switches mid-transient and a sliding surface continuous under a mass change.

References are derivations: a preset law's first effort equals the effort last applied (eq. 34
solved for S), and a mass change shifts z2 so that ``S = z2 + m x'`` of the last sample is
unchanged, leaving the twin difference ``(m_new - m_old)(x'_k - x'_{k-1})``.
"""

import numpy as np
from piezo_force_control import params
from piezo_force_control.laws.chain import ForceController
from piezo_force_control.laws.registry import MODES
from piezo_force_control.model import Measurement
from piezo_sim.offline.runner import ideal_sensors, load_system_params, simulate, System
import pytest

F_D = params.defaults(params.NODE_CONTROLLER)['force_setpoint']  # N, the default setpoint
BUMPLESS = ('pi', 'adrc', 'proposed', 'proposed_discrete', 'proposed_2dof')
"""The modes whose hand-over presets their state (``ForceController.hand_over``)."""


def _mid_transient(mode):
    """Run ``mode`` until the contact force is between 20 % and 80 % of F_d (rising)."""
    system = System.from_params(load_system_params('deviation_20', mode, [ideal_sensors()]))
    for _ in range(200):
        trace = simulate(system, 5e-4)
        if 0.2 * F_D < trace.contact_force[-1] < 0.8 * F_D:
            return system, trace
    raise AssertionError(f'{mode}: the force never passed through 20-80 % of F_d')


@pytest.mark.parametrize('first, second', [(first, second) for first in MODES
                                           for second in BUMPLESS if first != second])
def test_a_switch_mid_transient_continues_from_the_applied_effort(first, second):
    system, before = _mid_transient(first)
    rate = np.abs(np.diff(before.effort[-5:])).max()  # what the first law did per step
    system.controller.mode = second
    after = simulate(system, 3e-4)
    jump = after.effort[0] - before.effort[-1]
    # Bumpless: eq. 34 (or the preset integrator / ESO) returns the last applied effort, which
    # the compensator applies again up to the inverse's rounding.
    assert abs(jump) <= 1e-9 * abs(before.effort[-1]) + 1e-12, (jump, rate)
    assert np.all(np.isfinite(after.effort))


MASS_CHANGE = 1.5  # the new model.mass relative to the old


def _samples():
    """Mid-transient samples: the tip moving at mm/s and decelerating, the force rising."""
    t = np.arange(12) * 1e-4
    velocity = 3e-3 * np.exp(-t / 5e-3)
    position = 1e-6 + np.cumsum(velocity) * 1e-4
    force = np.linspace(0.0, 0.02, t.size)
    return [Measurement(*row) for row in zip(position, velocity, force)]


@pytest.mark.parametrize('mode', ['proposed', 'proposed_2dof'])
def test_a_new_mass_keeps_the_sliding_surface_continuous(mode):
    values = dict(load_system_params(None, mode)[params.NODE_CONTROLLER])
    changed, twin = ForceController.from_params(values), ForceController.from_params(values)
    samples, n = _samples(), 8
    for sample in samples[:n]:
        changed.step(sample, F_D, 0.0, 1e-4)
        twin.step(sample, F_D, 0.0, 1e-4)
    old_mass = values['model.mass']
    new_mass = MASS_CHANGE * old_mass
    changed.apply_params(dict(values, **{'model.mass': new_mass}))
    command, reference = (changed.step(samples[n], F_D, 0.0, 1e-4),
                          twin.step(samples[n], F_D, 0.0, 1e-4))
    surface = changed.law.robust.sliding_surface if mode == 'proposed_2dof' else (
        changed.law.sliding_surface)
    twin_surface = twin.law.robust.sliding_surface if mode == 'proposed_2dof' else (
        twin.law.sliding_surface)
    dv = samples[n].velocity - samples[n - 1].velocity
    expected = (new_mass - old_mass) * dv  # S of sample n-1 kept; only m dx' differs
    assert surface - twin_surface == pytest.approx(expected, rel=1e-6, abs=1e-15)
    # Without the shift S would jump by (m_new - m_old) x'_n: over ten times more here.
    assert abs(expected) * 10 < abs((new_mass - old_mass) * samples[n].velocity)
    if mode == 'proposed':
        # T = T' - d_hat - eta1 S - eta2 sat(S / eps): T' changes by (m_new - m_old) u (eq. 17
        # with the new model), the robust term by at most (eta1 + eta2 / eps) |dS|.
        s = samples[n]
        u = (F_D - s.force - values['desired_damping'] * s.velocity) / values['desired_mass']
        rate = values['sliding_gain'] + values['switching_gain'] / values['boundary_layer']
        bound = abs((new_mass - old_mass) * u) + rate * abs(expected)
        assert abs(command.effort - reference.effort) <= bound * (1 + 1e-6) + 1e-12
