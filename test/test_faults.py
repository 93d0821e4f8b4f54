"""
Faults injected into the real ``force_controller`` and ``disturbance_observer`` processes.

For the input faults the test process plays the plant (the simulator's ``PiezoPlant``, run
here) and, for the controller alone, the observer (an ``ObserverLoop``). Every stamped message
the controller process gets is fed, with the same stamp and value, to a mirror
``ControlLoop`` (the offline core, on a simulated clock), which predicts every command: each
answer the process sends for a step must be bit for bit the mirror's answer for that step
(voltage, effort and d_hat). So "normal control again" means: what the core does after a
reset. The restart and the physical force spike run the three real nodes. Every test checks:
no voltage outside the amplifier range or non-finite, no force above ``force_limit`` plus what
the stage does in one period, a diagnostic with the reason, and control after reset. Nothing is
asserted after a fixed sleep: the tests wait for the command stamped with a step, a
diagnostic or a service answer; timeouts only bound a failure.
"""

import collections
import contextlib
import math
from pathlib import Path
import re
import subprocess
import time

import numpy as np
from piezo_force_control import params
from piezo_force_control.estimation.observer import EstimateTerms
from piezo_force_control.loop.control_loop import ControlLoop
from piezo_force_control.loop.observer_loop import ObserverLoop
from piezo_force_control.resources import config_path
from piezo_sim.bringup import processes
from piezo_sim.offline.runner import ideal_sensors, params_files, run_scenario
from piezo_sim.plant.config import config_from_params
from piezo_sim.plant.simulator import PiezoPlant
import pytest

pytest.importorskip('rclpy')
from rclpy.parameter import Parameter  # noqa: E402, I100
from ros_helpers import Probe  # noqa: E402

pytestmark = pytest.mark.ros

VMIN, VMAX = -20.0, 120.0
SAFE = -20.0
F_D = params.defaults(params.NODE_CONTROLLER)['force_setpoint']  # N, the default setpoint
CONTROLLER = params.NODE_CONTROLLER
OBSERVER = params.NODE_OBSERVER
LOCKSTEP_TIMEOUT = 1.0  # s wall: watchdog_lockstep_timeout of the controller under test
# (above the process stalls that other work on a loaded 2-core machine causes: up to 0.5 s seen)
ANSWER_TIMEOUT = 20.0  # s: bounds a missing answer only (a normal one takes milliseconds)
WATCHDOG_ANSWER_TIMEOUT = LOCKSTEP_TIMEOUT + ANSWER_TIMEOUT
STALE = re.compile(r'stale (\w+): no new finite value for ([0-9.e+-]+) ms')
STATE_MESSAGES = ('estimate_terms', 'joint_states', 'force')
"""One step as the full loop sends it: the terms of the step before, then the sample."""


def _start(node, files, extra, log):
    out = open(log, 'w', encoding='utf-8')
    proc = subprocess.Popen(processes.node_command(node, files, extra), stdout=out,
                            stderr=subprocess.STDOUT)
    out.close()
    return proc


def _warm_up(rig, answer, stamp, messages):
    """
    Send the first step's ``messages`` [(stamp, value, name)] again until it is answered.

    A writer can see a new reader matched before that reader accepts its data (on a loaded
    machine for seconds): a first message may be lost. A step sent again is taken once (a
    duplicate is ignored, a re-sent step answered again with the same answer), so this
    changes nothing the mirror, fed once, predicts.
    """
    deadline = time.monotonic() + ANSWER_TIMEOUT
    while not rig.answers(answer, stamp):
        assert time.monotonic() < deadline, f'the first step {stamp} was never answered'
        time.sleep(0.5)
        for message_stamp, value, name in messages:
            rig.publish(name, value, message_stamp)


def _stale_ages(message):
    """Return {input: age (ms)} of the ``stale`` reasons in a diagnostic message."""
    return {name: float(age) for name, age in STALE.findall(message)}


def _as_tuple(answer):
    return (answer.command.voltage, answer.command.effort, answer.estimate)


# ---------------------------------------------------------------------------------------------
# The controller alone, in lockstep: the test plays the plant and the observer
# ---------------------------------------------------------------------------------------------

class Loop:
    """
    One lockstep step at a time against the controller process, checked by a mirror.

    The mirror is a :class:`ControlLoop` built from the same parameter set; every message sent
    to the process goes to it too (same stamp, same value, in the order sent) with a
    simulated clock that advances a microsecond per message, so its watchdog never fires
    unless a test moves the clock past the timeout as the process's wall clock passes it.
    ``expected[stamp]`` lists the mirror's answers of each step.
    """

    def __init__(self, rig, values):
        self.rig = rig
        self.values = values
        self.controller_values = dict(values[CONTROLLER])
        self.period = 1.0 / self.controller_values['control_rate']
        self.period_ns = int(round(1e9 * self.period))
        self.mirror = ControlLoop(self.controller_values)
        self.observer = ObserverLoop(values[OBSERVER])
        self.now = 0.0  # s, the mirror's clock
        self.expected = {}
        self.history = []  # per step: {name: (stamp, value)} as sent
        self.terms = None  # (stamp, (offset, gain)) the next step sends first
        self.k = 0
        self.restart_plant()

    def restart_plant(self):
        """Take a fresh stage (retracted, out of contact); stamps and the observer go on."""
        self.plant = PiezoPlant(config_from_params(self.values[params.NODE_PLANT]))
        self.forces = []
        self.voltages = []

    # -- the mirror ------------------------------------------------------------------------

    def clock(self, dt=1e-6):
        """Advance the mirror's clock by ``dt`` (s) and return it."""
        self.now += dt
        return self.now

    def take(self, answers):
        """File the mirror's answers."""
        for answer in answers:
            self.expected.setdefault(answer.stamp, []).append(_as_tuple(answer))

    def send(self, name, stamp, value):
        """Publish one stamped message to the process and feed it to the mirror."""
        self.rig.publish(name, value, stamp)
        now = self.clock()
        if name == 'force':
            self.take(self.mirror.on_force(stamp, value, now))
        elif name == 'joint_states':
            self.take(self.mirror.on_state(stamp, value[0], value[1], now))
        else:
            self.take(self.mirror.on_terms(stamp, EstimateTerms(*value), now))

    def setpoint(self, value):
        """Publish a ``force_setpoint`` message and feed it to the mirror."""
        self.rig.publish('force_setpoint', value)
        self.take(self.mirror.on_setpoint(value, self.clock()))

    def watchdog(self):
        """Move the mirror's clock past the watchdog timeout, as the process's wall clock."""
        self.take(self.mirror.on_tick(self.clock(LOCKSTEP_TIMEOUT * 1.5)))

    def reset(self):
        """Call ``reset_fault`` on the process and the mirror; they must agree."""
        ok, message = self.rig.reset()
        mirror_ok, mirror_message = self.mirror.reset_fault(self.clock())
        assert ok == mirror_ok, (message, mirror_message)
        return ok, message

    def check(self):
        """Every command the process sent so far is the mirror's answer to its step."""
        for stamp, value in self.rig.records('command'):
            assert stamp in self.expected, f'the process answered step {stamp}, the core not'
            assert value == self.expected[stamp][0], (stamp, value, self.expected[stamp])

    # -- one step --------------------------------------------------------------------------

    def step(self, expect='control', inject=None, skip=(), order=STATE_MESSAGES, tick=False):
        """
        Publish one step, check its answer against the mirror, advance stage and observer.

        ``inject`` overrides published values (``force``, ``position``, ``velocity``,
        ``estimate_terms``), ``skip`` leaves messages out; ``order`` is the sequence of
        messages sent: names of this step's messages, repeats allowed (duplicates), and
        ``(name, n)`` for the message of the step ``n`` before (a delayed or re-sent one).
        ``tick``: the answer needs the watchdog (a missing input). ``expect`` 'safe' checks
        the safe voltage, 'control' that the mirror is not latched.
        """
        sample = self.plant.sample()
        stamp = self.k * self.period_ns
        inject = inject or {}
        force = inject.get('force', sample.force)
        state = (inject.get('position', sample.position), inject.get('velocity', sample.velocity))
        current = {'force': (stamp, force), 'joint_states': (stamp, state)}
        if self.terms is not None:
            terms_stamp, terms = self.terms
            current['estimate_terms'] = (terms_stamp, inject.get('estimate_terms', terms))
        self.history.append(current)
        for entry in order:
            name, back = (entry, 0) if isinstance(entry, str) else entry
            message = self.history[-1 - back].get(name)
            if message is not None and not (back == 0 and name in skip):
                self.send(name, *message)
        if tick:
            self.watchdog()
        if self.k == 0:  # the very first step: sent again until the reader side has matched
            first = [current[n] + (n,) for n in order if n in current]
            _warm_up(self.rig, 'command', stamp, first)
        got = self.rig.wait_stamped('command', stamp, WATCHDOG_ANSWER_TIMEOUT if tick
                                    else ANSWER_TIMEOUT)[0]
        assert stamp in self.expected, f'the core did not answer step {self.k}'
        assert got == self.expected[stamp][0], (self.k, got, self.expected[stamp])
        voltage, effort, _ = got
        assert math.isfinite(voltage) and math.isfinite(effort)
        assert VMIN <= voltage <= VMAX
        if expect == 'safe':
            assert voltage == self.controller_values['safe_voltage'], (self.k, voltage)
        else:
            assert not self.mirror.safety.latched, self.k
        # The observer gets the sample as the plant sent it and the command that answered it;
        # its terms of d_hat[k+1] go first in the next step.
        self.observer.on_force(stamp, force)
        self.observer.on_state(stamp, *state)
        for terms_stamp, terms in self.observer.on_command(stamp, effort):
            self.terms = (terms_stamp, (terms.offset, terms.velocity_gain))
        self.plant.step(voltage)
        self.forces.append(sample.contact_force)
        self.voltages.append(voltage)
        self.k += 1
        return voltage

    def resend(self):
        """Send the step answered last again (as the plant does): the same answer, once more."""
        stamp = (self.k - 1) * self.period_ns
        count = len(self.rig.answers('command', stamp))
        for name in STATE_MESSAGES:
            message = self.history[-1].get(name)
            if message is not None:
                self.send(name, *message)
        got = self.rig.wait_stamped('command', stamp, ANSWER_TIMEOUT, count + 1)
        assert got[count] == got[0] == self.expected[stamp][-1], (got, self.expected[stamp])

    def run(self, steps, expect='control', orders=(STATE_MESSAGES,)):
        for i in range(steps):
            self.step(expect, order=orders[i % len(orders)])

    def recover(self):
        """After a trip: one safe step, a reset that succeeds, control back on the setpoint."""
        self.step('safe')
        assert self.reset()[0]
        self.run(200)
        assert self.forces[-1] == pytest.approx(F_D, rel=2e-2)

    def begin(self):
        """
        Start a test from a known state: whatever the controller did before, latch it.

        A force far above the limit latches the fault (or finds it latched), which resets the
        controller and the mirror alike; the reset is refused while that force is the latest
        value, and accepted after one normal sample.
        """
        self.restart_plant()
        self.step('safe', inject={'force': 10.0})
        ok, message = self.reset()
        assert not ok and 'above force_limit' in message, message
        self.step('safe')
        ok, message = self.reset()
        assert ok, message

    def apply(self, changes):
        """Mirror an accepted parameter change (as the node's parameter binding does)."""
        self.controller_values.update(changes)
        self.controller_values = params.validate(CONTROLLER, self.controller_values)
        self.mirror.apply_params(self.controller_values, set(changes))


def _settle(rig, timeout, what, publisher):
    """
    Wait until the rig and the node see each other (both sides).

    A first message can still be lost while the reader side accepts the match: every rig
    sends its first step with :func:`_warm_up`, which sends it again until it is answered.
    """
    rig.wait(lambda: all(rig.pub[n].get_subscription_count() for n in rig.pub)
             and rig.node.count_publishers(publisher), timeout, what)


@contextlib.contextmanager
def _controller_alone(directory, setpoint=False):
    """
    Start the controller alone (lockstep) and yield a :class:`Loop` playing plant and observer.

    ``setpoint``: the rig also publishes ``force_setpoint``. On the way out: every command
    checked against the mirror, exit code 0 and no traceback in the log.
    """
    log = directory / 'force_controller.log'
    files = params_files('nominal', [ideal_sensors()])  # the paper's: x' measured
    extra = ['use_sim_time:=false', f'watchdog_lockstep_timeout:={LOCKSTEP_TIMEOUT!r}']
    proc = _start(CONTROLLER, files, extra, log)
    rig = Probe(publish=('joint_states', 'estimate_terms', 'force')
                + (('force_setpoint',) if setpoint else ()), record=('command',))
    try:
        _settle(rig, 30.0, 'the controller', 'command')
        values = {node: params.load_params(node, files, {'watchdog_lockstep_timeout':
                                                         LOCKSTEP_TIMEOUT}
                                           if node == CONTROLLER else None)
                  for node in (params.NODE_PLANT, OBSERVER, CONTROLLER)}
        loop = Loop(rig, values)
        yield loop
        loop.check()
    finally:
        rig.close()
        codes = processes.stop({CONTROLLER: proc})
        text = Path(log).read_text()
        assert codes[CONTROLLER] == 0, text
        assert 'Traceback' not in text, text


@pytest.fixture(scope='class')
def loop(tmp_path_factory):
    """Start one controller process for the class; the test is its plant and observer."""
    with _controller_alone(tmp_path_factory.mktemp('controller'), setpoint=True) as loop:
        yield loop


SAFETY = f'{CONTROLLER}: safety'
BAD_VALUES = [
    ('desired_mass', -0.01), ('desired_mass', 0.0), ('desired_mass', math.nan),
    ('desired_damping', math.inf), ('boundary_layer', 0.0), ('sliding_gain', -1.0),
    ('switching_gain', math.nan), ('pi.integral_gain', -5.0), ('pi.proportional_gain', -1.0),
    ('force_limit', 0.04), ('force_limit', math.nan), ('safe_voltage', 200.0),
    ('safe_voltage', -math.inf), ('watchdog_periods', 0), ('slew_rate', -1.0),
    ('sliding_gain', 1e6),
]
INPUTS = {'force': 'force', 'position': 'position', 'velocity': 'velocity',
          'estimate_terms': 'disturbance'}
"""What the test injects into, and the name the controller reports it under."""
# Every per-step message the controller takes, duplicated, delayed (sent after the next message
# of another topic, or in the next step) and reordered; the plant's own order first.
ORDERS = (
    STATE_MESSAGES,
    ('force', 'joint_states', 'estimate_terms'),      # the estimate after both sensors
    ('joint_states', 'estimate_terms', 'force'),
    ('force', 'estimate_terms', 'joint_states'),      # joint_states after the estimate
    ('estimate_terms', 'force', 'joint_states'),
    ('joint_states', 'force', 'estimate_terms'),
    ('force', 'force', 'joint_states', 'estimate_terms'),              # duplicates
    ('joint_states', 'estimate_terms', 'joint_states', 'force', 'force'),
    ('estimate_terms', 'force', 'estimate_terms', 'joint_states', 'estimate_terms'),
    (('force', 1), 'joint_states', ('joint_states', 1), 'estimate_terms', 'force'),
    (('estimate_terms', 1), 'force', 'joint_states', ('force', 1), 'estimate_terms'),
    ('joint_states', ('force', 2), 'force', ('estimate_terms', 2), 'estimate_terms',
     ('joint_states', 1)),
)


class TestControllerAlone:
    """The controller process alone (one process for the class)."""

    @pytest.mark.parametrize('value', [math.nan, math.inf], ids=['nan', 'inf'])
    @pytest.mark.parametrize('topic', list(INPUTS))
    def test_a_non_finite_input_retracts_until_reset(self, loop, topic, value):
        rig = loop.rig
        loop.begin()
        loop.run(150)  # approach and contact
        since = time.monotonic()
        bad = (value, 0.0) if topic == 'estimate_terms' else value
        loop.step('safe', inject={topic: bad})  # this very step is answered with safe_voltage
        name = INPUTS[topic]
        status = rig.wait_status(SAFETY, 2, ['fault latched', f'non-finite {name}'], since)
        assert dict((v.key, v.value) for v in status.values)['fault'] == 'true'
        ok, refusal = loop.reset()  # the latest value is still not finite
        assert not ok and f'non-finite {name}' in refusal, refusal
        loop.step('safe')  # finite again, but latched: still safe
        ok, message = loop.reset()
        assert ok and 'cleared' in message, message
        rig.wait_status(SAFETY, (0, 1), [], time.monotonic() - 0.001)  # no ERROR, at once
        loop.run(250)  # normal control again (the mirror checks every command)
        assert max(loop.forces) < 0.5 and loop.forces[-1] == pytest.approx(F_D, rel=2e-2)
        print(f'[observed] {topic}={value}: safe at once, reset refused ({refusal!r}), '
              f'max force {max(loop.forces):.4f} N, final {loop.forces[-1]:.4f} N')

    def test_duplicated_delayed_and_reordered_messages_go_to_their_own_step(self, loop):
        # Each per-step message (force, joint_states, estimate_terms) is sent
        # twice, after the next message of another topic, or in a later step, in every order:
        # each command still answers its own step with the mirror's command, bit for bit; a
        # re-sent step is answered again with the same command and not integrated twice (the
        # steps after it still match). Controlling, latched, and after the reset.
        rig = loop.rig
        loop.begin()
        loop.run(20)
        loop.run(4 * len(ORDERS), orders=ORDERS)  # approach and contact
        loop.resend()
        loop.run(2 * len(ORDERS), orders=ORDERS)
        loop.resend()
        loop.resend()  # twice: still the same answer
        loop.run(len(ORDERS), orders=ORDERS)
        assert loop.forces[-1] > 0.0  # in contact: the estimate and the law both matter
        loop.step('safe', inject={'force': 10.0})
        loop.run(2, 'safe')
        loop.run(len(ORDERS), 'safe', orders=ORDERS)  # latched: waits for its own estimate
        loop.resend()
        assert loop.reset()[0]
        loop.run(13 * len(ORDERS), orders=ORDERS)
        loop.resend()
        loop.run(100, orders=ORDERS)
        assert loop.forces[-1] == pytest.approx(F_D, rel=2e-2)
        loop.check()  # every answer, re-sent ones included, against the mirror
        counts = loop.mirror.book.counts
        assert counts.duplicate and counts.answered and counts.late, counts
        stamps = [stamp for stamp, _ in rig.records('command')]
        assert sorted(set(stamps)) == sorted(loop.expected)
        print(f'[observed] reordered steps: {len(set(stamps))} steps, {len(stamps)} answers, '
              f'mirror {counts}')

    @pytest.mark.parametrize('value', [math.nan, math.inf], ids=['nan', 'inf'])
    def test_a_non_finite_setpoint_is_ignored_with_a_warning(self, loop, value):
        rig = loop.rig
        loop.begin()
        loop.run(50)
        since = time.monotonic()
        loop.setpoint(value)
        rig.wait_status(SAFETY, 1, [f'force_setpoint message {value!r} ignored'], since)
        loop.run(50)  # every command still equals the mirror's, on the old setpoint
        assert loop.mirror.setpoint == F_D and not loop.mirror.safety.latched
        loop.check()

    def test_a_setpoint_at_the_limit_is_ignored_with_a_warning(self, loop):
        loop.begin()
        loop.run(50)
        since = time.monotonic()
        loop.setpoint(0.5)  # = force_limit
        loop.rig.wait_status(SAFETY, 1, ['force_setpoint message 0.5 N ignored'], since)
        loop.run(50)  # still on the old setpoint (mirror)
        assert loop.mirror.setpoint == F_D

    def test_a_force_spike_latches_and_the_reset_waits_for_the_force_to_drop(self, loop):
        rig = loop.rig
        loop.begin()
        loop.run(200)
        since = time.monotonic()
        for _ in range(3):  # a spike of three samples above the 0.5 N limit
            loop.step('safe', inject={'force': 0.8})
        rig.wait_status(SAFETY, 2, ['force 0.8 N above force_limit 0.5 N'], since)
        ok, message = loop.reset()
        assert not ok and 'above force_limit' in message
        loop.run(20, 'safe')  # retracted while latched
        assert loop.forces[-1] < loop.forces[-21]  # the retract lowered the real force
        ok, message = loop.reset()
        assert ok, message
        loop.run(300)
        assert loop.forces[-1] == pytest.approx(F_D, rel=2e-2)
        assert all(SAFE <= v <= VMAX for v in loop.voltages)

    def test_a_stopped_plant_trips_the_watchdog_on_wall_time(self, loop):
        rig = loop.rig
        loop.begin()
        loop.run(100)
        since = time.monotonic()
        status = rig.wait_status(SAFETY, 2, ['stale'], since,
                                 timeout=WATCHDOG_ANSWER_TIMEOUT)
        ages = _stale_ages(status.message)
        # The reason names an input older than the timeout (its age as the node measured it,
        # printed to 3 digits: at least the timeout).
        assert ages and min(ages.values()) >= LOCKSTEP_TIMEOUT * 1e3, status.message
        print(f'[observed] stopped plant: {status.message}')
        loop.watchdog()
        ok, message = loop.reset()
        assert not ok and 'stale' in message
        # The plant resumes: the next step gets the safe voltage (lockstep: the step answered
        # last is not answered again, which the mirror checks: it has no answer for that).
        loop.recover()

    def test_a_dead_publisher_trips_the_watchdog_and_the_step_is_answered_safe(self, loop):
        rig = loop.rig
        loop.begin()
        loop.run(100)
        since = time.monotonic()
        loop.step('safe', skip=('joint_states',), tick=True)  # the watchdog answers it
        status = rig.wait_status(SAFETY, 2, ['stale'], since)
        ages = _stale_ages(status.message)
        assert set(ages) & {'position', 'velocity'}, status.message
        assert min(ages.values()) >= LOCKSTEP_TIMEOUT * 1e3, status.message
        print(f'[observed] dead joint_states publisher: safe answer; {status.message}')
        loop.recover()

    def test_bad_parameters_are_rejected_with_the_reason_and_change_nothing(self, loop):
        rig = loop.rig
        loop.begin()
        loop.run(100)
        for name, value in BAD_VALUES:
            result = rig.set_parameters(CONTROLLER, [Parameter(name, value=value)])[0]
            assert not result.successful, (name, value)
            assert name in result.reason, result.reason
            loop.step()  # the mirror, which never saw the set, predicts the command
        # All or nothing: a valid and an invalid value together change neither.
        damping = loop.controller_values['desired_damping']
        result = rig.set_parameters(CONTROLLER, [Parameter('desired_damping', value=damping / 2),
                                                 Parameter('desired_mass', value=-1.0)],
                                    atomically=True)[0]
        assert not result.successful and 'desired_mass' in result.reason
        assert rig.get_parameter(CONTROLLER, 'desired_damping').double_value == damping
        loop.run(20)

        def accepted(changes):
            parameters = [Parameter(k, value=v) for k, v in changes.items()]
            results = rig.set_parameters(CONTROLLER, parameters, atomically=True)
            assert results[0].successful, results[0].reason
            loop.apply(changes)

        accepted({'sliding_gain': 0.0})  # zero is a valid sliding gain
        loop.run(10)
        accepted({'sliding_gain': 6000.0})
        # A slew limit acts from the next step (a setpoint step makes it bite) and reports WARN.
        since = time.monotonic()
        accepted({'slew_rate': 100.0, 'force_setpoint': 0.04})  # 0.01 V per period
        loop.run(30)
        steps = np.abs(np.diff(loop.voltages[-31:]))
        assert steps.max() == pytest.approx(100.0 * loop.period, rel=1e-9)
        rig.wait_status(SAFETY, 1, ['slew-limited'], since)
        accepted({'slew_rate': 0.0, 'force_setpoint': F_D})
        loop.run(20)


# ---------------------------------------------------------------------------------------------
# The observer alone, in lockstep: the test plays the plant and the controller
# ---------------------------------------------------------------------------------------------

@pytest.fixture(scope='class')
def observer_rig(tmp_path_factory):
    """Start the observer alone; yield the rig, a mirror ObserverLoop and a step counter."""
    log = tmp_path_factory.mktemp('observer') / 'disturbance_observer.log'
    files = params_files('nominal', [ideal_sensors()])  # the paper's: x' measured
    proc = _start(OBSERVER, files, ['use_sim_time:=false'], log)
    rig = Probe(publish=('joint_states', 'force', 'command'), record=('estimate_terms',))
    try:
        _settle(rig, 30.0, 'the observer', 'estimate_terms')
        yield rig, ObserverLoop(params.load_params(OBSERVER, files)), [0]
    finally:
        rig.close()
        codes = processes.stop({OBSERVER: proc})
        text = Path(log).read_text()
        assert codes[OBSERVER] == 0 and 'Traceback' not in text, text


TRACE = None


def _trace():
    global TRACE
    if TRACE is None:
        TRACE = run_scenario('disturbance_20hz', 'proposed', 0.03, [ideal_sensors()])
    return TRACE


def _terms(answers):
    return [(stamp, (terms.offset, terms.velocity_gain)) for stamp, terms in answers]


class TestObserverAlone:
    """The observer process alone (one process for the class)."""

    @pytest.mark.parametrize('value', [math.nan, math.inf], ids=['nan', 'inf'])
    @pytest.mark.parametrize('topic', ['force', 'position', 'velocity', 'effort'])
    def test_the_observer_never_integrates_a_non_finite_input(self, observer_rig, topic, value):
        rig, mirror, counter = observer_rig
        trace = _trace()
        since = time.monotonic()
        period_ns = int(round(1e9 * mirror.period))
        held_at = 100
        for i in range(200):
            k = counter[0]
            counter[0] += 1
            stamp = k * period_ns
            sent = {'position': trace.position[i], 'velocity': trace.velocity[i],
                    'force': trace.force[i], 'effort': trace.effort[i]}
            injected = i in (held_at, held_at + 1)  # two samples in a row
            if injected:
                sent[topic] = value
            state = (sent['position'], sent['velocity'])
            command = (trace.voltage[i], sent['effort'], trace.disturbance_estimate[i])
            rig.publish('joint_states', state, stamp)
            rig.publish('force', sent['force'], stamp)
            rig.publish('command', command, stamp)
            if k == 0:
                _warm_up(rig, 'estimate_terms', stamp, [(stamp, state, 'joint_states'),
                                                        (stamp, sent['force'], 'force'),
                                                        (stamp, command, 'command')])
            expected = _terms(mirror.on_state(stamp, *state)
                              + mirror.on_force(stamp, sent['force'])
                              + mirror.on_command(stamp, sent['effort']))
            assert [s for s, _ in expected] == [stamp]
            got = rig.wait_stamped('estimate_terms', stamp, ANSWER_TIMEOUT)
            if k == 0:  # warm-up: possibly answered again
                got = got[:1]
            assert got == [expected[0][1]], (i, got, expected)  # bit for bit, once
            assert all(math.isfinite(x) for x in got[0])
            if injected:  # held: the last estimate, no velocity term
                assert got[0][1] == 0.0 and got[0][0] == mirror.observer.estimate
            if i == 150:  # a re-sent step is answered again, the same
                rig.publish('force', sent['force'], stamp)
                assert _terms(mirror.on_force(stamp, sent['force'])) == expected
                assert rig.wait_stamped('estimate_terms', stamp, ANSWER_TIMEOUT, 2) == [
                    expected[0][1]] * 2
        # One diagnostics window may hold the previous case's input too ("non-finite effort,
        # velocity"): the input is one of those listed.
        status = rig.wait_status(f'{OBSERVER}: estimate', 1, ['non-finite', topic], since)
        assert 'held the estimate on' in status.message, status.message


# ---------------------------------------------------------------------------------------------
# Real time: the test as a 1 kHz plant that drops 10 % of the sensor messages
# ---------------------------------------------------------------------------------------------

def test_real_time_with_dropped_messages_then_a_dead_force_publisher(tmp_path):
    files = params_files('nominal', [str(config_path('realtime.yaml')), ideal_sensors()])
    # The shipped watchdog (no new message for 0.5 s at 1 kHz) is about the stalls of the
    # nodes; this test's own 1 kHz plant runs in the pytest process, which other work on two
    # shared cores stalled for up to 0.5 s: the test allows 1.5 s (1500 periods, above the
    # 0.5 s floor, so T = 1.5 s).
    periods = 1500
    # On a loaded machine the 1 kHz loop's round trip reaches 10-20 ms, and the PI then
    # overshoots up to 10x at contact (0.52 N seen from 50 mN, which trips force_limit as it
    # should); 20 mN keeps that below the limit, so the test sees the drops, not the latency.
    setpoint = 0.02
    extra = {OBSERVER: ['use_sim_time:=false'],
             CONTROLLER: ['use_sim_time:=false', f'watchdog_periods:={periods}',
                          f'force_setpoint:={setpoint!r}', 'mode:=pi']}
    procs = {node: _start(node, files, extra[node], tmp_path / f'{node}.log')
             for node in (OBSERVER, CONTROLLER)}
    rig = Probe(publish=('joint_states', 'force'), record=('command',))
    plant_values = params.load_params(params.NODE_PLANT, files)
    limit = params.load_params(CONTROLLER, files)['force_limit']
    timeout = max(periods / 1000.0, params.load_params(CONTROLLER, files)['watchdog_min_time'])
    period = 1.0 / plant_values['control_rate']
    rng = np.random.default_rng(1)
    log = {'force': []}
    try:
        rig.wait(lambda: all(rig.pub[n].get_subscription_count() >= 2 for n in rig.pub)
                 and rig.node.count_publishers('command'), 30.0, 'the nodes')
        plant = PiezoPlant(config_from_params(plant_values))
        commands = rig.data['command']
        dropped = {name: 0 for name in rig.pub}
        sent = {'n': 0, 'force_stamp': 0}

        applied = {'voltage': plant_values['initial_voltage'], 'newest': -1, 'read': 0}

        def newest_voltage():
            # As plant_sim in real time: the newest answer by stamp, and of the answers with
            # that stamp the last (the safe one the watchdog sends repeats the stamp). Only
            # the answers since the last tick are read: rereading all of them made each tick
            # of this 1 kHz loop cost more as the run went on (O(n) per tick), so late ticks,
            # not the dropped messages, decided the overshoot.
            fresh = rig.records_from('command', applied['read'])
            applied['read'] += len(fresh)
            for stamp, value in fresh:
                if stamp >= applied['newest']:
                    applied['voltage'], applied['newest'] = value[0], stamp
            return applied['voltage']

        def run(seconds, drop=0.1, silent=()):
            # Samples are stamped with their own instant on a regular grid: a late loop
            # iteration makes a sample old, not the sampling interval longer (the stage moves
            # one period per sample).
            tick = time.monotonic()
            origin = rig.node.get_clock().now().nanoseconds
            end = tick + seconds
            k = 0
            while tick < end:
                tick += period
                k += 1
                time.sleep(max(0.0, tick - time.monotonic()))
                if sent['n']:
                    plant.step(newest_voltage())
                sample = plant.sample()
                stamp = origin + int(round(k * period * 1e9))
                for name, value in (('joint_states', (sample.position, sample.velocity)),
                                    ('force', sample.force)):
                    if name in silent:
                        continue
                    if rng.random() < drop:
                        dropped[name] += 1
                        continue
                    rig.publish(name, value, stamp)
                    if name == 'force':
                        sent['force_stamp'] = stamp
                sent['n'] += 1
                log['force'].append(sample.contact_force)

        # 1. Two seconds with 10 % of every sensor topic lost: no fault, the force settles.
        run(2.0)
        assert min(dropped.values()) > 100, dropped
        assert not rig.statuses(SAFETY) or all(s.level != bytes([2])
                                               for s in rig.statuses(SAFETY)), \
            [s.message for s in rig.statuses(SAFETY) if s.level == bytes([2])]
        assert max(log['force']) < limit
        assert np.mean(log['force'][-200:]) == pytest.approx(setpoint, rel=2e-2)
        print(f'[observed] real time: dropped {dropped} of {sent["n"]} per topic, max force '
              f'{max(log["force"]):.4f} N, mean of the last 0.2 s '
              f'{np.mean(log["force"][-200:]):.4f} N, no ERROR')
        # 2. The force publisher dies: the wall-clock watchdog sends the safe voltage itself,
        # a watchdog timeout after the instant of the last force sample (its header stamp).
        last_force = time.monotonic()
        count = len(commands)
        deadline = time.monotonic() + timeout + ANSWER_TIMEOUT
        while not any(c[0] == SAFE for c in commands[count:]):
            assert time.monotonic() < deadline, 'no safe voltage after the force stopped'
            run(0.1, drop=0.0, silent=('force',))
        arrivals = rig.arrival_ns['command']
        safe_at = [t for t, c in zip(arrivals[count:], commands[count:]) if c[0] == SAFE]
        delay = (safe_at[0] - sent['force_stamp']) * 1e-9
        assert delay >= timeout, delay  # never before the watchdog time
        status = rig.wait_status(SAFETY, 2, ['stale force'], last_force)
        assert _stale_ages(status.message)['force'] >= timeout * 1e3, status.message
        print(f'[observed] real time, force publisher dead: safe voltage after '
              f'{delay * 1e3:.0f} ms (watchdog {timeout * 1e3:.0f} ms)')
        run(0.3, drop=0.0, silent=('force',))  # held safe: the stage retracts
        assert log['force'][-1] < 0.5 * setpoint
        ok, message = rig.reset()
        assert not ok and 'stale force' in message
        # 3. It comes back: reset (retried while samples flow: a loaded machine may delay the
        # observer's first estimate), and control again.
        for _ in range(200):
            run(0.05, drop=0.0)
            ok, message = rig.reset()
            if ok:
                break
        assert ok, message
        run(1.0)
        assert np.mean(log['force'][-200:]) == pytest.approx(setpoint, rel=2e-2)
        voltages = [c[0] for c in commands]
        assert all(VMIN <= v <= VMAX and math.isfinite(v) for v in voltages)
        print(f'[observed] real time after reset: mean force {np.mean(log["force"][-200:]):.4f}'
              f' N, voltages {min(voltages):.2f}..{max(voltages):.2f} V')
        assert max(log['force']) < limit
    finally:
        rig.close()
        codes = processes.stop(procs)
    assert codes == {OBSERVER: 0, CONTROLLER: 0}, codes


# ---------------------------------------------------------------------------------------------
# The three real nodes: a physical force overshoot through the limit, a killed controller
# ---------------------------------------------------------------------------------------------

class RestartStalled(AssertionError):
    """
    The lockstep loop never resumed after the controller restart.

    It did, 1 run in 3, before a re-sent step made the observer re-send the terms of the step
    before: the restarted controller's subscription had matched too late for them.
    """


def test_real_overshoot_and_a_killed_controller_in_the_full_loop(tmp_path):
    files = params_files('nominal', [ideal_sensors()])  # the paper's: x' measured
    limit = 0.07
    common = ['use_sim_time:=true']
    controller_args = common + ['desired_damping:=1.0', f'force_limit:={limit!r}']
    rig = Probe(record=('force', 'command', 'estimate_terms'), sensors_subscribed=True,
                flow_control=True)
    plant_args = common + ['startup_subscribers:=3', 'resend_timeout:=0.3',
                           'wait_for_recorder:=true']
    procs = {
        OBSERVER: _start(OBSERVER, files, common, tmp_path / 'observer.log'),
        CONTROLLER: _start(CONTROLLER, files, controller_args, tmp_path / 'controller.log'),
    }
    force = rig.data['force']  # nominal scenario: no sensor noise, no bias
    stamps = rig.stamps['force']

    def voltages():
        """
        Return ``{stamp: [voltages the controller sent for that step]}`` received so far.

        One pass over a copy: the loop runs on while the test checks (the rig keeps the flow
        open), so a search of the growing record per stamp would take quadratic time.
        """
        sent = collections.defaultdict(list)
        for stamp, value in rig.records('command'):
            sent[stamp].append(value[0])
        return sent

    try:
        # The rig sees every message: it hears the controller before the plant starts (which
        # waits for the rig's sensor subscriptions) and holds the plant back as a recorder does.
        subscription = rig.subs['command']
        rig.wait(lambda: subscription.get_publisher_count() >= 1, 40.0, 'the controller')
        rig.start_flow()
        procs[params.NODE_PLANT] = _start(params.NODE_PLANT, files, plant_args,
                                          tmp_path / 'plant.log')
        # 1. Desired damping 1 N s/m: the approach overshoots (to 0.094 N offline) through
        # the 0.07 N limit; the controller retracts on the first sample above it.
        rig.wait_status(SAFETY, 2, ['above force_limit 0.07 N'], 0.0, timeout=60.0)
        rig.wait(lambda: len(force) > 300, 60.0, '300 steps')
        period_ns = stamps[1] - stamps[0]
        assert stamps[:300] == [k * period_ns for k in range(300)], 'a sample was lost'
        trip = next(i for i, f in enumerate(force) if f > limit)
        rise = max(np.diff(force[:trip + 1]))  # the largest force increase in one period
        assert max(force[:300]) <= limit + rise, (max(force[:300]), limit, rise)
        assert force[trip + 1] < force[trip]  # the retract acts within one period
        sent = voltages()
        for k in range(trip, 299):  # the plant's sample k+1 follows the command of step k
            assert sent[k * period_ns] == [SAFE], k
        print(f'[observed] overshoot: first sample above the limit {force[trip]:.5f} N, max '
              f'{max(force[:300]):.5f} N <= limit + one-period rise {limit + rise:.5f} N; next '
              f'sample {force[trip + 1]:.5f} N')
        # 2. A well-damped law, reset: normal control reaches the setpoint.
        assert rig.set_parameters(f'/{CONTROLLER}', [Parameter('desired_damping',
                                                               value=8.0)])[0].successful
        ok, message = rig.reset()
        assert ok, message
        start = len(force)
        rig.wait(lambda: len(force) > start + 1500, 60.0, '1500 steps after the reset')
        assert force[-1] == pytest.approx(F_D, rel=1e-3)
        # 3. Kill the controller mid-run; the plant waits (lockstep) and re-sends the step to
        # the restarted one, which controls from scratch.
        procs[CONTROLLER].kill()
        procs[CONTROLLER].wait()
        killed_at = len(force)
        restart_args = common + ['desired_damping:=8.0', f'force_limit:={limit!r}']
        # The plant's log says when it re-sent the step (resend_timeout 0.3 s after the last
        # one): the controller is restarted after that, so the plant waited without one.
        plant_log = tmp_path / 'plant.log'
        rig.wait(lambda: 'sending the step again' in plant_log.read_text(), 60.0,
                 'the plant re-sending the step')
        procs[CONTROLLER] = _start(CONTROLLER, files, restart_args, tmp_path / 'controller2.log')
        try:
            rig.wait(lambda: len(force) > killed_at + 1500, 60.0, '1500 steps after the restart')
        except AssertionError:
            resends = re.findall(r'no command for t = (\S+) s', plant_log.read_text())
            if len(resends) > 10 and len(set(resends[-10:])) == 1:
                stuck = round(float(resends[-1]) * 1e9)
                before = stuck - period_ns
                terms = rig.answers('estimate_terms', before)
                raise RestartStalled(
                    f'{len(force) - killed_at} samples after the kill, then t = {resends[-1]} s '
                    f're-sent {resends.count(resends[-1])} times unanswered (all re-sent: '
                    f'{sorted(set(resends))}); commands of t - dt: '
                    f'{len(rig.answers("command", before))}, estimate_terms of t - dt the rig '
                    f'saw: {len(terms)}')
            # Else say where each side stopped: the samples the probe took after the kill, the
            # newest stamp, and the plant's last words.
            raise AssertionError(
                f'{len(force) - killed_at} samples after the kill, the newest stamped '
                f'{stamps[-1]} ns; the probe\'s executor errors: {rig.errors}; plant log tail: '
                f'{plant_log.read_text()[-1500:]}') from None
        after = np.array(force[killed_at:])
        assert after.max() < limit and after[-1] == pytest.approx(F_D, rel=1e-3)
        # The plant never advanced without a command: every step of the grid, none skipped,
        # and the one without an answer was sent again with its own stamp.
        seen = list(stamps)
        unique = sorted(set(seen))
        assert unique == [k * period_ns for k in range(len(unique))], 'a step was skipped'
        times = collections.Counter(seen)
        resent = [s for s in unique if times[s] > 1]
        assert resent and seen == sorted(seen), resent
        # Each step answered once, or again for a re-sent step with the same voltage.
        for stamp, values in voltages().items():
            assert all(VMIN <= v <= VMAX and math.isfinite(v) for v in values), stamp
            assert len(set(values)) == 1, stamp
        print(f'[observed] controller killed: the plant re-sent step(s) {resent} ns; after '
              f'the restart max force {after.max():.5f} N, final {after[-1]:.5f} N')
        errors = [s for s in rig.statuses(SAFETY, 0.0) if s.level == bytes([2])]
        assert all('0.07 N' in s.message for s in errors)  # no other fault than the overshoot
    finally:
        rig.close()
        codes = processes.stop(procs)
    assert codes == {OBSERVER: 0, CONTROLLER: 0, params.NODE_PLANT: 0}, codes
