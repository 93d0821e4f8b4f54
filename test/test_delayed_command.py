"""
The delayed command gate of real time (``transport_delay`` D >= 1), offline with a fake clock.

The expected voltages follow from the rule alone: at tick n the gate applies the command that
answers the sample sent at tick n - D, or holds the one applied before when it has not come.
Each sample n is answered with the voltage ``volts(n)``, so which sample's answer is applied
is read off the voltage.
"""

from __future__ import annotations

import math

from piezo_force_control.loop.delayed_command import command_gate, DelayedCommand
from piezo_force_control.loop.protocol import NewestCommand
import pytest

PERIOD = 1e-3  # s
SAFE = -20.0  # V
EPOCH = 1_765_881_234_000_000_000  # ns: stamps are system times, far from zero


def stamp(n: int) -> float:
    """Return tick n's sample time (s) as a node reads it back from a header."""
    ns = EPOCH + n * 1_000_000
    return ns // 1_000_000_000 + (ns % 1_000_000_000) * 1e-9


def volts(n: int) -> float:
    """Return the voltage (V) that answers sample n (distinct for every n)."""
    return 0.5 * n


def now(n: int) -> float:
    """Return the receipt clock (s) at tick n."""
    return 100.0 + n * PERIOD


@pytest.mark.parametrize('delay', [1, 2, 3])
def test_every_command_is_applied_exactly_delay_ticks_after_its_sample(delay):
    gate = DelayedCommand(delay, SAFE, 1.0)
    applied = []
    for n in range(12):
        decision = gate.tick(now(n), stamp(n))
        applied.append((decision.voltage, decision.reason))
        # the answer comes within the period (as late as the next tick allows)
        assert gate.offer(stamp(n), volts(n), now(n) + 0.9 * PERIOD)
    assert applied[:delay] == [(SAFE, 'no command')] * delay
    assert applied[delay:] == [(volts(n - delay), 'command') for n in range(delay, 12)]
    assert gate.counters['applied'] == 12 - delay and gate.counters['missed'] == 0


def test_a_newer_command_never_overtakes_the_one_whose_turn_it_is():
    gate = DelayedCommand(2, SAFE, 1.0)
    for n in range(3):
        gate.tick(now(n), stamp(n))
    # samples 1 and 2 are both in the window; their answers arrive newest first
    assert gate.offer(stamp(2), volts(2), now(3))
    assert gate.offer(stamp(1), volts(1), now(3))
    assert gate.offer(stamp(0), volts(0), now(3)) is False  # its turn (tick 2) has passed
    assert gate.counters['late'] == 1
    assert [gate.tick(now(n), stamp(n)).voltage for n in (3, 4)] == [volts(1), volts(2)]


def test_a_missing_command_holds_the_last_one_and_is_never_applied_late():
    gate = DelayedCommand(1, SAFE, 1.0)
    answered = {0, 1, 3, 4}  # the answer to sample 2 comes only after its turn
    decisions = []
    for n in range(6):
        decisions.append(gate.tick(now(n), stamp(n)))
        if n in answered:
            gate.offer(stamp(n), volts(n), now(n) + 0.5 * PERIOD)
        if n == 3:
            assert gate.offer(stamp(2), volts(2), now(n) + 0.6 * PERIOD) is False
    got = [(d.voltage, d.reason) for d in decisions]
    assert got == [(SAFE, 'no command'), (volts(0), 'command'), (volts(1), 'command'),
                   (volts(1), 'held'), (volts(3), 'command'), (volts(4), 'command')]
    assert not decisions[3].safe and decisions[0].safe  # a held command is no safe voltage
    assert (gate.counters['missed'], gate.counters['late']) == (1, 1)


def test_the_watchdog_retracts_a_held_command_by_its_receipt_age_then_a_new_one_resumes():
    gate = DelayedCommand(1, SAFE, 0.0105)  # s
    gate.tick(now(0), stamp(0))
    gate.offer(stamp(0), volts(0), now(0))
    reasons = [gate.tick(now(n), stamp(n)).reason for n in range(1, 13)]  # no more answers
    # applied at tick 1, held while its receipt is at most 10.5 ms old (ticks 2..10)
    assert reasons == ['command'] + ['held'] * 9 + ['watchdog'] * 2
    assert gate.tick(now(13), stamp(13)).voltage == SAFE
    assert gate.counters['watchdog'] == 1 and gate.counters['missed'] == 12  # ticks 2..13
    gate.offer(stamp(13), volts(13), now(13))
    assert (gate.tick(now(14), stamp(14)).voltage, gate.counters['watchdog']) == (volts(13), 1)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_a_non_finite_command_never_reaches_the_stage(bad):
    gate = DelayedCommand(1, SAFE, 1.0)
    gate.tick(now(0), stamp(0))
    gate.offer(stamp(0), volts(0), now(0))
    gate.tick(now(1), stamp(1))
    assert gate.offer(stamp(1), bad, now(1)) is False
    assert gate.offer(math.nan, volts(1), now(1)) is False
    decision = gate.tick(now(2), stamp(2))
    assert (decision.voltage, decision.reason) == (volts(0), 'held')
    assert gate.counters['non_finite'] == 2


def test_a_second_answer_supersedes_the_first_filed_or_held():
    gate = DelayedCommand(1, SAFE, 1.0)
    gate.tick(now(0), stamp(0))
    gate.offer(stamp(0), volts(0), now(0))
    assert gate.offer(stamp(0), SAFE, now(0))  # the controller's safe answer after a fault
    assert gate.tick(now(1), stamp(1)).voltage == SAFE
    gate.offer(stamp(1), volts(1), now(1))
    assert gate.tick(now(2), stamp(2)).voltage == volts(1)
    assert gate.offer(stamp(1), -10.0, now(2))  # the held sample answered again
    assert gate.tick(now(3), stamp(3)).voltage == -10.0  # sample 2 unanswered: held


def test_foreign_answers_and_ticks_without_a_sample_are_told_apart():
    gate = DelayedCommand(2, SAFE, 1.0)
    gate.tick(now(0), stamp(0))
    gate.tick(now(1), None)  # no sample this tick (a stale force stream)
    assert gate.offer(stamp(0) + 0.5 * PERIOD, 1.0, now(1)) is False  # no sample has it
    assert gate.offer(stamp(7), 1.0, now(1)) is False  # not sent yet
    assert gate.counters['foreign'] == 2
    gate.offer(stamp(0), volts(0), now(1))
    assert gate.tick(now(2), stamp(2)).voltage == volts(0)
    decision = gate.tick(now(3), stamp(3))  # tick 1 sent nothing: nothing due, not a miss
    assert (decision.voltage, decision.reason, gate.counters['missed']) == (volts(0), 'held', 0)


def test_void_forgets_everything_and_refuses_answers_to_earlier_samples():
    gate = DelayedCommand(2, SAFE, 1.0)
    for n in range(3):
        gate.tick(now(n), stamp(n))
        gate.offer(stamp(n), volts(n), now(n))
    gate.void(stamp(2))
    assert gate.offer(stamp(2), volts(2), now(2)) is False
    assert gate.tick(now(3), stamp(3)).reason == 'no command'  # sample 1's answer forgotten
    gate.offer(stamp(3), volts(3), now(3))
    gate.tick(now(4), stamp(4))
    assert gate.tick(now(5), stamp(5)).voltage == volts(3)


@pytest.mark.parametrize('delay', [0.5, -1, True, 0])
def test_a_bad_delay_is_refused_with_its_name_and_value(delay):
    with pytest.raises(ValueError, match=r'transport_delay = .* must be an integer >= 1'):
        DelayedCommand(delay, SAFE, 1.0)


def test_the_factory_keeps_the_newest_command_for_no_delay():
    assert isinstance(command_gate(0, SAFE, 1.0), NewestCommand)
    gate = command_gate(2, SAFE, 1.0)
    assert isinstance(gate, DelayedCommand) and gate.delay == 2
    newest = command_gate(0, SAFE, 1.0)
    newest.offer(stamp(0), 3.0, now(0))
    assert newest.tick(now(0), stamp(1)).voltage == 3.0  # applied at once, whatever the tick


def plan_for(n: int, periods: int = 3) -> list[tuple[float, float]]:
    """Return the plan answer n carries: (voltage, effort) for the periods after its own."""
    return [(volts(n) + 0.1 * (i + 1), 10.0 * n + i + 1) for i in range(periods)]


@pytest.mark.parametrize('by_topic', [False, True], ids=['with the command', 'on its own'])
def test_misses_play_the_last_command_s_plan_in_turn_then_hold_its_end(by_topic):
    gate = DelayedCommand(1, SAFE, 1.0)
    got = []
    for n in range(9):
        decision = gate.tick(now(n), stamp(n))
        got.append((decision.voltage, decision.reason, decision.effort))
        if n in (3, 4, 5, 6, 7):
            continue  # answers 3..7 are late: ticks 4..8 are misses
        if by_topic:  # the plan comes first, on its own topic
            assert gate.offer_plan(stamp(n), plan_for(n))
            assert gate.offer(stamp(n), volts(n), now(n) + 0.5 * PERIOD, 10.0 * n)
        else:
            assert gate.offer(stamp(n), volts(n), now(n) + 0.5 * PERIOD, 10.0 * n,
                              plan_for(n))
    plan = plan_for(2)
    assert got[3] == (volts(2), 'command', 20.0)
    # the plan of answer 2, one entry per missed period, then its last entry is held
    assert got[4:7] == [(v, 'planned', e) for v, e in plan]
    assert got[7:9] == [(plan[-1][0], 'held', plan[-1][1])] * 2
    assert gate.counters['planned'] == 3 and gate.counters['missed'] == 5


def test_a_plan_starts_again_with_each_applied_command():
    gate = DelayedCommand(1, SAFE, 1.0)
    reasons = []
    for n in range(8):
        decision = gate.tick(now(n), stamp(n))
        reasons.append((decision.voltage, decision.reason))
        if n % 2 == 0:  # every second answer is late: one miss after each applied command
            gate.offer(stamp(n), volts(n), now(n) + 0.5 * PERIOD, 0.0, plan_for(n))
    for n in (0, 2, 4):  # tick n + 1 applies answer n; its plan fills the miss at n + 2
        assert reasons[n + 1] == (volts(n), 'command')
        assert reasons[n + 2] == (plan_for(n)[0][0], 'planned')


def test_a_superseding_answer_drops_the_plan_and_so_does_void():
    gate = DelayedCommand(1, SAFE, 1.0)
    gate.tick(now(0), stamp(0))
    gate.offer(stamp(0), volts(0), now(0), 0.0, plan_for(0))
    gate.offer(stamp(0), SAFE, now(0))  # the safe voltage after a fault: no plan
    assert (gate.tick(now(1), stamp(1)).voltage, gate.counters['applied']) == (SAFE, 1)
    assert gate.tick(now(2), stamp(2)).reason == 'held'  # a miss holds the safe voltage
    gate.offer(stamp(2), volts(2), now(2), 0.0, plan_for(2))
    gate.tick(now(3), stamp(3))  # answer 2 applied, with its plan
    gate.offer(stamp(2), SAFE, now(3))  # superseded while held: its plan goes
    assert gate.tick(now(4), stamp(4)).reason == 'held'
    gate.offer(stamp(4), volts(4), now(4), 0.0, plan_for(4))
    gate.void(stamp(4))
    assert gate.tick(now(5), stamp(5)).reason == 'no command'


def test_a_plan_with_a_non_finite_entry_is_dropped_whole():
    gate = DelayedCommand(1, SAFE, 1.0)
    gate.tick(now(0), stamp(0))
    bad = plan_for(0)
    bad[1] = (math.nan, 1.0)
    assert gate.offer_plan(stamp(0), bad) is False
    assert gate.counters['non_finite'] == 1
    assert gate.offer(stamp(0), volts(0), now(0), 0.0)
    gate.tick(now(1), stamp(1))
    assert gate.tick(now(2), stamp(2)).reason == 'held'


def test_a_plan_that_comes_after_its_command_was_applied_still_fills_the_next_miss():
    gate = DelayedCommand(1, SAFE, 1.0)
    gate.tick(now(0), stamp(0))
    gate.offer(stamp(0), volts(0), now(0), 0.0)
    gate.tick(now(1), stamp(1))  # answer 0 applied, no plan yet
    assert gate.offer_plan(stamp(0), plan_for(0))
    decision = gate.tick(now(2), stamp(2))  # answer 1 is late
    assert (decision.voltage, decision.reason) == (plan_for(0)[0][0], 'planned')
    # a plan for a sample long gone is not filed
    assert gate.offer_plan(stamp(0) - 5 * PERIOD, plan_for(0)) is False


def test_a_planned_command_expires_with_the_command_it_came_with():
    gate = DelayedCommand(1, SAFE, 2.5 * PERIOD)
    gate.tick(now(0), stamp(0))
    gate.offer(stamp(0), volts(0), now(0), 0.0, plan_for(0, periods=10))
    reasons = [gate.tick(now(n), stamp(n)).reason for n in range(1, 6)]
    # received at tick 0: applied at tick 1, planned at 2, 3 ms old at tick 3 (> 2.5 ms)
    assert reasons == ['command', 'planned', 'watchdog', 'watchdog', 'watchdog']


def test_the_newest_command_gate_takes_no_plan():
    gate = command_gate(0, SAFE, 1.0)
    assert gate.offer_plan(stamp(0), plan_for(0)) is False
    assert gate.offer(stamp(0), volts(0), now(0), 0.0, plan_for(0))
