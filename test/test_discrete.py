"""Discrete, delay-aware observer and robust law (observer_zoh.py, discrete_law.py)."""

import math

import numpy as np
from piezo_force_control.estimation.observer_zoh import ZohDisturbanceObserver
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_force_control.laws.discrete_law import DiscreteRobustController
from piezo_force_control.laws.stability import discrete_sliding_limit
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_sim.offline.runner import (delay_overrides, discrete_overrides, ideal_sensors,
                                      merge_overrides, rate_overrides, run_scenario, SCENARIOS)
import pytest
from scipy.signal import cont2discrete

MODEL = ActuatorModel(0.02, 2.0 * 0.05 * math.sqrt(0.02 * 1e5), 1e5)


@pytest.mark.parametrize('delay', [0, 1, 2, 3])
def test_sliding_limit_is_the_jury_bound_of_the_delayed_surface(delay):
    # S[k+1] = S[k] - g S[k-D]: characteristic polynomial z^(D+1) - z^D + g.
    dt = 1e-3
    limit = discrete_sliding_limit(dt, delay) * dt

    def radius(g):
        return max(abs(np.roots([1.0, -1.0] + [0.0] * (delay - 1) + [g]
                                if delay else [1.0, -1.0 + g])))
    assert radius(0.999 * limit) < 1.0 < radius(1.001 * limit)


@pytest.mark.parametrize('dt', [1e-4, 1e-3])
def test_zoh_observer_recovers_a_constant_disturbance_with_its_exact_pole(dt):
    # Exact ZOH trajectory (scipy, independent of zoh.py) under a known effort and d = 0.2 N.
    a = np.array([[0.0, 1.0], [-MODEL.stiffness / MODEL.mass, -MODEL.damping / MODEL.mass]])
    b = np.array([[0.0], [1.0 / MODEL.mass]])
    ad, bd, *_ = cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), dt, method='zoh')
    gain, d = 3.0 / dt, 0.2
    observer = ZohDisturbanceObserver(MODEL, gain, dt)
    state = np.zeros(2)
    effort = 0.0
    for k in range(12):
        # previous_effort: the effort applied over the last period [k-1, k].
        estimate = observer.step(Measurement(state[0], state[1], 0.0), effort, dt)
        assert estimate == pytest.approx(d * (1.0 - math.exp(-gain * dt * k)), rel=1e-6,
                                         abs=1e-12)
        effort = 1.0 + 0.5 * math.sin(k)
        state = ad @ state + bd.ravel() * (effort + d)


@pytest.mark.parametrize('reported', [True, False])
def test_a_held_command_the_stage_reports_is_no_disturbance_to_the_zoh_observer(reported):
    # One period of transport delay: the stage applies over [k, k+1] the effort computed at
    # k-1, except at k = 6, where the answer came late and it held the one before (a miss).
    # It reports what it applies from each sample on; with the report the estimate follows
    # the exact pole as without a miss, without it the held effort passes for a disturbance.
    dt = 1e-3
    a = np.array([[0.0, 1.0], [-MODEL.stiffness / MODEL.mass, -MODEL.damping / MODEL.mass]])
    b = np.array([[0.0], [1.0 / MODEL.mass]])
    ad, bd, *_ = cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), dt, method='zoh')
    gain, d = 3.0 / dt, 0.2
    observer = ZohDisturbanceObserver(MODEL, gain, dt, transport_delay=1)
    state = np.zeros(2)
    computed = [1.0 + 0.5 * math.sin(k) for k in range(12)]  # T_k, computed at sample k
    applied = computed[0]
    errors = []
    for k in range(12):
        applied = applied if k == 6 else computed[max(k - 1, 0)]
        report = applied if reported else math.nan
        previous = computed[k - 1] if k else 0.0
        estimate = observer.step(Measurement(state[0], state[1], 0.0, report), previous, dt)
        errors.append(estimate - d * (1.0 - math.exp(-gain * dt * k)))
        state = ad @ state + bd.ravel() * (applied + d)
    if reported:
        assert np.allclose(errors, 0.0, rtol=0.0, atol=1e-6 * d)
    else:
        assert np.allclose(errors[:7], 0.0, rtol=0.0, atol=1e-6 * d)  # up to the miss
        # sample 7 measures the period of the miss: T_4 applied, T_5 assumed
        assert abs(errors[7]) > 0.5 * abs(computed[5] - computed[4]) * (1 - math.exp(-3.0))


def test_zoh_observer_holds_on_a_non_finite_input():
    observer = ZohDisturbanceObserver(MODEL, 8000.0, 1e-4)
    observer.step(Measurement(1e-6, 0.0, 0.0), 0.0, 1e-4)
    held = observer.step(Measurement(1.1e-6, 1e-3, 0.0), 2.0, 1e-4)
    assert observer.step(Measurement(math.nan, 1e-3, 0.0), 2.0, 1e-4) == held
    assert observer.step(Measurement(1.2e-6, 1e-3, 0.0), math.inf, 1e-4) == held


def _trace(scenario, mode, rate, delay, files=(), discrete=True):
    parts = [rate_overrides(rate), delay_overrides(delay)]
    if discrete:
        parts.append(discrete_overrides(rate))
    return run_scenario(scenario, mode, 2.0, files, overrides=merge_overrides(*parts))


def _run(scenario, mode, rate, delay, files=(), discrete=True):
    return compute_metrics(_trace(scenario, mode, rate, delay, files, discrete))


@pytest.mark.parametrize('rate', [1000.0, 2000.0])
@pytest.mark.parametrize('scenario', SCENARIOS)
def test_discrete_form_is_stable_at_low_rates_with_one_period_of_delay(rate, scenario):
    metrics = _run(scenario, 'proposed_discrete', rate, 1)
    # Held within 2 % of F_d = 50 mN after the transient, on realistic sensors.
    assert metrics.max_force_error_N < 0.02 * 0.05
    assert metrics.peak_voltage_V < 120.0


def test_paper_form_breaks_at_1_khz_with_delay_where_the_discrete_form_holds():
    # It diverges until the safety layer's force limit retracts the stage.
    paper = _trace('nominal', 'proposed', 1000.0, 1, discrete=False)
    assert paper.meta['faults'] == 1 and 'above force_limit' in paper.meta['fault']
    assert compute_metrics(paper).max_force_error_N > 0.02
    discrete = _trace('nominal', 'proposed_discrete', 1000.0, 1)
    assert discrete.meta['faults'] == 0


def test_discrete_form_has_no_steady_state_error_with_ideal_sensors():
    metrics = _run('deviation_20', 'proposed_discrete', 10000.0, 0, [ideal_sensors()])
    assert abs(metrics.mean_force_error_N) < 1e-9
    assert metrics.rms_force_error_N < 1e-9


def test_a_sliding_gain_beyond_the_delayed_limit_is_rejected_for_the_discrete_form():
    from piezo_force_control import params
    values = dict(params.defaults(params.NODE_CONTROLLER), mode='proposed_discrete',
                  transport_delay=1)
    values.update(rate_overrides(1000.0)['force_controller'])  # every gain valid at 1 kHz
    values.update(sliding_gain=1100.0, switching_gain=0.0)
    with pytest.raises(params.ParameterError, match=r'sliding_gain = 1100.0 .* below 1000 1/s'):
        params.validate(params.NODE_CONTROLLER, values)
    params.validate(params.NODE_CONTROLLER, dict(values, sliding_gain=900.0))


@pytest.mark.slow
def test_rate_sweep_writes_the_interface_records(tmp_path):
    import json
    from piezo_sim.studies import rate_sweep
    path = tmp_path / 'sweep.json'
    assert rate_sweep.main(['--rate', '1000', '--duration', '0.4', '--delay', '1',
                            '--json', str(path)]) == 0
    records = json.loads(path.read_text())
    assert {r['controller'] for r in records} == {'proposed', 'proposed_discrete', 'pi', 'adrc'}
    for record in records:
        assert record['rate_Hz'] == 1000.0 and record['delay_periods'] == 1
        mode = record['controller']
        assert mode in ('pi', 'adrc') or mode.startswith('proposed')
        assert math.isfinite(record['rms_force_error_N'])


@pytest.mark.parametrize('delay', [1, 2])
def test_the_plan_is_what_the_law_commands_next_when_its_model_is_exact(delay):
    # Free space (F = 0), a constant d known exactly, the exact ZOH stage (scipy, independent
    # of zoh.py), no robust term (the plan holds S, which a real step integrates): the
    # samples after step k are what the law predicted, so the efforts it computes at the
    # next steps are the ones it planned at step k.
    dt, d, setpoint = 1e-3, 0.05, 0.05
    a = np.array([[0.0, 1.0], [-MODEL.stiffness / MODEL.mass, -MODEL.damping / MODEL.mass]])
    b = np.array([[0.0], [1.0 / MODEL.mass]])
    ad, bd, *_ = cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), dt, method='zoh')
    law = DiscreteRobustController(MODEL, dt, 0.01, 100.0, 0.0, 0.0, 1e-3, delay)
    state, sent, planned = np.zeros(2), [], None
    for k in range(16):
        measurement = Measurement(state[0], state[1], 0.0)
        effort = law.step(measurement, setpoint, d, sent[-1] if sent else 0.0, dt)
        sent.append(effort)
        if k == 8:
            planned = law.plan(4, effort)
            assert len(planned) == 4
        if 8 < k <= 12:
            assert effort == pytest.approx(planned[k - 9], rel=1e-9, abs=1e-9)
        applied = sent[k - delay] if k >= delay else 0.0  # the stage held 0 before the start
        state = ad @ state + bd[:, 0] * (applied + d)
    # Each planned effort goes through apply in turn, and the next period starts from what
    # apply says was applied: the first planned effort does not depend on it, the second does.
    calls = []
    free = law.plan(3, sent[-1], apply=lambda effort: calls.append(effort) or effort)
    assert calls == free == law.plan(3, sent[-1])
    clamped = law.plan(3, sent[-1], apply=lambda effort: 0.0)
    assert clamped[0] == free[0] and clamped[1] != pytest.approx(free[1], rel=1e-3)
    assert law.plan(0, sent[-1]) == [] and DiscreteRobustController(
        MODEL, dt, 0.01, 100.0, 0.5 / dt, 0.0, 1e-3, delay).plan(3, 0.0) == []
