"""
``evaluate`` of a real-time bag: a short ``bringup --realtime`` run through ``plant_sim``.

The expectations come from the raw messages (the ``mcap`` reader and rosbags' CDR
deserialiser, not :mod:`piezo_force_control.evaluation`) and from the params files (the law
that runs), never from the evaluation's own output.
"""

import json
from pathlib import Path

from mcap.reader import make_reader
import numpy as np
from piezo_force_control import params
from piezo_force_control.evaluation import cli
from piezo_force_control.evaluation.bag import custom_data
from piezo_force_control.resources import config_path
from piezo_sim.bringup import cli as bringup
from piezo_sim.offline.runner import params_files
import pytest
from rosbags.typesys import get_typestore, Stores

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STORE = get_typestore(Stores.ROS2_JAZZY)
SCENARIO = 'disturbance_20hz'
SECONDS = 3.0  # of wall time: under load the recorder may miss the first second or more


def raw_stamped(bag: Path, topic: str) -> dict[int, float]:
    """Return {header stamp ns: force z (N)} of a WrenchStamped topic, read from the MCAP file."""
    out: dict[int, float] = {}
    (path,) = bag.glob('*.mcap')
    with open(path, 'rb') as stream:
        for _, channel, message in make_reader(stream).iter_messages(topics=[topic]):
            msg = STORE.deserialize_cdr(message.data, 'geometry_msgs/msg/WrenchStamped')
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            out.setdefault(stamp, msg.wrench.force.z)
    return out


def test_a_real_time_bag_gives_finite_metrics_from_its_start_and_names_the_law_that_ran(
        tmp_path):
    bag, logs = tmp_path / 'bag', tmp_path / 'logs'
    result = bringup.run(SCENARIO, None, SECONDS, bag=str(bag), log_dir=str(logs),
                         realtime=True, expect_fault=True, run_timeout=300.0)
    assert result.error == '' and bag.is_dir(), (result.error, result.returncodes)
    files = params_files(SCENARIO, [str(config_path('realtime.yaml'))])
    ran = params.load_params(params.NODE_CONTROLLER, files)['mode']
    assert ran == 'proposed_discrete'  # what config/realtime.yaml says today
    custom = custom_data(bag)
    assert custom['clock'] == 'system'

    out = tmp_path / 'out'
    assert cli.main([str(bag), '--out', str(out)]) == 0
    (rec,) = json.loads((out / 'metrics.json').read_text())
    assert rec['controller'] == ran
    assert rec['controller_source'] in ('force_controller', 'metadata')
    if rec['controller_source'] == 'force_controller':
        assert custom['controller.mode'] == ran
    assert rec['clock'] == 'system' and rec['force_source'] == 'ground_truth'

    # Independently: the samples are the force stamps; t counts from the first; the judged
    # force is sim/contact_force at those stamps; the run lasts to the last sample plus the
    # first spacing; a wall-clock run of 2 s or more is judged from 1 s to its end, a shorter
    # one over its second half.
    forces = raw_stamped(bag, '/force')
    truth = raw_stamped(bag, '/sim/contact_force')
    stamps = np.array(sorted(forces), dtype=np.int64)
    seconds = (stamps - stamps[0]) / 1e9
    length = seconds[-1] + seconds[1]
    assert length >= 0.5 * SECONDS  # the plant runs SECONDS from its start, the recorder longer
    setpoint = float(custom['force_setpoint'])
    have = np.array([stamp in truth for stamp in stamps.tolist()])
    start = 1.0 if length >= 2.0 else length / 2
    inside = have & (seconds >= start) & (seconds < length)
    error = np.array([truth[s] for s in stamps[inside].tolist()]) - setpoint
    assert error.size > 50
    assert rec['steady_window_s'] == [pytest.approx(start), pytest.approx(length)]
    assert rec['rms_force_error_N'] == pytest.approx(np.sqrt(np.mean(error ** 2)), rel=1e-12)
    assert rec['max_force_error_N'] == pytest.approx(np.max(np.abs(error)), rel=1e-12)
    assert rec['mean_force_error_N'] == pytest.approx(np.mean(error), rel=1e-9, abs=1e-15)
    assert (out / 'bag.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
