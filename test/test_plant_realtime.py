"""
The real-time plant process applies the command answering the sample ``transport_delay`` old.

The test answers every sample of a real-time ``plant_sim`` at once, with the safe voltage
(the stage stays at rest) and an effort that names the sample it answers. Each sample's
``joint_states`` carries in ``effort`` the effort of the command the plant applies over the
period that starts with it, so the rule is checked by stamps, not by timing: the command
applied from sample j on answers sample j - D, or, when that answer was not in at its tick (a
miss), it is the one applied from sample j - 1 on (held). Never a newer one, whatever the
latencies.
"""

import math
import subprocess
import time

from piezo_force_control import params
from piezo_force_control.messages import cdr, topics
from piezo_force_control.nodes.qos import CONTROL_QOS
from piezo_sim.bringup import processes
from piezo_sim.offline.runner import ideal_sensors, params_files
import pytest

pytest.importorskip('rclpy')
from ros_helpers import Probe  # noqa: E402, I100
from sensor_msgs.msg import JointState  # noqa: E402

pytestmark = pytest.mark.ros

DELAY = 2  # periods
RATE = 200.0  # Hz: slow enough that most answers are in time on a loaded machine
SAMPLES = 200
TIMEOUT = 60.0  # s: bounds a failure only


def _code(stamp_ns, first_ns):
    """Return the effort (N) naming a sample: its stamp in ms after the first (exact)."""
    return (stamp_ns - first_ns) * 1e-6


def test_the_real_time_plant_applies_each_command_exactly_transport_delay_late(tmp_path):
    extra = ['lockstep:=false', f'control_rate:={RATE!r}', f'transport_delay:={DELAY}',
             'startup_subscribers:=0',
             'use_sim_time:=false']
    log = open(tmp_path / 'plant_sim.log', 'w', encoding='utf-8')
    plant = subprocess.Popen(
        processes.node_command(params.NODE_PLANT, params_files('nominal', [ideal_sensors()]),
                               extra), stdout=log, stderr=subprocess.STDOUT)
    log.close()
    probe = Probe(publish=['command'])
    raw = []  # (stamp, effort) of every joint_states, from its bytes
    probe.node.create_subscription(
        JointState, topics.JOINT_STATES.name,
        lambda data: raw.append((cdr.stamp(data), cdr.joint_state_effort(data))), CONTROL_QOS,
        raw=True)
    try:
        answered = 0
        first = None
        deadline = time.monotonic() + TIMEOUT
        while len(raw) < SAMPLES:
            assert time.monotonic() < deadline, f'only {len(raw)} samples in {TIMEOUT} s'
            assert plant.poll() is None, 'plant_sim died'
            for stamp, _ in list(raw)[answered:]:
                first = stamp if first is None else first
                probe.publish('command', (-20.0, _code(stamp, first), 0.0), stamp)
                answered += 1
            time.sleep(0.0002)
    finally:
        probe.close()
        plant.terminate()
        plant.wait(timeout=20)
    samples = list(raw)[:answered]
    # One sample per tick, none lost (reliable QoS, 200 Hz): the j-th sample is tick j. The
    # stamps' spacing says nothing here: a late timer tick is still one tick.
    stamps = [stamp for stamp, _ in samples]
    applied = exact = 0
    for j in range(DELAY + 1, len(samples)):
        effort, before = samples[j][1], samples[j - 1][1]
        due = _code(stamps[j - DELAY], stamps[0])
        if math.isnan(effort):
            assert math.isnan(before), f'sample {j}: no command after one was applied'
            continue
        applied += 1
        exact += effort == due
        assert effort == due or effort == before, (
            f'sample {j}: the command applied answers {effort} ms, due {due} ms '
            f'or held {before} ms')
    assert exact >= 1 and applied >= SAMPLES // 2, (exact, applied)
