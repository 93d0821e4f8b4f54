"""
Faults injected into the real ``force_controller`` and ``disturbance_observer`` processes.

For the input faults the test process plays the plant (the simulator's ``PiezoPlant``, run
here) and, for the controller alone, the observer; a mirror ``ForceController`` in the test
predicts every command, so "normal control again" means: bit for bit what the controller does
after a reset. The restart and the physical force spike run the three real nodes. Every test
checks: no voltage outside the amplifier range or non-finite, no force above ``force_limit``
plus what the stage does in one period, a diagnostic with the reason, and control after reset.
"""

import math
from pathlib import Path
import subprocess
import time

import numpy as np
from piezo_force_control import params
from piezo_force_control.controllers import ForceController
from piezo_force_control.model import Measurement
from piezo_force_control.observer import DisturbanceObserver
from piezo_force_control.resources import config_path
from piezo_sim import bringup
from piezo_sim.plant import config_from_params, PiezoPlant
from piezo_sim.runner import ideal_sensors, params_files, run_scenario
import pytest

pytest.importorskip('rclpy')
from rclpy.parameter import Parameter  # noqa: E402, I100
from ros_helpers import Probe  # noqa: E402

pytestmark = pytest.mark.ros

VMIN, VMAX = -20.0, 120.0
SAFE = -20.0
F_D = 0.05
CONTROLLER = params.NODE_CONTROLLER
OBSERVER = params.NODE_OBSERVER
LOCKSTEP_TIMEOUT = 1.0  # s wall: watchdog_lockstep_timeout of the controller under test
# (above the process stalls that other work on a loaded 2-core machine causes: up to 0.5 s seen)


def _start(node, files, extra, log):
    out = open(log, 'w', encoding='utf-8')
    proc = subprocess.Popen(bringup.node_command(node, files, extra), stdout=out,
                            stderr=subprocess.STDOUT)
    out.close()
    return proc


# ---------------------------------------------------------------------------------------------
# The controller alone, in lockstep: the test plays the plant and the observer
# ---------------------------------------------------------------------------------------------

class Loop:
    """One lockstep step at a time against the controller process, checked by a mirror."""

    def __init__(self, rig, values):
        self.rig = rig
        self.values = values
        self.controller_values = dict(values[CONTROLLER])
        self.period = 1.0 / self.controller_values['control_rate']
        self.period_ns = int(round(1e9 * self.period))
        self.mirror = ForceController.from_params(self.controller_values)
        self.setpoint = self.controller_values['force_setpoint']
        self.k = 0
        self.restart_plant()

    def restart_plant(self):
        """Take a fresh stage and observer (retracted, out of contact); stamps keep counting."""
        self.plant = PiezoPlant(config_from_params(self.values[params.NODE_PLANT]))
        self.observer = DisturbanceObserver.from_params(self.values[OBSERVER])
        self.effort = 0.0
        self.forces = []
        self.voltages = []

    def step(self, expect='control', inject=None, skip=(), late=False, timeout=5.0):
        """
        Publish one sample, check the answer against the mirror, advance the stage.

        ``inject`` overrides published values, ``skip`` leaves topics out; ``expect`` is
        'control' (the mirror's law) or 'safe' (the mirror's hold). With ``late`` the
        estimate comes 30 ms after the sensors, as in the full loop (the observer needs them).
        """
        sample = self.plant.sample()
        measurement = Measurement(sample.position, sample.velocity, sample.force)
        estimate = self.observer.step(measurement, self.effort, self.period)
        sent = {'position': sample.position, 'velocity': sample.velocity,
                'disturbance_estimate': estimate, 'force': sample.force}
        sent.update(inject or {})
        rig = self.rig
        count = len(rig.data['voltage_command'])
        if late:
            sent['disturbance_estimate'] = sent.pop('disturbance_estimate')
        for name, value in sent.items():
            if name not in skip:
                if late and name == 'disturbance_estimate':
                    time.sleep(0.03)
                rig.publish(name, value, self.k * self.period_ns)
        rig.wait(lambda: len(rig.data['voltage_command']) > count
                 and len(rig.data['control_effort']) > count, timeout, f'the command of step '
                 f'{self.k}')
        assert len(rig.data['voltage_command']) == count + 1, 'more than one answer to a step'
        voltage = rig.data['voltage_command'][count]
        effort = rig.data['control_effort'][count]
        assert math.isfinite(voltage) and math.isfinite(effort)
        assert VMIN <= voltage <= VMAX
        if expect == 'safe':
            reference = self.mirror.hold(self.controller_values['safe_voltage'])
            assert voltage == self.controller_values['safe_voltage'], (self.k, voltage)
        else:
            reference = self.mirror.step(measurement, self.setpoint, estimate, self.period)
        assert voltage == pytest.approx(reference.voltage, rel=1e-12, abs=1e-9), self.k
        assert effort == pytest.approx(reference.effort, rel=1e-12, abs=1e-12)
        self.effort = effort
        self.plant.step(voltage)
        self.forces.append(sample.contact_force)
        self.voltages.append(voltage)
        self.k += 1
        return voltage

    def run(self, steps, expect='control', late=False):
        for _ in range(steps):
            self.step(expect, late=late)

    def recover(self):
        """After a trip: one safe step, a reset that succeeds, control back on the setpoint."""
        self.step('safe')
        assert self.rig.reset()[0]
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
        ok, message = self.rig.reset()
        assert not ok and 'above force_limit' in message, message
        self.step('safe')
        ok, message = self.rig.reset()
        assert ok, message

    def apply(self, changes):
        """Mirror an accepted parameter change."""
        self.controller_values.update(changes)
        self.mirror.apply_params(self.controller_values)
        self.setpoint = self.controller_values['force_setpoint']


def _settle(rig, timeout, what, publisher):
    """Wait until the rig and the node see each other, then a little more (both sides)."""
    rig.wait(lambda: all(rig.pub[n].get_subscription_count() for n in rig.pub)
             and rig.node.count_publishers(publisher), timeout, what)
    time.sleep(0.5)


@pytest.fixture(scope='class')
def loop(tmp_path_factory):
    """Start the controller alone (lockstep); the test is its plant and observer."""
    log = tmp_path_factory.mktemp('controller') / 'force_controller.log'
    files = params_files('nominal')
    extra = ['use_sim_time:=false', f'watchdog_lockstep_timeout:={LOCKSTEP_TIMEOUT!r}']
    proc = _start(CONTROLLER, files, extra, log)
    rig = Probe(publish=('position', 'velocity', 'disturbance_estimate', 'force',
                         'force_setpoint'),
                record=('voltage_command', 'control_effort'))
    try:
        _settle(rig, 30.0, 'the controller', 'voltage_command')
        values = {node: params.load_params(node, files, {'watchdog_lockstep_timeout':
                                                         LOCKSTEP_TIMEOUT}
                                           if node == CONTROLLER else None)
                  for node in (params.NODE_PLANT, OBSERVER, CONTROLLER)}
        yield Loop(rig, values)
    finally:
        rig.close()
        codes = bringup.stop({CONTROLLER: proc})
        text = Path(log).read_text()
        assert codes[CONTROLLER] == 0, text
        assert 'Traceback' not in text, text


SAFETY = f'{CONTROLLER}: safety'
BAD_VALUES = [
    ('desired_mass', -0.01), ('desired_mass', 0.0), ('desired_mass', math.nan),
    ('desired_damping', math.inf), ('boundary_layer', 0.0), ('sliding_gain', -1.0),
    ('switching_gain', math.nan), ('pi.integral_gain', -5.0), ('pi.proportional_gain', -1.0),
    ('force_limit', 0.04), ('force_limit', math.nan), ('safe_voltage', 200.0),
    ('safe_voltage', -math.inf), ('watchdog_periods', 0), ('slew_rate', -1.0),
    ('sliding_gain', 1e6),
]


class TestControllerAlone:
    """The controller process alone (one process for the class)."""

    @pytest.mark.parametrize('value', [math.nan, math.inf], ids=['nan', 'inf'])
    @pytest.mark.parametrize('topic', ['force', 'position', 'velocity', 'disturbance_estimate'])
    def test_a_non_finite_sensor_value_retracts_until_reset(self, loop, topic, value):
        rig = loop.rig
        loop.begin()
        loop.run(150)  # approach and contact
        since = time.monotonic()
        loop.step('safe', inject={topic: value})  # this very step is answered with safe_voltage
        name = 'disturbance' if topic == 'disturbance_estimate' else topic
        status = rig.wait_status(SAFETY, 2, ['fault latched', f'non-finite {name}'], since)
        assert dict((v.key, v.value) for v in status.values)['fault'] == 'true'
        ok, refusal = rig.reset()  # the latest value is still not finite
        assert not ok and f'non-finite {name}' in refusal, refusal
        loop.step('safe')  # finite again, but latched: still safe
        ok, message = rig.reset()
        assert ok and 'cleared' in message, message
        rig.wait_status(SAFETY, (0, 1), [], time.monotonic() - 0.001)  # no ERROR, at once
        loop.run(250)  # normal control again (the mirror checks every command)
        assert max(loop.forces) < 0.5 and loop.forces[-1] == pytest.approx(F_D, rel=2e-2)
        print(f'[observed] {topic}={value}: safe at once, reset refused ({refusal!r}), '
              f'max force {max(loop.forces):.4f} N, final {loop.forces[-1]:.4f} N')

    def test_a_latched_step_waits_for_its_estimate(self, loop):
        # The estimate of a step arrives after its sensors. Answered without it, the latched
        # controller would take it for the next step's and, after the reset, control one
        # estimate behind: the mirror would disagree.
        rig = loop.rig
        loop.begin()
        loop.run(20, late=True)
        loop.step('safe', inject={'force': 10.0}, late=True)
        loop.step('safe', late=True)
        ok, message = rig.reset()
        assert ok, message
        loop.run(20, late=True)

    @pytest.mark.parametrize('value', [math.nan, math.inf], ids=['nan', 'inf'])
    def test_a_non_finite_setpoint_is_never_used_and_latches(self, loop, value):
        rig = loop.rig
        loop.begin()
        loop.run(100)
        since = time.monotonic()
        rig.publish('force_setpoint', value)
        rig.wait_status(SAFETY, 2, ['non-finite force_setpoint'], since)
        loop.step('safe')
        ok, message = rig.reset()
        assert not ok and 'force_setpoint' in message, message
        rig.publish('force_setpoint', F_D)
        rig.wait(lambda: rig.reset()[0], 5.0, 'a reset after a finite setpoint')
        loop.run(250)  # the mirror's setpoint never changed: neither did the controller's
        assert loop.forces[-1] == pytest.approx(F_D, rel=2e-2)

    def test_a_setpoint_at_the_limit_is_ignored_with_a_warning(self, loop):
        rig = loop.rig
        loop.begin()
        loop.run(50)
        since = time.monotonic()
        rig.publish('force_setpoint', 0.5)  # = force_limit
        rig.wait_status(SAFETY, 1, ['force_setpoint message 0.5 N ignored'], since)
        loop.run(50)  # still on the old setpoint (mirror)
        rig.publish('force_setpoint', F_D)

    def test_a_force_spike_latches_and_the_reset_waits_for_the_force_to_drop(self, loop):
        rig = loop.rig
        loop.begin()
        loop.run(200)
        since = time.monotonic()
        for _ in range(3):  # a spike of three samples above the 0.5 N limit
            loop.step('safe', inject={'force': 0.8})
        rig.wait_status(SAFETY, 2, ['force 0.8 N above force_limit 0.5 N'], since)
        ok, message = rig.reset()
        assert not ok and 'above force_limit' in message
        loop.run(20, 'safe')  # retracted while latched
        assert loop.forces[-1] < loop.forces[-21]  # the retract lowered the real force
        ok, message = rig.reset()
        assert ok, message
        loop.run(300)
        assert loop.forces[-1] == pytest.approx(F_D, rel=2e-2)
        assert all(SAFE <= v <= VMAX for v in loop.voltages)

    def test_a_stopped_plant_trips_the_watchdog_on_wall_time(self, loop):
        rig = loop.rig
        loop.begin()
        loop.run(100)
        count = len(rig.data['voltage_command'])
        since = time.monotonic()
        status = rig.wait_status(SAFETY, 2, ['stale position'], since, timeout=3.0)  # 1st sent
        tripped = [t for t, s in rig.diagnostics if s is status][0] - since
        assert LOCKSTEP_TIMEOUT - 0.02 <= tripped < LOCKSTEP_TIMEOUT + 0.5, tripped
        print(f'[observed] stopped plant: ERROR after {tripped * 1e3:.0f} ms: {status.message}')
        ok, message = rig.reset()
        assert not ok and 'stale' in message
        # Lockstep: the step was answered, so no extra command (it would answer the next step).
        assert len(rig.data['voltage_command']) == count
        loop.recover()  # the plant resumes: the next step gets the safe voltage

    def test_a_dead_publisher_trips_the_watchdog_and_the_step_is_answered_safe(self, loop):
        rig = loop.rig
        loop.begin()
        loop.run(100)
        since = time.monotonic()
        loop.step('safe', skip=('velocity',))  # waits for the watchdog, then the safe answer
        answered = rig.arrival['voltage_command'][-1] - since
        assert LOCKSTEP_TIMEOUT - 0.02 <= answered < LOCKSTEP_TIMEOUT + 0.5, answered
        print(f'[observed] dead velocity publisher: safe answer after {answered * 1e3:.0f} ms')
        rig.wait_status(SAFETY, 2, ['stale velocity'], since)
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
        result = rig.set_parameters(CONTROLLER, [Parameter('desired_damping', value=4.0),
                                                 Parameter('desired_mass', value=-1.0)],
                                    atomically=True)[0]
        assert not result.successful and 'desired_mass' in result.reason
        assert rig.get_parameter(CONTROLLER, 'desired_damping').double_value == 8.0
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

class ObserverMirror:
    """What the observer node documents: hold on a non-finite input, bridge the gap after."""

    def __init__(self, values):
        self.observer = DisturbanceObserver.from_params(values)
        self.period = 1.0 / values['control_rate']
        self.good = None
        self.answered = None

    def step(self, stamp, measurement, effort):
        observer = self.observer
        bad = not all(math.isfinite(v) for v in measurement) or (
            self.good is not None and not math.isfinite(effort))
        if bad:
            estimate = observer.estimate
        elif self.good is None:
            estimate = observer.step(measurement, 0.0, self.period)
            self.good = (stamp, measurement)
        else:
            last_stamp, last = self.good
            gap = self.period if self.answered == last_stamp else (stamp - last_stamp) * 1e-9
            steps = max(1, round(gap / self.period))
            for _ in range(steps - 1):
                observer.step(last, effort, gap / steps)
            estimate = observer.step(measurement, effort, gap / steps)
            self.good = (stamp, measurement)
        self.answered = stamp
        return estimate


@pytest.fixture(scope='class')
def observer_rig(tmp_path_factory):
    log = tmp_path_factory.mktemp('observer') / 'disturbance_observer.log'
    files = params_files('nominal')
    proc = _start(OBSERVER, files, ['use_sim_time:=false'], log)
    rig = Probe(publish=('position', 'velocity', 'control_effort', 'force'),
                record=('disturbance_estimate',))
    try:
        _settle(rig, 30.0, 'the observer', 'disturbance_estimate')
        yield rig, ObserverMirror(params.load_params(OBSERVER, files)), [0]
    finally:
        rig.close()
        codes = bringup.stop({OBSERVER: proc})
        text = Path(log).read_text()
        assert codes[OBSERVER] == 0 and 'Traceback' not in text, text


TRACE = None


def _trace():
    global TRACE
    if TRACE is None:
        TRACE = run_scenario('disturbance_20hz', 'proposed', 0.03, [ideal_sensors()])
    return TRACE


class TestObserverAlone:
    """The observer process alone (one process for the class)."""

    @pytest.mark.parametrize('value', [math.nan, math.inf], ids=['nan', 'inf'])
    @pytest.mark.parametrize('topic', ['force', 'position', 'velocity', 'control_effort'])
    def test_the_observer_never_integrates_a_non_finite_input(self, observer_rig, topic, value):
        rig, mirror, counter = observer_rig
        trace = _trace()
        since = time.monotonic()
        estimates = rig.data['disturbance_estimate']
        held_at = 100
        for i in range(200):
            k = counter[0]
            counter[0] += 1
            sent = {'position': trace.position[i], 'velocity': trace.velocity[i],
                    'force': trace.force[i]}
            effort = trace.effort[i - 1] if i else 0.0
            injected = i in (held_at, held_at + 1)  # two samples in a row
            if injected and topic != 'control_effort':
                sent[topic] = value
            if injected and topic == 'control_effort':
                effort = value
            count = len(estimates)
            if k:
                rig.publish('control_effort', effort)
            for name in ('position', 'velocity', 'force'):
                rig.publish(name, sent[name], k * 100_000)
            rig.wait(lambda: len(estimates) > count, 5.0, f'the estimate of step {k}')
            assert len(estimates) == count + 1
            measurement = Measurement(sent['position'], sent['velocity'], sent['force'])
            expected = mirror.step(k * 100_000, measurement, effort)
            got = estimates[count]
            assert math.isfinite(got)
            assert got == pytest.approx(expected, rel=1e-9, abs=1e-12), (i, got, expected)
            if injected:
                assert got == estimates[count - 1]  # held
        name = 'effort' if topic == 'control_effort' else topic
        status = rig.wait_status(f'{OBSERVER}: estimate', 1, [f'non-finite {name}'], since)
        assert 'held the estimate on' in status.message, status.message

    def test_a_step_re_sent_without_its_effort_does_not_block_the_loop(self, observer_rig):
        """The controller died between voltage and effort: the plant's re-send is answered."""
        rig, mirror, counter = observer_rig
        trace = _trace()
        estimates = rig.data['disturbance_estimate']
        since = time.monotonic()
        effort = 0.0

        received = [0.0]  # the last effort the observer got

        def send(i, with_effort=True):
            k = counter[0]
            if with_effort and k:
                rig.publish('control_effort', effort)
                received[0] = effort
            for name in ('position', 'velocity', 'force'):
                rig.publish(name, getattr(trace, name)[i], k * 100_000)

        for i in range(40):
            count = len(estimates)
            lost = i == 20
            send(i, with_effort=not lost)
            if lost:
                time.sleep(0.3)
                assert len(estimates) == count  # waits for the effort, as lockstep must
                send(i, with_effort=False)  # the plant's re-send
            rig.wait(lambda: len(estimates) > count, 5.0, f'the estimate of step {i}')
            assert len(estimates) == count + 1
            measurement = Measurement(trace.position[i], trace.velocity[i], trace.force[i])
            expected = mirror.step(counter[0] * 100_000, measurement, received[0])
            assert estimates[count] == pytest.approx(expected, rel=1e-9, abs=1e-12), i
            counter[0] += 1
            effort = trace.effort[i]
        rig.wait_status(f'{OBSERVER}: estimate', 1, ['without their control_effort'], since)


# ---------------------------------------------------------------------------------------------
# Real time: the test as a 1 kHz plant that drops 10 % of the sensor messages
# ---------------------------------------------------------------------------------------------

def test_real_time_with_dropped_messages_then_a_dead_force_publisher(tmp_path):
    files = params_files('nominal', [str(config_path('realtime.yaml'))])
    # The shipped watchdog_periods (100: 0.1 s at 1 kHz) never tripped in 4 undisturbed 6 s
    # runs, but other work loading this 2-core machine stalled a process for up to 0.5 s:
    # the test allows 1.5 s.
    periods = 1500
    # On a loaded machine the 1 kHz loop's round trip reaches 10-20 ms, and the PI then
    # overshoots up to 10x at contact (0.52 N seen from 50 mN, which trips force_limit as it
    # should); 20 mN keeps that below the limit, so the test sees the drops, not the latency.
    setpoint = 0.02
    extra = {OBSERVER: ['use_sim_time:=false'],
             CONTROLLER: ['use_sim_time:=false', f'watchdog_periods:={periods}',
                          f'force_setpoint:={setpoint!r}']}
    procs = {node: _start(node, files, extra[node], tmp_path / f'{node}.log')
             for node in (OBSERVER, CONTROLLER)}
    rig = Probe(publish=('position', 'velocity', 'force'), record=('voltage_command',))
    plant_values = params.load_params(params.NODE_PLANT, files)
    limit = params.load_params(CONTROLLER, files)['force_limit']
    timeout = periods * 1e-3
    period = 1.0 / plant_values['control_rate']
    rng = np.random.default_rng(1)
    log = {'force': [], 'voltage': []}
    try:
        rig.wait(lambda: all(rig.pub[n].get_subscription_count() >= 2 for n in rig.pub)
                 and rig.node.count_publishers('voltage_command'), 30.0, 'the nodes')
        plant = PiezoPlant(config_from_params(plant_values))
        voltages = rig.data['voltage_command']
        dropped = {name: 0 for name in rig.pub}
        sent = {'n': 0, 'force_stamp': 0}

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
                    plant.step(voltages[-1] if voltages else plant_values['initial_voltage'])
                sample = plant.sample()
                stamp = origin + int(round(k * period * 1e9))
                for name, value in (('position', sample.position),
                                    ('velocity', sample.velocity), ('force', sample.force)):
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
        count = len(voltages)
        run(timeout + 0.7, drop=0.0, silent=('force',))
        safe_at = [t for t, v in zip(rig.arrival_ns['voltage_command'][count:], voltages[count:])
                   if v == SAFE]
        assert safe_at, 'no safe voltage after the force stopped'
        delay = (safe_at[0] - sent['force_stamp']) * 1e-9
        assert timeout <= delay < timeout + 0.5, delay
        print(f'[observed] real time, force publisher dead: safe voltage after '
              f'{delay * 1e3:.0f} ms (watchdog {timeout * 1e3:.0f} ms)')
        rig.wait_status(SAFETY, 2, ['stale force'], last_force)
        assert log['force'][-1] < 0.5 * setpoint  # the stage retracted
        ok, message = rig.reset()
        assert not ok and 'stale force' in message
        # 3. It comes back: reset (retried while samples flow: a loaded machine may delay the
        # observer's first estimate), and control again.
        for _ in range(20):
            run(0.05, drop=0.0)
            ok, message = rig.reset()
            if ok:
                break
        assert ok, message
        run(1.0)
        assert np.mean(log['force'][-200:]) == pytest.approx(setpoint, rel=2e-2)
        assert all(VMIN <= v <= VMAX and math.isfinite(v) for v in voltages)
        print(f'[observed] real time after reset: mean force {np.mean(log["force"][-200:]):.4f}'
              f' N, voltages {min(voltages):.2f}..{max(voltages):.2f} V')
        assert max(log['force']) < limit
    finally:
        rig.close()
        codes = bringup.stop(procs)
    assert codes == {OBSERVER: 0, CONTROLLER: 0}, codes


# ---------------------------------------------------------------------------------------------
# The three real nodes: a physical force overshoot through the limit, a killed controller
# ---------------------------------------------------------------------------------------------

def test_real_overshoot_and_a_killed_controller_in_the_full_loop(tmp_path):
    files = params_files('nominal')
    limit = 0.07
    common = ['use_sim_time:=true']
    controller_args = common + ['desired_damping:=1.0', f'force_limit:={limit!r}']
    rig = Probe(record=('force', 'voltage_command'), sensors_subscribed=True, flow_control=True)
    plant_args = common + ['startup_subscribers:=3', 'resend_timeout:=0.3',
                           'wait_for_recorder:=true']
    procs = {
        OBSERVER: _start(OBSERVER, files, common, tmp_path / 'observer.log'),
        CONTROLLER: _start(CONTROLLER, files, controller_args, tmp_path / 'controller.log'),
    }
    force = rig.data['force']  # nominal scenario: no sensor noise, no bias
    voltages = rig.data['voltage_command']
    try:
        # The rig sees every message: it hears the controller before the plant starts (which
        # waits for the rig's sensor subscriptions) and holds the plant back as a recorder does.
        subscription = rig.subs['voltage_command']
        rig.wait(lambda: subscription.get_publisher_count() >= 1, 40.0, 'the controller')
        rig.start_flow()
        procs[params.NODE_PLANT] = _start(params.NODE_PLANT, files, plant_args,
                                          tmp_path / 'plant.log')
        # 1. Desired damping 1 N s/m: the approach overshoots (to 0.094 N offline) through
        # the 0.07 N limit; the controller retracts on the first sample above it.
        rig.wait_status(SAFETY, 2, ['above force_limit 0.07 N'], 0.0, timeout=40.0)
        rig.wait(lambda: len(force) > 300, 10.0, '300 steps')
        period_ns = rig.stamps[1] - rig.stamps[0]
        assert rig.stamps[:300] == [k * period_ns for k in range(300)], 'a sample was lost'
        assert len(voltages) >= 300
        trip = next(i for i, f in enumerate(force) if f > limit)
        rise = max(np.diff(force[:trip + 1]))  # the largest force increase in one period
        assert max(force[:300]) <= limit + rise, (max(force[:300]), limit, rise)
        assert force[trip + 1] < force[trip]  # the retract acts within one period
        assert all(v == SAFE for v in voltages[trip:300])
        print(f'[observed] overshoot: first sample above the limit {force[trip]:.5f} N, max '
              f'{max(force[:300]):.5f} N <= limit + one-period rise {limit + rise:.5f} N; next '
              f'sample {force[trip + 1]:.5f} N')
        # 2. A well-damped law, reset: normal control reaches the setpoint.
        assert rig.set_parameters(f'/{CONTROLLER}', [Parameter('desired_damping',
                                                               value=8.0)])[0].successful
        ok, message = rig.reset()
        assert ok, message
        start = len(force)
        rig.wait(lambda: len(force) > start + 1500, 30.0, '1500 steps after the reset')
        assert force[-1] == pytest.approx(F_D, rel=1e-3)
        # 3. Kill the controller mid-run; the plant waits (lockstep) and re-sends the step to
        # the restarted one, which controls from scratch.
        procs[CONTROLLER].kill()
        procs[CONTROLLER].wait()
        time.sleep(0.05)
        killed_at, commands = len(force), len(voltages)
        time.sleep(0.5)
        assert len(voltages) == commands  # no command without a controller: the plant waits
        restart_args = common + ['desired_damping:=8.0', f'force_limit:={limit!r}']
        procs[CONTROLLER] = _start(CONTROLLER, files, restart_args, tmp_path / 'controller2.log')
        rig.wait(lambda: len(force) > killed_at + 1500, 40.0, '1500 steps after the restart')
        after = np.array(force[killed_at:])
        assert after.max() < limit and after[-1] == pytest.approx(F_D, rel=1e-3)
        assert all(VMIN <= v <= VMAX and math.isfinite(v) for v in voltages)
        assert 'sending the step again' in (tmp_path / 'plant.log').read_text()
        print(f'[observed] controller killed: no command for 0.5 s, after restart max force '
              f'{after.max():.5f} N, final {after[-1]:.5f} N')
        errors = [s for s in rig.statuses(SAFETY, 0.0) if s.level == bytes([2])]
        assert all('0.07 N' in s.message for s in errors)  # no other fault than the overshoot
    finally:
        rig.close()
        codes = bringup.stop(procs)
    assert codes == {OBSERVER: 0, CONTROLLER: 0, params.NODE_PLANT: 0}, codes
