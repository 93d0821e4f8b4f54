"""The one list of a run's processes (``launch_plan``), which the launch file and bringup start."""

import sys

from piezo_force_control import params
from piezo_force_control.resources import config_path
from piezo_sim.bringup import launch_plan
from piezo_sim.bringup.processes import process_command, typed_overrides
from piezo_sim.offline.runner import BASE_FILES
import pytest
import yaml

SCENARIO = 'disturbance_20hz'


def by_name(processes):
    return {p.name: p for p in processes}


def test_a_simulation_is_observer_controller_and_plant_last_with_the_scenario_files():
    processes = launch_plan.plan(SCENARIO, 'pi', 0.3)
    assert [p.name for p in processes] == [params.NODE_OBSERVER, params.NODE_CONTROLLER,
                                           params.NODE_PLANT]
    assert launch_plan.stage_process(processes).name == params.NODE_PLANT
    expected_files = [str(config_path(name)) for name in BASE_FILES] + [
        str(config_path('scenarios', f'{SCENARIO}.yaml'))]
    for process in processes:
        assert list(process.files) == expected_files  # load order: base, then scenario
        assert process.parameters['use_sim_time'] is True  # lockstep runs on /clock
    nodes = by_name(processes)
    assert nodes[params.NODE_CONTROLLER].parameters['mode'] == 'pi'
    plant = nodes[params.NODE_PLANT].parameters
    assert plant['end_time'] == 0.3 and plant['exit_at_end'] is True  # the plant ends the run
    # every other process subscribes to force and joint_states
    assert plant['startup_subscribers'] == len(processes) - 1


def test_a_recorded_run_starts_the_recorder_first_and_the_plant_waits_for_it():
    processes = launch_plan.plan(SCENARIO, None, 0.3, bag='/tmp/x')
    assert processes[0].name == params.NODE_RECORDER
    nodes = by_name(processes)
    plant = nodes[params.NODE_PLANT].parameters
    assert plant['startup_subscribers'] == len(processes) - 1
    assert plant['wait_for_recorder'] is True
    recorder = nodes[params.NODE_RECORDER].parameters
    assert recorder['bag_path'] == '/tmp/x' and recorder['scenario'] == SCENARIO
    assert recorder['controller'] == 'proposed'  # the controller's default law, no file sets one
    assert 'mode' not in nodes[params.NODE_CONTROLLER].parameters


@pytest.mark.parametrize('bag, realtime, together, readers', [
    (None, False, (params.NODE_CONTROLLER, params.NODE_OBSERVER), 1),
    ('/tmp/x', False, (params.NODE_CONTROLLER, params.NODE_OBSERVER, params.NODE_RECORDER), 1),
    ('/tmp/x', True, (params.NODE_CONTROLLER, params.NODE_OBSERVER), 2),  # its own process
])
def test_composed_the_stage_waits_for_one_reader_per_process(bag, realtime, together, readers):
    # Lockstep composes the recorder with the loop's nodes, real time keeps it apart: the
    # plant waits for one subscription of each sensor topic per process that reads it.
    assert launch_plan.composed_nodes(True, bag is not None, realtime) == together
    processes = launch_plan.plan(SCENARIO, None, 0.3, bag=bag, realtime=realtime, compose=True)
    assert by_name(processes)[params.NODE_PLANT].parameters['startup_subscribers'] == readers
    assert launch_plan.composed_nodes(False, True, False) == ()


def test_an_excitation_composes_excite_and_the_recorder_in_lockstep():
    assert launch_plan.composed_nodes(True, True, False, excite=True) == (
        params.NODE_EXCITE, params.NODE_RECORDER)
    assert launch_plan.composed_nodes(True, False, False, excite=True) == ()  # nothing to join
    for compose, readers in ((False, 2), (True, 1)):
        nodes = by_name(launch_plan.plan('nominal', None, 1.0, excite=True, bag='/tmp/x',
                                         compose=compose))
        assert nodes[params.NODE_PLANT].parameters['startup_subscribers'] == readers
        assert nodes[params.NODE_EXCITE].parameters['excite.command_subscribers'] == readers
        # No controller to wait for: the recorder is ready once its subscriptions match (it
        # waited for its 10 s cap).
        assert nodes[params.NODE_RECORDER].parameters['wait_for_controller'] is False
    recorded = by_name(launch_plan.plan('nominal', None, 1.0, bag='/tmp/x'))
    assert recorded[params.NODE_RECORDER].parameters['wait_for_controller'] is True


@pytest.mark.parametrize('scenario, files, overrides, expected', [
    ('nominal', ['sensors/ideal.yaml'], None, True),  # the paper's sensors: exact
    ('nominal', [], None, None),  # the default realistic sensors: noise, filter, resolution
    ('sensor_stuck', ['sensors/ideal.yaml'], None, None),  # exact sensors, but a fault
    ('nominal', ['sensors/ideal.yaml'], {params.NODE_PLANT: {'sensor.force_bias': 1e-3}}, None),
    ('nominal', ['sensors/ideal.yaml'],
     {params.NODE_RECORDER: {'truth_from_measured': False}}, False),  # the user's word wins
])
def test_the_recorder_takes_the_truth_from_the_measured_topics_only_with_exact_sensors(
        scenario, files, overrides, expected):
    processes = launch_plan.plan(scenario, 'pi', 0.3, bag='/tmp/x', overrides=overrides,
                                 extra_files=[str(config_path(f)) for f in files])
    recorder = by_name(processes)[params.NODE_RECORDER].parameters
    assert recorder.get('truth_from_measured') is expected


def test_real_time_loads_realtime_yaml_after_the_scenario_and_takes_its_law():
    processes = launch_plan.plan(SCENARIO, None, 1.0, realtime=True, bag='/tmp/x')
    realtime = str(config_path('realtime.yaml'))
    controller = by_name(processes)[params.NODE_CONTROLLER]
    assert controller.files[-1] == realtime
    assert controller.parameters['use_sim_time'] is False
    with open(realtime, encoding='utf-8') as stream:
        written = yaml.safe_load(stream)['force_controller']['ros__parameters']['mode']
    assert by_name(processes)[params.NODE_RECORDER].parameters['controller'] == written


def test_the_emulator_stage_is_emulator_first_bridge_last_on_one_port():
    processes = launch_plan.plan('nominal', None, 3.0, stage='emulator', port=50123)
    assert processes[0].name == launch_plan.EMULATOR and not processes[0].ros
    assert launch_plan.stage_process(processes).name == params.NODE_BRIDGE == processes[-1].name
    arguments = list(processes[0].arguments)
    assert arguments[arguments.index('--port') + 1] == '50123'
    bridge = processes[-1].parameters
    assert (bridge['host'], bridge['port'], bridge['duration']) == ('127.0.0.1', 50123, 3.0)
    # the emulator simulates the same stage: the same params files
    files = [arguments[i + 1] for i, a in enumerate(arguments) if a == '--params']
    assert files == list(processes[-1].files)
    assert not any(p.name == params.NODE_PLANT for p in processes)


def test_an_identification_run_has_no_loop_and_the_object_out_of_reach():
    processes = launch_plan.plan('nominal', None, 1.0, excite=True)
    assert [p.name for p in processes] == [params.NODE_EXCITE, params.NODE_PLANT]
    plant = processes[-1].parameters
    assert plant['environment.contact_position'] == 1.0
    assert plant['startup_subscribers'] == 1
    touching = launch_plan.plan('nominal', None, 1.0, excite=True, contact=True)
    assert 'environment.contact_position' not in touching[-1].parameters


def test_overrides_win_and_name_only_nodes_of_the_run():
    processes = launch_plan.plan('nominal', 'pi', 1.0, overrides={
        params.NODE_CONTROLLER: {'mode': 'adrc'}, params.NODE_BRIDGE: {'realtime_priority': 80}})
    assert by_name(processes)[params.NODE_CONTROLLER].parameters['mode'] == 'adrc'
    assert params.NODE_BRIDGE not in by_name(processes)


def test_an_unknown_stage_is_refused():
    with pytest.raises(ValueError, match='stage'):
        launch_plan.plan(stage='moon')


@pytest.mark.parametrize('value', [True, False, 3, 0.3, 1e-05, 2.5e9, 'pi_gcs',
                                   ['/force', '/diagnostics:diagnostic_msgs/msg/Diag'],
                                   [0.5, 1.0]])
def test_a_parameter_reaches_the_command_line_as_the_yaml_of_its_value(value):
    process = launch_plan.Process('force_controller', ('a.yaml',), {'x': value})
    arguments = process.ros_arguments()
    assert arguments[:3] == ['--ros-args', '--params-file', 'a.yaml']
    name, _, text = arguments[4].partition(':=')
    assert name == 'x'
    assert yaml.safe_load(text) == value or float(text) == value  # '1e-05': rcl reads a double


def test_bringup_starts_each_process_of_the_plan_as_python_m_its_module():
    process = by_name(launch_plan.plan('nominal', 'pi', 0.5))[params.NODE_PLANT]
    command = process_command(process)
    assert command[:3] == [sys.executable, '-m', 'piezo_sim.plant.node']
    assert command[3:] == process.ros_arguments()
    assert typed_overrides({'plant_sim': ['seed:=3', 'end_time:=0.5', 'frame_id:=a']}) \
        == {'plant_sim': {'seed': 3, 'end_time': 0.5, 'frame_id': 'a'}}
