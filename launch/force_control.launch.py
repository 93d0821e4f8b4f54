"""
Launch the simulated stage, the disturbance observer and the force controller (ROS installs).

    ros2 launch piezo_force_control force_control.launch.py scenario:=disturbance_20hz mode:=pi

Arguments: ``scenario`` (nominal, deviation_20, disturbance_1hz, disturbance_20hz or a task
scenario: any config/scenarios/<id>.yaml), ``mode`` (proposed, impedance, pi, proposed_2dof),
``duration`` (s of sim time, 0: run until stopped), ``record`` (true: also start bag_recorder)
and ``bag_path``. The params files are the ones the offline runner and ``bringup`` load:
config/hysteresis_identified.yaml, config/pi_tuned.yaml, config/two_dof_tuned.yaml and
config/scenarios/<scenario>.yaml. This file mirrors ``bringup`` (piezo_sim/bringup.py), which
does the same where ``ros2 launch`` is not installed.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = 'piezo_force_control'


def generate_launch_description():
    """Return the launch description of the three nodes (and the optional recorder)."""
    config = os.path.join(get_package_share_directory(PACKAGE), 'config')
    scenario = LaunchConfiguration('scenario')
    files = [os.path.join(config, 'hysteresis_identified.yaml'),
             os.path.join(config, 'pi_tuned.yaml'),
             os.path.join(config, 'two_dof_tuned.yaml'),
             PathJoinSubstitution([config, 'scenarios',
                                   PythonExpression(["'", scenario, "' + '.yaml'"])])]
    sim_time = {'use_sim_time': True}
    record = LaunchConfiguration('record')
    duration = ParameterValue(LaunchConfiguration('duration'), value_type=float)
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='nominal',
                              description='Paper scenario (config/scenarios/<id>.yaml)'),
        DeclareLaunchArgument('mode', default_value='proposed',
                              description='Control law: proposed, impedance or pi'),
        DeclareLaunchArgument('duration', default_value='0.0',
                              description='Sim time to run in s (0: until stopped)'),
        DeclareLaunchArgument('record', default_value='false',
                              description='Also record a bag with bag_recorder'),
        DeclareLaunchArgument('bag_path', default_value='piezo_force_control_bag',
                              description='Folder of the recorded bag'),
        Node(package=PACKAGE, executable='bag_recorder', name='bag_recorder',
             parameters=[sim_time, {'bag_path': LaunchConfiguration('bag_path')}],
             condition=IfCondition(record), output='screen'),
        Node(package=PACKAGE, executable='disturbance_observer', name='disturbance_observer',
             parameters=[*files, sim_time], output='screen'),
        Node(package=PACKAGE, executable='force_controller', name='force_controller',
             parameters=[*files, sim_time, {'mode': LaunchConfiguration('mode')}],
             output='screen'),
        Node(package=PACKAGE, executable='plant_sim', name='plant_sim',
             parameters=[*files, sim_time, {'end_time': duration},
                         {'wait_for_recorder': ParameterValue(record, value_type=bool)},
                         {'startup_subscribers': ParameterValue(
                             PythonExpression(["3 if '", record, "' == 'true' else 2"]),
                             value_type=int)}],
             output='screen'),
    ])
