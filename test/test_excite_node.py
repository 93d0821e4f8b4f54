"""The ``excite`` node against ``plant_sim`` over DDS (lockstep) equals the offline run."""

import numpy as np
from piezo_force_control import params
from piezo_force_control.evaluation.bag import read_trace
from piezo_sim.bringup import cli as bringup
from piezo_sim.bringup.excite_run import excite_values, simulate_excitation
from piezo_sim.offline.runner import params_files
import pytest

pytest.importorskip('rclpy')

pytestmark = pytest.mark.ros

SHORT = {'excite.sine_duration': 0.1, 'excite.sine_frequency': 20.0,
         'excite.step_duration': 0.05, 'excite.chirp_duration': 0.05}


@pytest.mark.parametrize('compose', [False, True], ids=['separate', 'composed'])
def test_excite_run_through_the_nodes_equals_the_offline_run(tmp_path, compose):
    # composed: the recorder in excite's process takes the samples and commands from it.
    duration = 0.25  # 2500 steps: every segment, then the rest
    bag = tmp_path / 'free'
    assignments = [f'{name}:={value!r}' for name, value in SHORT.items()]
    result = bringup.run('nominal', None, duration, bag=str(bag),
                         log_dir=str(tmp_path / 'logs'), startup_timeout=60, run_timeout=180,
                         excite=True, overrides={params.NODE_EXCITE: assignments},
                         compose=compose)
    assert result.ok, result
    assert set(result.returncodes) == ({params.NODE_EXCITE, params.NODE_PLANT} if compose else
                                       {params.NODE_EXCITE, params.NODE_PLANT,
                                        params.NODE_RECORDER})
    ros = read_trace(bag, setpoint=0.0)
    plant = params.load_params(params.NODE_PLANT, params_files('nominal'),
                               {'environment.contact_position': 1.0})
    offline = simulate_excitation(plant, excite_values(plant, SHORT), duration)
    assert len(ros) == len(offline) == 2500
    for name in ('voltage', 'position', 'velocity', 'force'):
        assert np.array_equal(getattr(ros, name), getattr(offline, name)), name
    assert np.ptp(offline.voltage) > 100.0  # the sine swept the range: not a trivial twin
