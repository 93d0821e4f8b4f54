"""
A real-time bag replayed through the offline twin gives the bag's commands, to the last digit.

``bringup --realtime`` runs PI through ``plant_sim`` (real time, one period of delay, the
20 Hz disturbance) for 1 s with a recorder, at 200 Hz so that the recorder keeps every sample
on a loaded machine (the replay needs them all). The twin
takes the bag's timing (stamps, which answers the gate applied: the effort reports) and runs
the same parameter sets: every command the controller sent is the twin's. PI uses neither
the observer nor the estimator, so the bag's timing is all the twin needs (the proposed
law's observer and estimator also depend on when each node's subscriptions matched, which a
bag does not record).
"""

import numpy as np
from piezo_force_control import params
from piezo_sim import bringup
from piezo_sim.runner import System
from piezo_sim.twin import realtime_params, schedule_from_bag, simulate_realtime
import pytest

pytest.importorskip('rclpy')
pytestmark = [pytest.mark.ros, pytest.mark.slow]


RATE = 200.0  # Hz
NODES = (params.NODE_PLANT, params.NODE_OBSERVER, params.NODE_CONTROLLER)
# realtime.yaml's other laws' gains are for 1 kHz; at 200 Hz they must stay valid (PI runs).
SLOWER = {'control_rate': RATE, 'sliding_gain': 300.0, 'adrc.controller_bandwidth': 100.0}


def _overrides(node):
    return {name: value for name, value in SLOWER.items()
            if node == params.NODE_CONTROLLER or name == 'control_rate'}


def test_a_real_time_bag_replays_to_its_commands(tmp_path):
    bag = tmp_path / 'bag'
    result = bringup.run('disturbance_20hz', 'pi', 1.0, bag=str(bag), log_dir=str(tmp_path),
                         realtime=True, expect_fault=True,
                         overrides={node: [f'{name}:={value!r}'
                                           for name, value in _overrides(node).items()]
                                    for node in NODES})
    assert result.ok, result  # a fault (a loaded machine: misses) is replayed like the rest
    values = realtime_params('disturbance_20hz', 'pi',
                             overrides={node: _overrides(node) for node in NODES})
    controller = values[params.NODE_CONTROLLER]
    recorded = schedule_from_bag(bag, controller['transport_delay'],
                                 controller['safe_voltage'])
    schedule = recorded.schedule
    # The recorder was ready before the first tick. A late tick moves the stage for the
    # whole periods since the last one, so 1 s of the stage's time is at most 200 ticks;
    # a sample lost from the bag would make the replay's stage move differently (the commands
    # below would differ).
    assert 100 <= len(schedule) <= 200
    answered = np.isfinite(recorded.voltage)
    assert answered.mean() > 0.5
    run = simulate_realtime(System.from_params(values), schedule)
    replayed = np.asarray([run.commands.get(int(stamp), (np.nan, np.nan))[0]
                           for stamp in schedule.stamps])
    # The answers to the last D samples are never applied (the stage stops first): the
    # controller may answer those again with the safe voltage once the samples stop.
    answered[-controller['transport_delay']:] = False
    np.testing.assert_array_equal(replayed[answered], recorded.voltage[answered])
    # The gate's decisions are the bag's too: what the twin's plant applied from each sample
    # on is what the real plant reported.
    reported = np.isfinite(recorded.applied)
    np.testing.assert_array_equal(run.trace.effort[reported], recorded.applied[reported])
    assert [run.fault] == (result.faults or [''])
