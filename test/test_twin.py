"""
The offline twin of the real-time path (``piezo_sim.offline.twin``) against independent references.

* With every answer in time, one period of delay and no other imperfection, the twin (the
  nodes' command gate, the effort report, real-time loops) runs the same closed loop as the
  lockstep offline runner with ``transport_delay`` 1 (its own delay line): the traces agree.
* The timing model does what its parameters say (counted by the gate, not by the twin).
* The controller continues late ZOH terms with the observer's own recursion: 70 % late terms
  give the trace of a run without any (the observer's terms are the reference).
* A sensor that answers a period late, unknown to the design, reaches the loops.
"""

from dataclasses import replace
import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_sim.offline.runner import simulate, System
from piezo_sim.offline.schedule import Timing
from piezo_sim.offline.twin import realtime_params, run_realtime, simulate_realtime
import pytest

DURATION = 0.4  # s of a run: 400 periods at 1 kHz, through contact into the disturbance


def _lockstep_twin(mode):
    """Return the real-time parameter sets as the lockstep runner takes them."""
    values = realtime_params('disturbance_20hz', mode)
    for node in (params.NODE_CONTROLLER, params.NODE_OBSERVER):
        values[node] = dict(values[node], lockstep=True)
    return values


@pytest.mark.parametrize('mode', ['proposed_discrete', 'pi'])
def test_on_time_answers_give_the_lockstep_runner_with_one_period_of_delay(mode):
    run = run_realtime('disturbance_20hz', mode, DURATION)
    reference = simulate(System.from_params(_lockstep_twin(mode)), DURATION)
    twin = run.trace
    # The real-time controller answers the safe voltage until its first estimate is in (one
    # step); the lockstep one controls from the first step with d_hat = 0. After contact
    # (about 50 ms) both run the same law on the same samples.
    assert run.faults == 0 and reference.meta['faults'] == 0
    settled = twin.time > 0.2
    error = np.abs(twin.contact_force - reference.contact_force)[settled]
    assert np.max(error) < 1e-3 * 0.05, np.max(error)  # below 0.1 % of F_d
    assert run.gate['missed'] == 0 and run.gate['late'] == 0


def test_the_timing_model_misses_what_it_says_and_the_gate_counts_them():
    steps, period, delay = 4000, 1e-3, 1
    schedule = Timing(misses=0.25, seed=3).schedule(steps, period, delay)
    run = simulate_realtime(System.from_params(realtime_params('nominal', 'pi')), schedule)
    # Binomial(4000, 0.25): standard deviation 27 answers; the gate counts what it holds.
    assert abs(run.gate['missed'] - 0.25 * steps) < 5 * math.sqrt(steps * 0.25 * 0.75)
    # From tick D on each tick applies its answer or misses it (holding the last command,
    # or the initial voltage before any was applied).
    assert run.gate['missed'] == sum(reason != 'command' for reason in run.reasons[delay:])


def test_a_stall_holds_the_last_command_for_its_length():
    period = 1e-3
    timing = Timing(stall=0.02, stall_every=0.25)
    schedule = timing.schedule(600, period, 1)
    run = simulate_realtime(System.from_params(realtime_params('nominal', 'pi')), schedule)
    # Two stalls of 20 periods, from tick 250 and tick 500: the samples of ticks 250-269 are
    # answered when the stall ends, at tick 270. The answers due at ticks 251-269 are late
    # (19 periods held); the one due at tick 270 is in at its tick, as are all after it.
    assert run.gate['missed'] == 2 * 19
    held = [k for k, reason in enumerate(run.reasons) if reason == 'held']
    assert held[:19] == list(range(251, 270)) and held[19:] == list(range(501, 520))


def _late_after_start(schedule, share, seed=5):
    """Return ``schedule`` with terms late at random (``share``) once the loop has started."""
    late = np.random.default_rng(seed).random(len(schedule)) < share
    late[:10] = False  # the first estimate comes in time: both runs start at the same step
    return replace(schedule, terms_late=late)


def test_late_zoh_terms_are_continued_exactly_by_the_controller():
    on_time = run_realtime('disturbance_20hz', None, DURATION)
    schedule = _late_after_start(Timing().schedule(400, 1e-3, 1), 0.7)
    late = run_realtime('disturbance_20hz', None, DURATION, schedule)
    assert on_time.trace.meta['controller'] == 'proposed_discrete'
    assert late.faults == 0 and late.trace.meta['gate']['missed'] == 0
    # The continued terms are the observer's recursion on the controller's estimates, which
    # differ from the observer's by its estimator's start (it skips the samples before the
    # first effort report): 1e-5 of F_d after the transient, where holding the estimate
    # instead cost 19 times the on-time RMS error (bench_realtime_offline on the same law).
    settled = on_time.trace.time > 0.2
    difference = np.abs(late.trace.contact_force - on_time.trace.contact_force)[settled]
    assert np.max(difference) < 1e-4 * 0.05, np.max(difference)


def test_a_sensor_delay_the_design_does_not_know_reaches_the_loop():
    # sensor.delay 1: the samples show the sensors of one period before, so the observer
    # and the law see the effort report one period before its effect.
    exact = run_realtime('nominal', 'pi', DURATION)
    late = run_realtime('nominal', 'pi', DURATION, sensor_delay=1)
    metrics = compute_metrics(late.trace)
    assert late.faults == 0 and math.isfinite(metrics.rms_force_error_N)
    # The measured force of sample k is the true force of sample k - 1 (the plant's
    # ideal force sensor has only white noise of 10 uN: 5 sigma).
    shifted = np.abs(late.trace.force[1:] - late.trace.contact_force[:-1])
    assert np.median(shifted) < np.median(np.abs(late.trace.force - late.trace.contact_force))
    assert not np.array_equal(exact.trace.effort, late.trace.effort)


def test_continued_terms_are_the_observers_own():
    # The observer's terms after each sample are the oracle: continuing the first ones with
    # the same samples and reported efforts gives them bit for bit.
    from piezo_force_control.model import ActuatorModel, Measurement
    from piezo_force_control.estimation.observer_zoh import continue_terms, ZohDisturbanceObserver
    from piezo_force_control.zoh import ZohDesign

    model, period = ActuatorModel(0.02, 4.47, 1e5), 1e-3
    observer = ZohDisturbanceObserver(model, 3000.0, period, transport_delay=1)
    rng = np.random.default_rng(2)
    samples = [Measurement(x, v, f, t) for x, v, f, t in rng.normal(0.0, 1e-3, (30, 4))]
    sent = [observer.advance(sample, sample.applied_effort, period) for sample in samples]
    zoh = ZohDesign(model, period).at(period)
    terms = sent[0]
    for sample, expected in zip(samples[1:], sent[1:]):
        terms = continue_terms(terms.at(sample.velocity), terms.weight, zoh, sample,
                               sample.applied_effort)
        assert terms == expected


def test_the_model_check_hands_a_failed_model_over_to_pi_and_leaves_a_sound_one_alone():
    # A sensor one period late, unknown to the design: without the check the discrete form
    # trips the force limit; with it (realtime.yaml) PI takes over before, bumplessly, and the
    # run is the PI run's within 1 % of its RMS error (PI itself holds there).
    off = {params.NODE_CONTROLLER: {'fallback.mode': 'none'}}
    bare = run_realtime('disturbance_20hz', None, 1.0, sensor_delay=1, overrides=off)
    checked = run_realtime('disturbance_20hz', None, 1.0, sensor_delay=1)
    pi = run_realtime('disturbance_20hz', 'pi', 1.0, sensor_delay=1)
    assert bare.faults == 1 and 'force_limit' in bare.fault
    assert checked.faults == 0 and checked.trace.meta['law'] == 'pi'
    assert 'model check' in checked.trace.meta['fallback']
    rms = [compute_metrics(run.trace).rms_force_error_N for run in (checked, pi)]
    assert abs(rms[0] - rms[1]) < 0.01 * rms[1], rms
    # A sound model under misses and the disturbance: the check never fires, and the run is
    # the unchecked one to the last digit.
    timing = Timing(misses=0.4)
    with_check = run_realtime('disturbance_20hz', None, DURATION, timing)
    without = run_realtime('disturbance_20hz', None, DURATION, timing, overrides=off)
    assert with_check.trace.meta['law'] == 'proposed_discrete'
    np.testing.assert_array_equal(with_check.trace.effort, without.trace.effort)


def test_a_stall_does_not_wind_the_law_up():
    # A 100 ms stall of the control processes before contact (the force error is F_d): the
    # samples of ticks 5-104 are answered at tick 105, the stage holds one command. From
    # STALL_PERIODS (10) held periods on, the controller restarts its law from the effort the
    # stage applies, so each answer differs from it by one step's change at most: for PI
    # (Kp + Ki dt) F_d = 8.93 * 0.05 N = 0.45 N, where integrating through the stall would
    # add 0.45 N a period.
    schedule = Timing().schedule(200, 1e-3, 1)
    end = schedule.times[105]
    handled = schedule.handled.copy()
    handled[5:105] = end
    schedule = replace(schedule, handled=handled, answered=handled.copy())
    run = run_realtime('nominal', 'pi', 0.2, schedule)
    assert run.faults == 0
    applied = run.trace.effort
    gap = [abs(run.commands[int(schedule.stamps[k])][1] - applied[k]) for k in range(20, 104)]
    assert max(gap) < 0.45, max(gap)


def test_the_plan_changes_nothing_on_time_and_fills_the_misses():
    plan = {params.NODE_CONTROLLER: {'plan_periods': 4, 'fallback.mode': 'none'}}
    hold = {params.NODE_CONTROLLER: {'plan_periods': 0, 'fallback.mode': 'none'}}
    # Every answer on time: a plan is never played, the runs are the same to the last digit.
    with_plan = run_realtime('disturbance_20hz', 'proposed_discrete', DURATION, Timing(),
                             overrides=plan)
    without = run_realtime('disturbance_20hz', 'proposed_discrete', DURATION, Timing(),
                           overrides=hold)
    assert with_plan.gate['planned'] == 0
    assert np.array_equal(with_plan.trace.contact_force, without.trace.contact_force)
    # 40 % of the answers late: each miss plays the next command of the plan instead of
    # holding the last one (the one the law had planned for that period), which costs the
    # stage far less than the change it lacks when the command is held.
    late = Timing(misses=0.4, seed=7)
    with_plan = run_realtime('disturbance_20hz', 'proposed_discrete', 1.0, late,
                             overrides=plan)
    without = run_realtime('disturbance_20hz', 'proposed_discrete', 1.0, late,
                           overrides=hold)
    assert with_plan.faults == without.faults == 0
    missed = with_plan.gate['missed']
    assert missed == without.gate['missed'] and with_plan.gate['planned'] > 0.9 * missed
    rms = [compute_metrics(run.trace).rms_force_error_N for run in (with_plan, without)]
    assert rms[0] < 0.6 * rms[1], rms
