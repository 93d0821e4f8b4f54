"""
Launch the simulated stage, the disturbance observer and the force controller (ROS installs).

    ros2 launch piezo_force_control force_control.launch.py scenario:=disturbance_20hz mode:=pi

    ros2 launch piezo_force_control force_control.launch.py stage:=pi_gcs host:=192.168.0.10

Arguments: ``scenario`` (nominal, deviation_20, disturbance_1hz, disturbance_20hz or a task
scenario: any config/scenarios/<id>.yaml), ``mode`` (proposed, impedance, pi, adrc,
proposed_discrete, proposed_2dof; default proposed, on a stage what config/realtime.yaml says),
``duration`` (s of sim time, on a stage s of wall time; 0: run until stopped), ``record``
(true: also start bag_recorder) and ``bag_path``; ``stage``: ``sim`` (plant_sim, lockstep),
``emulator`` (stage_emulator + stage_bridge on ``port``) or ``pi_gcs`` (stage_bridge on the
PI controller at ``host``:``port``), both in real time with config/realtime.yaml. The params
files are the ones the offline runner and ``bringup`` load: config/hysteresis_identified.yaml,
config/pi_tuned.yaml, config/adrc_tuned.yaml, config/two_dof_tuned.yaml and
config/scenarios/<scenario>.yaml (then config/realtime.yaml on a stage). This file mirrors
``bringup`` (piezo_sim/bringup.py, ``--stage``), which does the same where ``ros2 launch`` is
not installed; unlike bringup it uses the fixed ``port`` (default 50000) for the emulator and
lets the bridge's ``duration`` end the run (from the moment the nodes subscribed); a bridge
that starts before the emulator listens exits with code 3 (start it again).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = 'piezo_force_control'


def _is(stage, *names):
    """Return a condition: the ``stage`` argument is one of ``names``."""
    return IfCondition(PythonExpression(["'", stage, "' in ", repr(names)]))


def generate_launch_description():
    """Return the launch description of the nodes (plant or stage bridge, optional recorder)."""
    config = os.path.join(get_package_share_directory(PACKAGE), 'config')
    scenario = LaunchConfiguration('scenario')
    stage = LaunchConfiguration('stage')
    scenario_file = PathJoinSubstitution([config, 'scenarios',
                                          PythonExpression(["'", scenario, "' + '.yaml'"])])
    files = [os.path.join(config, 'hysteresis_identified.yaml'),
             os.path.join(config, 'pi_tuned.yaml'), os.path.join(config, 'adrc_tuned.yaml'),
             os.path.join(config, 'two_dof_tuned.yaml'), scenario_file]
    realtime = os.path.join(config, 'realtime.yaml')
    on_stage = PythonExpression(["'", stage, "' != 'sim'"])
    # On a stage: real time (realtime.yaml last), system time, the mode only where given.
    stage_files = [*files, realtime]
    sim_time = {'use_sim_time': ParameterValue(PythonExpression(["'", stage, "' == 'sim'"]),
                                               value_type=bool)}
    record = LaunchConfiguration('record')
    duration = ParameterValue(LaunchConfiguration('duration'), value_type=float)
    mode = LaunchConfiguration('mode')  # '': proposed in lockstep, realtime.yaml's pi on a stage
    sim_mode = PythonExpression(["'", mode, "' or 'proposed'"])
    stage_mode = PythonExpression(["'", mode, "' or 'pi'"])
    port = ParameterValue(LaunchConfiguration('port'), value_type=int)
    bridge_host = PythonExpression(["'127.0.0.1' if '", stage, "' == 'emulator' else '",
                                    LaunchConfiguration('host'), "'"])
    subscribers = PythonExpression(["3 if '", record, "' == 'true' else 2"])
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='nominal',
                              description='Paper scenario (config/scenarios/<id>.yaml)'),
        DeclareLaunchArgument('mode', default_value='',
                              description='Control law: proposed, impedance, pi, '
                              'proposed_discrete, adrc (default: proposed; pi on a stage)'),
        DeclareLaunchArgument('stage', default_value='sim',
                              description='sim (plant_sim), emulator (stage_emulator + '
                              'stage_bridge) or pi_gcs (stage_bridge on a PI controller)'),
        DeclareLaunchArgument('host', default_value='127.0.0.1',
                              description='stage pi_gcs: address of the PI controller'),
        DeclareLaunchArgument('port', default_value='50000',
                              description='stage emulator / pi_gcs: GCS TCP port'),
        DeclareLaunchArgument('duration', default_value='0.0',
                              description='Sim time to run in s (0: until stopped)'),
        DeclareLaunchArgument('record', default_value='false',
                              description='Also record a bag with bag_recorder'),
        DeclareLaunchArgument('bag_path', default_value='piezo_force_control_bag',
                              description='Folder of the recorded bag'),
        Node(package=PACKAGE, executable='bag_recorder', name='bag_recorder',
             parameters=[sim_time, {'bag_path': LaunchConfiguration('bag_path')}],
             condition=IfCondition(record), output='screen'),
        # the simulator, in lockstep
        Node(package=PACKAGE, executable='disturbance_observer', name='disturbance_observer',
             parameters=[*files, sim_time], condition=_is(stage, 'sim'), output='screen'),
        Node(package=PACKAGE, executable='force_controller', name='force_controller',
             parameters=[*files, sim_time, {'mode': sim_mode}], condition=_is(stage, 'sim'),
             output='screen'),
        Node(package=PACKAGE, executable='plant_sim', name='plant_sim',
             parameters=[*files, sim_time, {'end_time': duration},
                         {'wait_for_recorder': ParameterValue(record, value_type=bool)},
                         {'startup_subscribers': ParameterValue(subscribers, value_type=int)}],
             condition=_is(stage, 'sim'), output='screen'),
        # a stage, in real time: the emulator (stage emulator only) and the bridge
        ExecuteProcess(cmd=['stage_emulator', '--port', LaunchConfiguration('port'),
                            '--rdt-port', '-1', '--params', realtime, '--params',
                            scenario_file],
                       condition=_is(stage, 'emulator'), output='screen'),
        Node(package=PACKAGE, executable='disturbance_observer', name='disturbance_observer',
             parameters=[*stage_files, sim_time], condition=IfCondition(on_stage),
             output='screen'),
        Node(package=PACKAGE, executable='force_controller', name='force_controller',
             parameters=[*stage_files, sim_time, {'mode': stage_mode}],
             condition=IfCondition(on_stage), output='screen'),
        Node(package=PACKAGE, executable='stage_bridge', name='stage_bridge',
             parameters=[*stage_files, {'driver': 'pi_gcs', 'host': bridge_host, 'port': port,
                                        'duration': duration},
                         {'startup_subscribers': ParameterValue(subscribers, value_type=int)}],
             condition=IfCondition(on_stage), output='screen'),
    ])
