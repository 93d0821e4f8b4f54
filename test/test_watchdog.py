"""
The watchdog rule on a stalled and on a slow-but-alive real-time loop (no ROS, fake clock).

The rule (``watchdog.Watchdog``): an input is stale when no value with a newer stamp has been
received for longer than T; in real time ``T = max(watchdog_periods / control_rate,
watchdog_min_time)``, checked at every control step and every ``watchdog_tick(T)`` of wall
time. ``config/realtime.yaml`` (1 kHz, 100 periods, floor 0.5 s): T = max(0.1 s, 0.5 s) =
0.5 s, ticks every min(0.1 s, max(1 ms, T / 2)) = 0.1 s. The expected values below come from
that rule, worked out in the comments; the test drives the controller's own ``ControlLoop``
with a fake monotonic clock (receipt times near 100 s, unrelated to the stamps, which are on
an epoch clock as a real-time plant stamps them).
"""

import re

import numpy as np
from piezo_force_control import params
from piezo_force_control.estimation.observer import EstimateTerms
from piezo_force_control.loop.control_loop import ControlLoop
from piezo_force_control.resources import config_path
from piezo_force_control.supervision.safety import SafetyConfig, SafetySupervisor
from piezo_force_control.supervision.watchdog import Watchdog
import pytest

T = 0.5  # s: max(100 periods / 1000 Hz, 0.5 s)
TICK = 0.1  # s: T / 2 = 0.25 s, clamped to 0.1 s
PERIOD = 1e-3  # s
EPOCH_NS = 1_700_000_000 * 10**9  # stamps: the plant's system clock
BASE = 100.0  # s: the controller's monotonic clock at stamp EPOCH_NS (any value will do)
LATENCY = 0.4e-3  # s: sample taken -> received by the controller
HOP = 0.3e-3  # s: sample received -> the observer's terms of it received
PHASE = 0.03  # s: first watchdog tick (the timer is not in phase with the samples)
FORCE = 0.05  # N: on the setpoint, far below force_limit
TERMS = EstimateTerms(0.0, 0.0)
STALE = re.compile(r'stale (\w+): no new finite value for ([0-9.e+]+) ms '
                   r'\(watchdog ([0-9.e+]+) ms\)')


def realtime_values(**overrides):
    """Return the controller's parameter set of ``config/realtime.yaml``."""
    return params.load_params(params.NODE_CONTROLLER, [str(config_path('realtime.yaml'))],
                              overrides)


def test_the_shipped_real_time_timeout_is_the_one_derived_here():
    values = realtime_values()
    assert (values['control_rate'], values['watchdog_periods'],
            values['watchdog_min_time'], values['lockstep']) == (1000.0, 100, 0.5, False)
    assert SafetyConfig.from_params(values).watchdog_timeout == T


def sampled(k):
    """Return the time (s, controller clock) sample k is received."""
    return BASE + k * PERIOD + LATENCY


def ticks(end):
    """Return the watchdog's check times up to ``end`` (s)."""
    return list(BASE + PHASE + TICK * np.arange(int((end - BASE) / TICK) + 1))


def run(loop, samples, terms, checks):
    """
    Feed ``loop`` in time order and return ``(latch time or None, reason, first answer)``.

    ``samples``: ``[(k, time)]``, force and joint_states of sample k received at ``time``;
    ``terms``: ``[(k, time)]``, the observer's terms of sample k; ``checks``: tick times. At
    equal times messages go first. The first answer is the one sent when the fault latched.
    """
    events = sorted([(t, 0, 'sample', k) for k, t in samples]
                    + [(t, 0, 'terms', k) for k, t in terms]
                    + [(t, 1, 'tick', 0) for t in checks])
    for now, _, kind, k in events:
        stamp = EPOCH_NS + k * int(PERIOD * 1e9)
        if kind == 'sample':
            answers = loop.on_force(stamp, FORCE, now)
            answers += loop.on_state(stamp, 2e-5, 0.0, now)
        elif kind == 'terms':
            answers = loop.on_terms(stamp, TERMS, now)
        else:
            answers = loop.on_tick(now)
        if loop.safety.latched:
            return now, loop.safety.reason, answers[0] if answers else None
    return None, '', None


def stale(reason):
    """Return ``(input, age s, limit s)`` of a stale-input reason."""
    match = STALE.fullmatch(reason)
    assert match, reason
    return match[1], float(match[2]) * 1e-3, float(match[3]) * 1e-3


# -- (a) an input that stops for good: stale within T plus one tick ---------------------------

def test_an_observer_that_stops_for_good_is_found_within_the_bound():
    loop = ControlLoop(realtime_values())
    end = BASE + 3.0
    samples = [(k, sampled(k)) for k in range(3000)]
    terms = [(k, sampled(k) + HOP) for k in range(1000)]  # the observer dies after 999
    latched, reason, answer = run(loop, samples, terms, ticks(end))
    # Last terms received at r = BASE + 0.999 + 0.0004 + 0.0003 = BASE + 0.9997. The samples
    # keep coming, each step checks: the first received after r + T = BASE + 1.4997 is
    # k = 1500 (BASE + 1.5004; k = 1499 is at BASE + 1.4994), before the tick at BASE + 1.53.
    last = terms[-1][1]
    assert latched == pytest.approx(sampled(1500), abs=1e-9)
    assert T < latched - last <= T + TICK  # the stated bound
    name, age, limit = stale(reason)
    assert (name, limit) == ('disturbance', T)
    assert age == pytest.approx(latched - last, abs=0.5e-3)  # 3 significant digits in ms
    assert answer.command.voltage == loop.safety.config.safe_voltage


def test_a_plant_that_stops_for_good_is_found_by_the_wall_clock_tick():
    loop = ControlLoop(realtime_values())
    samples = [(k, sampled(k)) for k in range(1000)]  # nothing after sample 999
    terms = [(k, t + HOP) for k, t in samples]
    latched, reason, answer = run(loop, samples, terms, ticks(BASE + 3.0))
    # No step runs after the stop, only the ticks check: the last force was received at
    # r = BASE + 0.9994, so the first tick after r + T = BASE + 1.4994 is BASE + 1.53, the
    # force then 530.6 ms without a new value (the oldest input: named first).
    last = samples[-1][1]
    assert latched == pytest.approx(BASE + 1.53, abs=1e-9)
    assert T < latched - last <= T + TICK
    name, age, limit = stale(reason)
    assert (name, limit) == ('force', T) and age == pytest.approx(0.5306, abs=0.5e-3)
    assert answer.command.voltage == loop.safety.config.safe_voltage  # sent by the tick


def test_a_plant_that_ends_the_run_is_no_fault_and_a_new_run_re_arms_the_watchdog():
    # As above, but the plant announces the end (end_of_run, its last sample's stamp) as it
    # stops: the same silence latches nothing, however long it lasts.
    loop = ControlLoop(realtime_values())
    samples = [(k, sampled(k)) for k in range(1000)]
    terms = [(k, t + HOP) for k, t in samples]
    noticed = sampled(997)
    run(loop, samples[:998], terms[:998], ticks(noticed))
    loop.end_of_run(EPOCH_NS + 999 * int(PERIOD * 1e9), noticed)
    # the last samples and terms are still in flight when the notice comes: they re-arm nothing
    later = [t for t in ticks(BASE + 30.0) if t > noticed]
    assert run(loop, samples[998:], terms[998:], later) == (None, '', None)
    # sample 1000, newer than the run's last one, is a new run: its own step judges again and
    # finds the observer's terms, last received at sampled(999) + HOP, 30 s old (> T)
    latched, reason, _ = run(loop, [(1000, BASE + 31.0)], [],
                             [t for t in ticks(BASE + 33.0) if t > BASE + 30.0])
    assert latched == BASE + 31.0
    assert stale(reason)[0] == 'disturbance'


def test_a_lockstep_run_restarted_from_zero_re_arms_the_watchdog_after_one_timeout():
    loop = ControlLoop(realtime_values())
    samples = [(k, sampled(k)) for k in range(1000)]
    noticed = sampled(999)
    run(loop, samples, [(k, t + HOP) for k, t in samples], ticks(noticed))
    loop.end_of_run(EPOCH_NS + 999 * int(PERIOD * 1e9), noticed)
    # A restarted stage stamps from its own start again: older than the end. Within T of the
    # notice such a sample may be the old run's, still in flight: nothing re-arms.
    in_flight = [(500, noticed + 0.4 * T)]
    assert run(loop, in_flight, [], [t for t in ticks(BASE + 5.0) if t > noticed]) == (
        None, '', None)
    # T after the notice it is a new run's: it re-arms the watchdog, and the next tick
    # (BASE + 5.03) judges. Its old stamp refreshes nothing (only a newer stamp is news), so
    # the oldest input is the force, new last at sampled(999): stale, 4.03 s old.
    latched, reason, _ = run(loop, [(0, BASE + 5.0 + PERIOD)], [],
                             [t for t in ticks(BASE + 6.0) if t > BASE + 5.0])
    assert latched == pytest.approx(BASE + 5.03, abs=1e-9)
    name, age, _ = stale(reason)
    # (the reason gives 3 significant digits: 4.03e+03 ms)
    assert name == 'force' and age == pytest.approx(BASE + 5.03 - sampled(999), abs=5e-3)


# -- (b) slow but alive: no fault ------------------------------------------------------------

def _every(gaps, steps):
    """Return the sample indices of a loop that advances by ``gaps`` (periods) in turn."""
    indices, k = [], 0
    for gap in gaps:
        if k >= steps:
            break
        indices.append(k)
        k += gap
    return indices


@pytest.mark.parametrize('seed', [1, 2])
def test_a_loop_at_a_half_or_a_third_of_its_rate_is_alive(seed):
    # Samples 2 or 3 periods apart (2-3 ms) for 5 s: far below T, never stale.
    gaps = np.random.default_rng(seed).integers(2, 4, 5000)
    indices = _every(gaps, 5000)
    samples = [(k, sampled(k)) for k in indices]
    terms = [(k, t + HOP) for k, t in samples]
    loop = ControlLoop(realtime_values())
    assert run(loop, samples, terms, ticks(BASE + 5.0))[0] is None
    assert loop.safety.faults == 0 and loop.window.steps == len(indices)
    # The same loop against T = 2 periods, no floor (the rule with other parameters): the
    # first 3-period gap is longer than T, so it trips there, by the tick inside it or the
    # sample that ends it.
    loop = ControlLoop(realtime_values(watchdog_periods=2, watchdog_min_time=0.0))
    latched, reason, _ = run(loop, samples, terms, list(BASE + 0.0005 + 1e-3 * np.arange(5000)))
    first = next(i for i, gap in enumerate(gaps) if gap == 3)
    start = sampled(indices[first])
    assert start + 2e-3 < latched <= start + 3e-3 + HOP
    assert stale(reason)[2] == pytest.approx(2e-3)


@pytest.mark.parametrize('late', ['constant 0.4 s', 'jittered 0.1-0.45 s'])
def test_observer_terms_that_come_hundreds_of_ms_late_but_keep_coming_are_alive(late):
    # Every term is 0.1-0.45 s after its sample (the stamp-age rule of a 0.3 s watchdog
    # latched on those over 0.3 s), but a new one arrives about every period: alive.
    rng = np.random.default_rng(3)
    samples = [(k, sampled(k)) for k in range(5000)]
    delays = (np.full(5000, 0.4) if late.startswith('constant')
              else rng.uniform(0.1, 0.45, 5000))
    terms = [(k, t + HOP + delay) for (k, t), delay in zip(samples, delays)]
    loop = ControlLoop(realtime_values())
    checks = ticks(samples[-1][1] + T)  # none after the samples themselves would be stale
    assert run(loop, samples, terms, checks)[0] is None
    assert loop.safety.faults == 0
    # The same flow with the terms stopping at 4 s is stale (so the run above could fail):
    # the newest term received then is the one with the latest arrival before the stop.
    loop = ControlLoop(realtime_values())
    cut = [(k, t) for k, t in terms if t < BASE + 4.0]
    latched, reason, _ = run(loop, samples, cut, checks)
    newest = max(t for k, t in cut if k == max(j for j, _ in cut))
    assert stale(reason)[0] == 'disturbance' and T < latched - newest <= T + TICK


@pytest.mark.parametrize('stall', [0.25, 0.45])
@pytest.mark.parametrize('who', ['observer', 'plant'])
def test_a_single_stall_shorter_than_t_then_flow_again_is_alive(who, stall):
    # A stall from 1 s on. The observer's: its terms of the samples taken in the stall all
    # arrive when it ends, then on time. The plant's: no sample is taken in the stall (its
    # timer did not run), then they resume with current stamps. Either way the longest
    # silence is the stall plus a period, below T = 0.5 s: no fault in 3 s.
    samples, terms = stalled(who, stall)
    loop = ControlLoop(realtime_values())
    assert run(loop, samples, terms, ticks(BASE + 3.0))[0] is None
    assert loop.safety.faults == 0


def stalled(who, stall, steps=3000):
    """Return the samples and terms of a loop whose ``who`` stalls ``stall`` s from 1 s on."""
    begin, end = 1000, 1000 + round(stall / PERIOD)
    if who == 'plant':
        samples = [(k, sampled(k)) for k in range(steps) if not begin <= k < end]
        return samples, [(k, t + HOP) for k, t in samples]
    samples = [(k, sampled(k)) for k in range(steps)]
    return samples, [(k, sampled(end) if begin <= k < end else t + HOP) for k, t in samples]


def test_a_plant_stall_longer_than_t_latches_and_the_fault_holds_until_reset():
    # The same plant stall of 0.6 s: the last sample before it is received at
    # r = BASE + 0.9994; the first tick after r + T = BASE + 1.4994 is BASE + 1.53, inside
    # the stall (it ends with sample 1600 at BASE + 1.6004): latched there, and it stays
    # latched while the samples flow again until a reset, which then succeeds.
    samples, terms = stalled('plant', 0.6)
    loop = ControlLoop(realtime_values())
    latched, reason, _ = run(loop, samples, terms, ticks(BASE + 3.0))
    assert latched == pytest.approx(BASE + 1.53, abs=1e-9) and stale(reason)[0] == 'force'
    for k in range(1600, 1700):
        loop.on_force(EPOCH_NS + k * 1_000_000, FORCE, sampled(k))
        loop.on_state(EPOCH_NS + k * 1_000_000, 2e-5, 0.0, sampled(k))
        loop.on_terms(EPOCH_NS + k * 1_000_000, TERMS, sampled(k) + HOP)
    assert loop.safety.latched and loop.safety.reason == reason
    ok, message = loop.reset_fault(sampled(1699) + HOP)
    assert ok, message


# -- what counts as a new value ---------------------------------------------------------------

def test_only_a_newer_stamp_refreshes_an_input():
    watchdog = Watchdog(('force',), timeout=T)
    assert watchdog.feed('force', 1.0, stamp=5)
    assert not watchdog.feed('force', 1.4, stamp=5)  # re-sent: not new
    assert not watchdog.feed('force', 1.45, stamp=4)  # older: not new
    assert watchdog.ages(1.6) == {'force': pytest.approx(0.6)}
    assert [name for name, _ in watchdog.stale(1.6)] == ['force']
    assert watchdog.feed('force', 1.6, stamp=6)
    assert watchdog.stale(1.6) == [] and watchdog.feed('force', 1.7)  # no stamp: new


def test_lockstep_keeps_wall_time_and_a_re_sent_step_keeps_nothing_fresh():
    # Lockstep: T = watchdog_lockstep_timeout of wall time, the same rule. A plant that
    # re-sends its step (same stamp) does not keep the watchdog quiet.
    values = params.defaults(params.NODE_CONTROLLER)
    assert values['lockstep']
    timeout = values['watchdog_lockstep_timeout']
    supervisor = SafetySupervisor(SafetyConfig.from_params(values))
    assert supervisor.config.watchdog_timeout == timeout
    for name in ('force', 'position', 'velocity', 'disturbance'):
        supervisor.observe(name, 0.0, 10.0, stamp=7)
    supervisor.observe('force', 0.0, 10.0 + 0.9 * timeout, stamp=7)  # re-sent
    assert supervisor.check_watchdog(10.0 + timeout) is None  # exactly T: not stale
    reason = supervisor.check_watchdog(10.0 + timeout + 1e-3)
    assert reason is not None and stale(reason)[0] == 'force'


# -- a stall of the controller itself ---------------------------------------------------------

def _controller_stall(terms_until, end=BASE + 1.6, queued=0.03, spacing=10e-6):
    """
    Return the events of a controller process that does not run from BASE + 1 s to ``end``.

    The observer sends terms of the samples below ``terms_until`` only. Everything sent
    before ``end + queued`` is taken from ``end`` on, ``spacing`` s apart, in the order worst
    for the watchdog: every queued sample before any queued term; one tick first of all (a
    timer that came due in the stall). Later messages come on time, ticks go on after.
    """
    samples = [(k, sampled(k)) for k in range(3000)]
    terms = [(k, t + HOP) for k, t in samples if k < terms_until]
    stall = BASE + 1.0
    backlog = ([('sample', k) for k, t in samples if stall <= t < end + queued]
               + [('terms', k) for k, t in terms if stall <= t < end + queued])
    moved = {item: end + (i + 1) * spacing for i, item in enumerate(backlog)}
    samples = [(k, moved.get(('sample', k), t)) for k, t in samples]
    terms = [(k, moved.get(('terms', k), t)) for k, t in terms]
    checks = [t for t in ticks(BASE + 3.0) if not stall <= t < end] + [end]
    return samples, terms, checks


def test_a_stall_of_the_controller_itself_is_not_read_as_its_inputs_stopping():
    # The controller does not run for 0.6 s (> T). When it resumes, the tick comes first and
    # then 0.6 s of queued samples before their terms: all of them 0.6 s silent if judged at
    # once. Its own gap (0.6 s > 2 ticks = 0.2 s) holds judging off until BASE + 1.65; the
    # backlog (about 1260 messages, 10 us apart) is in by BASE + 1.613: no fault in 3 s.
    samples, terms, checks = _controller_stall(terms_until=3000)
    loop = ControlLoop(realtime_values())
    assert run(loop, samples, terms, checks)[0] is None
    assert loop.safety.faults == 0


def test_an_input_that_stopped_during_a_controller_stall_is_found_half_a_tick_after_it():
    # The same stall, and the observer dead since sample 999 (last terms received at
    # BASE + 0.9997). Judging resumes at BASE + 1.6 + 0.05 = BASE + 1.65 (not at the tick at
    # BASE + 1.63); the first call from then on is sample 1650 at BASE + 1.6504: latched there.
    samples, terms, checks = _controller_stall(terms_until=1000)
    loop = ControlLoop(realtime_values())
    latched, reason, answer = run(loop, samples, terms, checks)
    assert latched == pytest.approx(sampled(1650), abs=1e-9)
    name, age, limit = stale(reason)
    assert (name, limit) == ('disturbance', T)
    assert age == pytest.approx(sampled(1650) - (sampled(999) + HOP), abs=0.5e-3)
    assert answer.command.voltage == loop.safety.config.safe_voltage
