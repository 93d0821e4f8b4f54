"""
The stamped step protocol, offline: StepBook, CommandGate, ControlLoop and ObserverLoop.

No ROS and no real time: a fake network delivers the messages of the loop one by one to the
nodes' own step objects, with a fake clock. Whatever it does to them (duplicates, late
copies, reordering, lost commands and the plant's re-sends), the commands must be those of an
undisturbed twin run (``piezo_sim.offline.runner.simulate`` on the same scenario), bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import random

import numpy as np
from piezo_force_control.estimation.observer import EstimateTerms
from piezo_force_control.loop.control_loop import ControlLoop
from piezo_force_control.loop.observer_loop import MAX_BRIDGED_PERIODS, ObserverLoop
from piezo_force_control.loop.protocol import Arrival, CommandGate, StepBook
from piezo_force_control.model import Measurement
from piezo_force_control.resources import config_path
from piezo_sim.offline.runner import ideal_sensors, load_system_params, simulate, System
import pytest

IDEAL = [ideal_sensors()]
"""The paper's ideal sensors: these tests are about the protocol, not the state estimator."""

NS = 1_000_000_000

# -- StepBook and CommandGate ---------------------------------------------------------------


def test_step_book_files_each_input_once_per_step_by_stamp():
    book = StepBook(('force', 'state'))
    assert book.put('state', 200, 's2') is Arrival.NEW  # reordered: state first
    assert book.complete() is None
    assert book.put('state', 200, 'other') is Arrival.DUPLICATE
    assert book.put('force', 100, 'f1') is Arrival.NEW  # an older step, incomplete
    assert book.put('force', 200, 'f2') is Arrival.NEW
    assert book.complete() == 200
    assert book.pending(200) == {'force': 'f2', 'state': 's2'}  # the first copy is kept
    assert book.take(200) == {'force': 'f2', 'state': 's2'}
    assert book.answered == 200 and book.pending(100) == {}  # the older step is dropped
    assert book.put('force', 200, 'again') is Arrival.ANSWERED  # a re-sent step
    assert book.put('state', 100, 'old') is Arrival.LATE
    assert book.complete() is None
    assert (book.counts.duplicate, book.counts.answered, book.counts.late) == (1, 1, 1)
    book.reset()
    assert book.answered is None and book.put('force', 100, 'f1') is Arrival.NEW


def test_step_book_answers_the_newest_complete_step():
    book = StepBook(('force',))
    for stamp in (300, 100, 200):
        book.put('force', stamp, stamp)
    assert book.complete() == 300
    assert book.take(300) == {'force': 300}
    assert book.complete() is None and book.take(400) == {}  # nothing in: an empty step


def test_command_gate_applies_only_the_awaited_command_once():
    gate = CommandGate()
    assert not gate.offer(0)  # nothing sent yet
    gate.expect(100)
    assert not gate.offer(200)  # a step never sent
    assert gate.offer(100)
    assert not gate.offer(100)  # a duplicate, or the answer to a re-send
    gate.expect(200)
    assert not gate.offer(100)
    assert not gate.offer(50)
    assert gate.offer(200) and gate.expected is None and gate.answered == 200
    assert (gate.counts.answered, gate.counts.late, gate.foreign) == (2, 1, 2)


# -- a closed loop over a fake network --------------------------------------------------------

TYPES = (('controller', 'force'), ('controller', 'joint_states'),
         ('controller', 'estimate_terms'), ('observer', 'force'),
         ('observer', 'joint_states'), ('observer', 'command'), ('plant', 'command'))
"""Every per-step message type: (receiver, topic)."""


@dataclass
class Message:
    """One message in flight: receiver, topic, step stamp (ns), content."""

    to: str
    topic: str
    stamp: int
    value: tuple


@dataclass
class Faults:
    """What the network does to the messages of the types in ``types``."""

    types: tuple = ()
    duplicate: float = 0.0   # deliver a copy again later (maybe after its step was answered)
    late: float = 0.0        # deliver a copy again 1..3 plant steps later
    reorder: float = 0.0     # deliver it behind messages sent after it
    lose: float = 0.0        # the receiver never gets it
    resend: float = 0.0      # the plant re-sends its waiting step (resend_timeout fired)
    seed: int = 0


class Rig:
    """
    The plant and the nodes' two loops, wired through an in-flight list of messages.

    The plant publishes its sample (force and joint_states to both loops) and waits, through a
    :class:`CommandGate`, for the command of that step; it re-sends the step when nothing is
    in flight any more and the command did not come (a lost command). The controller's
    commands go to the plant and the observer, the observer's terms to the controller. The
    wall clock of the controller advances 1 us per delivery.
    """

    def __init__(self, scenario='disturbance_20hz', mode='proposed', faults=Faults(),
                 overrides=None):
        self.system = System.from_params(load_system_params(scenario, mode, IDEAL,
                                                            overrides=overrides))
        self.plant = self.system.plant
        self.ctl = self.system.control_loop
        self.obs = self.system.observer_loop
        self.period_ns = int(round(self.system.period * 1e9))
        self.gate = CommandGate()
        self.faults = faults
        self.rng = random.Random(faults.seed)
        self.now = 0.0
        self.inflight: list[Message] = []
        self.later: list[tuple[int, Message]] = []
        self.rows: list[tuple[float, ...]] = []
        self.answers: dict[int, list] = {}
        self.sent_terms: dict[int, list] = {}
        self.resends = 0
        self.injected = 0
        self.hooks = {}  # step -> callable(rig) before the plant publishes that step
        self.corrupt = None  # callable(message) -> message, before delivery
        self.before = None   # callable(rig, message) before its delivery
        self.after = None    # callable(rig, message) after its delivery

    # the plant

    def publish_sample(self):
        """Publish the plant's current sample stamped with its step."""
        sample = self._sample
        stamp = self.plant.steps * self.period_ns
        for to in ('observer', 'controller'):
            self.inflight.append(Message(to, 'force', stamp, (sample.force,)))
            self.inflight.append(Message(to, 'joint_states', stamp,
                                         (sample.measured_position, sample.measured_velocity)))

    def _next_step(self):
        k = self.plant.steps
        if k in self.hooks:
            self.hooks[k](self)
        self._sample = self.plant.sample()
        self.gate.expect(k * self.period_ns)
        self.publish_sample()
        for due, message in [item for item in self.later if item[0] <= k]:
            self.later.remove((due, message))
            self.inflight.append(message)

    def run(self, steps):
        """Run ``steps`` plant steps; return the applied (voltage, effort, estimate) rows."""
        self._next_step()
        while len(self.rows) < steps:
            faults = self.faults
            if not self.inflight:
                self.resends += 1  # the command is overdue: the plant sends its step again
                self.publish_sample()
                continue
            if faults.resend and self.rng.random() < faults.resend:
                self.resends += 1
                self.publish_sample()
            if (faults.reorder and len(self.inflight) > 1
                    and self.rng.random() < faults.reorder):
                chosen = [i for i, m in enumerate(self.inflight)
                          if (m.to, m.topic) in faults.types]
                if chosen:
                    # One of them jumps the queue, or (at its head) goes behind later ones.
                    self.injected += 1
                    index = self.rng.choice(chosen)
                    message = self.inflight.pop(index)
                    if index == 0:
                        self.inflight.insert(self.rng.randint(1, len(self.inflight)), message)
                        continue
                    self.inflight.insert(0, message)
            message = self.inflight.pop(0)
            kind = (message.to, message.topic)
            chosen = kind in faults.types
            if chosen and faults.duplicate and self.rng.random() < faults.duplicate:
                self.injected += 1
                self.inflight.insert(self.rng.randint(0, len(self.inflight)), message)
            if chosen and faults.late and self.rng.random() < faults.late:
                self.injected += 1
                self.later.append((self.plant.steps + self.rng.randint(1, 3), message))
            if chosen and faults.lose and self.rng.random() < faults.lose:
                self.injected += 1
                continue
            self.deliver(message)

    def deliver(self, message):
        """Hand one message to its receiver and put what it answers in flight."""
        if self.corrupt is not None:
            message = self.corrupt(message)
        if self.before is not None:
            self.before(self, message)
        self.now += 1e-6
        stamp, value, topic = message.stamp, message.value, message.topic
        if message.to == 'plant':
            if self.gate.offer(stamp):
                voltage, effort, estimate = value
                self.rows.append((stamp, voltage, effort, estimate))
                self.plant.step(voltage)
                if len(self.rows) < self._steps_wanted():
                    self._next_step()
        elif message.to == 'controller':
            if topic == 'force':
                answers = self.ctl.on_force(stamp, value[0], self.now)
            elif topic == 'joint_states':
                answers = self.ctl.on_state(stamp, *value, self.now)
            else:
                answers = self.ctl.on_terms(stamp, value[0], self.now)
            for answer in answers:
                self.answers.setdefault(answer.stamp, []).append(answer)
                content = (answer.command.voltage, answer.command.effort, answer.estimate)
                self.inflight.append(Message('plant', 'command', answer.stamp, content))
                self.inflight.append(Message('observer', 'command', answer.stamp, content))
        else:
            if topic == 'force':
                out = self.obs.on_force(stamp, value[0])
            elif topic == 'joint_states':
                out = self.obs.on_state(stamp, *value)
            else:
                out = self.obs.on_command(stamp, value[1])
            for terms_stamp, terms in out:
                self.sent_terms.setdefault(terms_stamp, []).append(terms)
                self.inflight.append(Message('controller', 'estimate_terms', terms_stamp,
                                             (terms,)))
        if self.after is not None:
            self.after(self, message)

    def _steps_wanted(self):
        return self._wanted

    def go(self, steps):
        """Run ``steps`` steps and return the rows as an array (stamp, V, T, d_hat)."""
        self._wanted = steps
        self.run(steps)
        return np.asarray(self.rows)


def twin(scenario='disturbance_20hz', mode='proposed', steps=400):
    """Return the undisturbed run of the same scenario by the offline runner."""
    system = System.from_params(load_system_params(scenario, mode, IDEAL))
    return simulate(system, steps * system.period)


def assert_same_commands(rows, trace):
    """Assert the applied commands are the twin run's, bit for bit."""
    steps = len(trace)
    assert rows.shape == (steps, 4)
    period_ns = int(round((trace.time[1] - trace.time[0]) * 1e9))
    np.testing.assert_array_equal(rows[:, 0], np.arange(steps) * period_ns)
    np.testing.assert_array_equal(rows[:, 1], trace.voltage, err_msg='voltage')
    np.testing.assert_array_equal(rows[:, 2], trace.effort, err_msg='effort')
    np.testing.assert_array_equal(rows[:, 3], trace.disturbance_estimate, err_msg='d_hat')


STEPS = 400


@pytest.fixture(scope='module')
def reference():
    """Return the twin run: 40 ms of the 20 Hz disturbance scenario, proposed controller."""
    return twin(steps=STEPS)


def test_a_clean_network_gives_the_offline_run(reference):
    rig = Rig()
    assert_same_commands(rig.go(STEPS), reference)
    assert rig.resends == 0 and all(len(a) == 1 for a in rig.answers.values())


@pytest.mark.parametrize('kind', TYPES, ids=['-'.join(t) for t in TYPES])
@pytest.mark.parametrize('fault', ['duplicate', 'late', 'reorder'])
def test_each_message_type_duplicated_late_or_reordered_changes_no_command(
        reference, kind, fault):
    seed = 10 * TYPES.index(kind) + ('duplicate', 'late', 'reorder').index(fault)
    rig = Rig(faults=Faults(types=(kind,), seed=seed, **{fault: 0.3}))
    assert_same_commands(rig.go(STEPS), reference)
    assert rig.injected > 20  # the faults did happen


def test_every_fault_at_once_changes_no_command(reference):
    rig = Rig(faults=Faults(types=TYPES, duplicate=0.1, late=0.1, reorder=0.2,
                            resend=0.02, seed=7))
    assert_same_commands(rig.go(STEPS), reference)
    assert rig.resends > 0 and rig.gate.counts.answered > 0


def test_lost_commands_are_re_sent_and_answered_again_identically(reference):
    rig = Rig(faults=Faults(types=(('plant', 'command'),), lose=0.2, seed=3))
    rows = rig.go(STEPS)
    assert_same_commands(rows, reference)
    assert rig.resends > 10
    again = {stamp: answers for stamp, answers in rig.answers.items() if len(answers) > 1}
    assert len(again) >= 10
    for answers in again.values():
        assert all(a == answers[0] for a in answers)  # the same command each time
    # The observer answered each re-sent step again with the same terms, integrating once.
    assert any(len(t) > 1 for t in rig.sent_terms.values())
    for terms in rig.sent_terms.values():
        assert all(t == terms[0] for t in terms)
    assert rig.obs.book.counts.answered > 0


@pytest.mark.parametrize('lost', [('controller', 'estimate_terms'), ('observer', 'command')])
def test_a_lost_answer_is_recovered_by_the_plant_re_sending_its_step(reference, lost):
    # The terms of step k-1 never reach the controller (a restarted controller subscribed
    # late), or a command never reaches the observer: the loop stalls until the plant re-sends
    # its step, which the observer answers with the terms the controller is waiting for.
    rig = Rig(faults=Faults(types=(lost,), lose=0.1, seed=11))
    assert_same_commands(rig.go(STEPS), reference)
    assert rig.resends > 5


def test_spontaneous_re_sends_while_the_command_is_in_flight(reference):
    rig = Rig(faults=Faults(resend=0.05, seed=5))
    assert_same_commands(rig.go(STEPS), reference)
    assert rig.resends > 20 and rig.gate.counts.answered > 0


# -- the latched controller, the watchdog, non-finite inputs ---------------------------------


def controller_values(**overrides):
    """Return the controller's parameter set of the nominal scenario."""
    values = load_system_params('nominal', 'proposed', IDEAL)['force_controller']
    values.update(overrides)
    return values


def _sample(loop, k, now, force=0.0, position=0.0, velocity=0.0):
    stamp = k * 100_000
    return (loop.on_force(stamp, force, now)
            + loop.on_state(stamp, position, velocity, now))


def test_a_latched_controller_waits_for_its_steps_estimate_unless_it_is_stale():
    values = controller_values()
    loop = ControlLoop(values)
    timeout = values['watchdog_lockstep_timeout']
    safe = values['safe_voltage']
    terms = EstimateTerms(0.0, 0.0)
    assert len(_sample(loop, 0, 1.0)) == 1  # the first step needs no estimate
    assert loop.on_terms(0, terms, 1.0) == []
    assert len(_sample(loop, 1, 1.0)) == 1
    loop.trip('test fault', 1.0)
    assert loop.on_terms(100_000, terms, 2.0) == []
    # Step 2 has its sensors but not yet its estimate (terms of step 1 came; of 2 not needed).
    [answer] = _sample(loop, 2, 3.0)
    assert answer.stamp == 200_000 and answer.command.voltage == safe
    # Step 3: the estimate from step 2 is on its way: the safe answer waits for it.
    assert _sample(loop, 3, 3.5) == []
    assert loop.on_tick(2.0 + timeout) == []  # the estimate is exactly timeout old: fresh
    [answer] = loop.on_terms(200_000, terms, 4.0)
    assert answer.stamp == 300_000 and answer.command.voltage == safe
    # Step 4: the observer is dead; once its last estimate is older than the timeout, the
    # safe answer goes out without it (the sensors of the step are fresh).
    assert _sample(loop, 4, 5.0) == []
    assert loop.on_tick(4.0 + timeout) == []
    [answer] = loop.on_tick(4.0 + timeout + 1e-6)
    assert answer.stamp == 400_000 and answer.command.voltage == safe
    # A later sample is answered at once while the estimate stays stale.
    [answer] = _sample(loop, 5, 6.5)
    assert answer.stamp == 500_000 and answer.command.voltage == safe


def test_a_dead_observer_trips_the_watchdog_and_the_waiting_step_is_answered_safe():
    values = controller_values()
    loop = ControlLoop(values)
    timeout = values['watchdog_lockstep_timeout']
    assert len(_sample(loop, 0, 1.0)) == 1
    loop.on_terms(0, EstimateTerms(0.0, 0.0), 1.0)
    assert len(_sample(loop, 1, 1.5)) == 1
    assert _sample(loop, 2, 1.5) == []  # waiting for the terms of step 1
    assert loop.on_tick(1.0 + timeout) == [] and not loop.safety.latched
    [answer] = loop.on_tick(1.0 + timeout + 1e-6)
    assert loop.safety.latched and 'stale disturbance' in loop.safety.reason
    assert answer.stamp == 200_000 and answer.command.voltage == values['safe_voltage']


INPUTS = ('force', 'position', 'velocity', 'offset', 'velocity_gain')


def _nan_run(name, nan, fault=150, reset=250, steps=900):
    """
    Run the nominal loop with ``name`` NaN at step ``fault`` (``nan``) or a twin fault.

    With ``nan`` the input arrives non-finite once (the sensors to both loops, as the plant
    sends them); without, the controller gets the clean value and is tripped just before it
    would have arrived: the twin. A reset is tried right after the NaN (refused) and at
    step ``reset`` (accepted). Returns the rows and the rig.
    """
    rig = Rig('nominal', 'proposed')
    stamp = fault * rig.period_ns
    terms_stamp = stamp - rig.period_ns  # the terms that step ``fault`` uses
    refused = []
    target = {'force': ('force', stamp), 'position': ('joint_states', stamp),
              'velocity': ('joint_states', stamp), 'offset': ('estimate_terms', terms_stamp),
              'velocity_gain': ('estimate_terms', terms_stamp)}.get(name)

    def hit(message):
        return target is not None and (message.topic, message.stamp) == target

    def corrupt(message):
        if not hit(message) or (message.to == 'controller' and not nan):
            return message
        value = list(message.value)
        if name == 'force':
            value[0] = math.nan
        elif name in ('position', 'velocity'):
            value[name == 'velocity'] = math.nan
        else:
            terms = value[0]
            value[0] = EstimateTerms(math.nan if name == 'offset' else terms.offset,
                                     math.nan if name == 'velocity_gain'
                                     else terms.velocity_gain)
        return Message(message.to, message.topic, message.stamp, tuple(value))

    def before(rig, message):
        if not nan and message.to == 'controller' and hit(message):
            rig.ctl.trip('twin fault', rig.now)

    def after(rig, message):
        if nan and message.to == 'controller' and hit(message) and not refused:
            refused.append(rig.ctl.reset_fault(rig.now))

    def at_reset(rig):
        assert rig.ctl.reset_fault(rig.now)[0], rig.ctl.safety.conditions(rig.now)

    rig.corrupt, rig.before, rig.after = corrupt, before, after
    rig.hooks = {reset: at_reset}
    rows = rig.go(steps)
    return rows, rig, refused


@pytest.mark.parametrize('name', INPUTS)
def test_a_nan_on_each_input_latches_until_a_finite_value_then_control_resumes(name):
    values = controller_values()
    safe = values['safe_voltage']
    fault, reset, steps = 150, 250, 900
    rows, rig, refused = _nan_run(name, True, fault, reset, steps)
    twin_rows, twin_rig, _ = _nan_run(name, False, fault, reset, steps)
    # Latched at once: the step that got the NaN is answered with the safe voltage ...
    np.testing.assert_array_equal(rows[fault:reset, 1], np.full(reset - fault, safe))
    assert rows[fault - 1, 1] != safe and (rows[reset:, 1] != safe).any()
    assert rig.ctl.safety.faults == 1 and not rig.ctl.safety.latched
    # ... a reset is refused while the latest value is the NaN ...
    [(ok, message)] = refused
    label = {'offset': 'disturbance', 'velocity_gain': 'disturbance'}.get(name, name)
    assert not ok and f'non-finite {label}' in message
    # ... and the NaN was never used: the run is that of a controller tripped at that step.
    np.testing.assert_array_equal(rows, twin_rows)
    assert twin_rig.ctl.safety.faults == 1
    # Control after the reset: the force settles on the setpoint again (2 % band).
    setpoint = values['force_setpoint']
    assert abs(rig.plant.sample().contact_force - setpoint) < 0.02 * setpoint


@pytest.mark.parametrize('value', [math.nan, math.inf], ids=['nan', 'inf'])
def test_a_non_finite_setpoint_message_is_ignored_with_a_warning(value):
    """The setpoint in use holds: the run equals its twin without the message, no fault."""
    twin_rows = Rig('nominal', 'proposed').go(400)
    rig = Rig('nominal', 'proposed')
    notes = []

    def at_fault(rig):
        rig.ctl.on_setpoint(value, rig.now)
        notes.extend(rig.ctl.notes)

    rig.hooks = {150: at_fault}
    rows = rig.go(400)
    np.testing.assert_array_equal(rows, twin_rows)
    assert rig.ctl.safety.faults == 0
    assert notes == [f'force_setpoint message {value!r} ignored: not finite (holding 0.05 N)']


# -- the observer: holding and bridging ------------------------------------------------------


@pytest.fixture(scope='module')
def observer_inputs():
    """Return the observer's parameters and 120 ms of the 20 Hz disturbance run (a twin)."""
    values = load_system_params('disturbance_20hz', 'proposed', IDEAL)['disturbance_observer']
    trace = twin(steps=1200)
    return values, trace


def derived_terms(values, samples, efforts):
    """Eq. 33 by forward Euler, written out: the terms (z1, L m) after each sample."""
    m, c, k = (values['model.mass'], values['model.damping'], values['model.stiffness'])
    gain, dt = values['observer_gain'], 1.0 / values['control_rate']
    z1 = -gain * m * samples[0].velocity
    out = []
    for sample, effort in zip(samples, efforts):
        drive = (c * sample.velocity + k * sample.position - effort + sample.force
                 - gain * m * sample.velocity)
        z1 = z1 + dt * gain * (drive - z1)
        out.append((z1, gain * m))
    return np.asarray(out)


def feed(loop, samples, efforts, period_ns):
    """Feed an ObserverLoop step by step; return its terms (offset, gain) of each step."""
    out = []
    for k, (sample, effort) in enumerate(zip(samples, efforts)):
        stamp = k * period_ns
        assert loop.on_force(stamp, sample.force) == []
        assert loop.on_state(stamp, sample.position, sample.velocity) == []
        [(answered, terms)] = loop.on_command(stamp, effort)
        assert answered == stamp
        out.append((terms.offset, terms.velocity_gain))
    return np.asarray(out)


def test_with_a_delay_and_effort_reports_the_observer_answers_the_sample_alone(observer_inputs):
    """
    Real time, D = 1: the stage's report names the effort over [k, k+1] (T_{k-1}).

    So the observer answers sample k without the command T_k, and its terms are those of a
    twin that waits for each command and delays it itself (no reports): the same efforts act
    over the same periods.
    """
    values, trace = observer_inputs
    values = dict(values, lockstep=False, transport_delay=1, observer_form='zoh')
    period_ns = int(round(1e9 / values['control_rate']))
    early, twin_loop = ObserverLoop(values), ObserverLoop(values)
    efforts = list(trace.effort)
    got, expected = [], []
    for k, (x, v, f) in enumerate(zip(trace.position, trace.velocity, trace.force)):
        stamp = k * period_ns
        applied = efforts[max(k - 1, 0)]  # the gate applies the answer to sample k - 1
        assert early.on_force(stamp, f) == []
        [(answered, terms)] = early.on_state(stamp, x, v, applied)
        assert answered == stamp
        assert early.on_command(stamp, efforts[k]) == []  # not needed, not answered again
        got.append((terms.offset, terms.velocity_gain))
        twin_loop.on_force(stamp, f)
        twin_loop.on_state(stamp, x, v)
        [(_, terms)] = twin_loop.on_command(stamp, efforts[k])
        expected.append((terms.offset, terms.velocity_gain))
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize('name', ['force', 'position', 'velocity', 'effort'])
@pytest.mark.parametrize('gap', [1, 7, MAX_BRIDGED_PERIODS + 1])
def test_the_observer_holds_on_a_non_finite_input_and_bridges_the_gap(
        observer_inputs, name, gap):
    values, trace = observer_inputs
    period_ns = int(round(1e9 / values['control_rate']))
    samples = [Measurement(x, v, f)
               for x, v, f in zip(trace.position, trace.velocity, trace.force)]
    efforts = list(trace.effort)
    start = 60
    gap_steps = range(start, start + gap)
    bad_samples, bad_efforts = list(samples), list(efforts)
    for k in gap_steps:
        if name == 'effort':
            bad_efforts[k] = math.nan
        else:
            sample = samples[k]
            bad_samples[k] = Measurement(
                math.nan if name == 'position' else sample.position,
                math.inf if name == 'velocity' else sample.velocity,
                -math.nan if name == 'force' else sample.force)
    loop = ObserverLoop(values)
    got = feed(loop, bad_samples, bad_efforts, period_ns)
    clean = derived_terms(values, samples, efforts)
    last = samples[start - 1]
    held_estimate = clean[start - 2][0] + clean[start - 2][1] * last.velocity
    # Before the gap: the undisturbed observer.
    np.testing.assert_allclose(got[:start], clean[:start], rtol=1e-12, atol=1e-18)
    # In the gap: the estimate of the last good sample, held (velocity gain 0).
    np.testing.assert_allclose(got[gap_steps.start:gap_steps.stop],
                               np.tile([held_estimate, 0.0], (gap, 1)), rtol=1e-12, atol=1e-18)
    assert loop.held_total == gap and loop.health.held_inputs == {name}
    # After it: the last good sample held over the gap with the efforts applied, one Euler
    # step per period (NaN efforts replaced by the last finite one).
    bridged_samples, bridged_efforts = list(samples), list(efforts)
    for k in gap_steps:
        bridged_samples[k] = last
        if name == 'effort':
            bridged_efforts[k] = efforts[start - 1]
    if gap > MAX_BRIDGED_PERIODS:
        # Too long to bridge: the state goes on from the last good sample.
        expected = derived_terms(values, samples[:start] + samples[start + gap:],
                                 efforts[:start] + efforts[start + gap:])[start:]
    else:
        expected = derived_terms(values, bridged_samples, bridged_efforts)[start + gap:]
    np.testing.assert_allclose(got[start + gap:], expected, rtol=1e-10, atol=1e-15)
    if gap <= MAX_BRIDGED_PERIODS:
        # The same, bit for bit, as a twin observer that got the held sample each period.
        twin_loop = ObserverLoop(values)
        np.testing.assert_array_equal(
            got[start + gap:],
            feed(twin_loop, bridged_samples, bridged_efforts, period_ns)[start + gap:])


# -- real time: the watchdog judges whether new samples keep arriving ----------------------

EPOCH_NS = 1_700_000_000 * NS
"""Stamps on the system clock, as a real-time plant stamps its samples."""
LATENCY = 0.5e-3


def realtime_system():
    """Return the real-time system (``config/realtime.yaml``: 1 kHz, no lockstep)."""
    values = load_system_params(files=[config_path('realtime.yaml'), *IDEAL])
    assert values['force_controller']['control_rate'] == 1000.0
    return System.from_params(values), values['force_controller']


def test_the_real_time_params_files_load_as_they_are():
    load_system_params(files=[config_path('realtime.yaml')])


def run_realtime(system, steps, first=0, frozen_from=None):
    """
    Run the real-time loop with every message arriving ``LATENCY`` after its stamp.

    From step ``frozen_from`` on, the plant's samples keep coming but all carry the stamp of
    that step. The watchdog is checked every period, half a period after each sample arrives
    (the node's timer is not in phase with the samples). As in real time, the answer to sample k
    is applied from the next tick on (one period of transport delay, ``realtime.yaml``'s
    ``transport_delay``). Returns the answers and the steps at which a tick found the fault
    latched.
    """
    plant, ctl, obs = system.plant, system.control_loop, system.observer_loop
    period_ns = int(round(system.period * 1e9))
    answers, latched_at = [], []
    held = plant.voltage
    for k in range(first, first + steps):
        stamp = EPOCH_NS + (k if frozen_from is None else min(k, frozen_from)) * period_ns
        now = (EPOCH_NS + k * period_ns) * 1e-9 + LATENCY
        sample = plant.sample()
        obs.on_force(stamp, sample.force)
        obs.on_state(stamp, sample.position, sample.velocity)
        step = ctl.on_force(stamp, sample.force, now)
        step += ctl.on_state(stamp, sample.position, sample.velocity, now)
        for answer in step:
            for terms_stamp, terms in obs.on_command(answer.stamp, answer.command.effort):
                step += ctl.on_terms(terms_stamp, terms, now)
        answers += step
        plant.step(held)  # the newest command that had arrived when the period began
        if step:
            held = step[-1].command.voltage
        answers += ctl.on_tick(now + 0.5 * system.period)
        if ctl.safety.latched:
            latched_at.append(k)
    return answers, latched_at


@pytest.mark.slow
def test_real_time_loop_with_constant_latency_never_trips_in_60_s():
    system, values = realtime_system()
    steps = int(60 * values['control_rate'])
    answers, latched_at = run_realtime(system, steps)
    assert latched_at == [] and system.control_loop.safety.faults == 0
    period_ns = int(round(system.period * 1e9))
    assert [a.stamp for a in answers] == [EPOCH_NS + k * period_ns for k in range(steps)]
    setpoint = values['force_setpoint']
    assert abs(system.plant.sample().contact_force - setpoint) < 0.02 * setpoint


@pytest.mark.parametrize('frozen', [True, False], ids=['frozen-stamps', 'silent'])
def test_real_time_loop_trips_the_watchdog_timeout_after_new_samples_stop(frozen):
    # The rule (watchdog.Watchdog): stale when no value with a newer stamp has been received for
    # longer than T = max(watchdog_periods / control_rate, watchdog_min_time). Samples that
    # keep coming with a frozen stamp are not new, so both cases stop at the same instant.
    system, values = realtime_system()
    ctl = system.control_loop
    _, latched_at = run_realtime(system, 500)
    assert latched_at == []
    stop = 499  # the last new sample, received at now_stop
    rate = values['control_rate']
    limit = max(values['watchdog_periods'] / rate, values['watchdog_min_time'])  # T (s)
    periods = round(limit * rate)
    assert periods == pytest.approx(limit * rate)  # T is a whole number of periods here
    last = 500 + periods + 100
    if frozen:
        _, latched_at = run_realtime(system, last - 499, first=500, frozen_from=stop)
    else:
        period_ns = int(round(system.period * 1e9))
        latched_at = []
        for k in range(500, last + 1):
            now = (EPOCH_NS + k * period_ns) * 1e-9 + LATENCY + 0.5 * system.period
            answers = ctl.on_tick(now)
            if ctl.safety.latched:
                latched_at.append(k)
                if len(latched_at) == 1:
                    [answer] = answers
                    assert answer.command.voltage == values['safe_voltage']
    # The tick after sample k is (k - stop + 1/2) periods after now_stop: stale from the
    # first k with k - stop + 1/2 > periods, k = stop + periods; latched from then on.
    assert latched_at[0] == stop + periods and latched_at[-1] == last
    assert ctl.safety.reason.startswith(('stale force', 'stale position', 'stale disturbance'))
    assert f'(watchdog {limit * 1e3:.3g} ms)' in ctl.safety.reason


def test_real_time_late_terms_give_the_estimate_at_their_own_next_sample():
    # Terms stamped t_j are d_hat[j+1] = offset + gain v[j+1]: affine in the velocity of the
    # sample after j only. When the terms of the step before are late, the controller holds
    # that value (ideal sensors: v_hat is the measured velocity), never offset + gain v[k].
    _, values = realtime_system()
    loop = ControlLoop(values)
    period_ns = int(round(1e9 / values['control_rate']))
    stamps = [EPOCH_NS + k * period_ns for k in range(4)]
    velocities = [0.0, 1e-4, 3e-4, 6e-4]  # m/s: distinct, so a wrong pick shows
    terms = [EstimateTerms(1e-3 * (k + 1), 2.0 + k) for k in range(4)]  # N, N s/m

    def sample(k, deliver_terms):
        now = stamps[k] * 1e-9 + LATENCY
        answers = loop.on_force(stamps[k], 0.0, now)
        answers += loop.on_state(stamps[k], 2e-5, velocities[k], now)
        if deliver_terms:
            loop.on_terms(stamps[k], terms[k], now)
        return answers[-1].estimate

    sample(0, True)
    assert sample(1, False) == terms[0].at(velocities[1])  # on time: the exact estimate
    held = sample(2, True)  # the terms stamped t_1 never came
    assert held == terms[0].at(velocities[1]) != terms[0].at(velocities[2])
    assert sample(3, True) == terms[2].at(velocities[3])  # on time again
