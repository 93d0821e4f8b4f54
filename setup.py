"""Build script for the piezo_force_control ament_python package."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'piezo_force_control'


def _files(pattern: str) -> list[str]:
    return sorted(path for path in glob(pattern) if os.path.isfile(path))


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['piezo_force_control', 'piezo_force_control.*',
                                    'piezo_sim', 'piezo_sim.*']),
    # PEP 561 markers: an installed copy carries its type hints (setuptools adds py.typed by
    # itself only from version 69 on; Ubuntu 24.04's colcon builds with 68).
    package_data={'piezo_force_control': ['py.typed'], 'piezo_sim': ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', _files('launch/*.launch.py')),
        ('share/' + package_name + '/config', _files('config/*.yaml') + _files('config/*.xml')),
        ('share/' + package_name + '/config/scenarios', _files('config/scenarios/*.yaml')),
        ('share/' + package_name + '/config/viewers', _files('config/viewers/*')),
        ('share/' + package_name + '/config/sensors', _files('config/sensors/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='piezo_force_control maintainers',
    maintainer_email='maintainers@piezo-force-control.invalid',
    description='Robust disturbance-observer force control for piezoelectric micro-positioners.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        # The simulator's parameters and topics, added to the control side's tables.
        'piezo_force_control.extensions': ['piezo_sim = piezo_sim.extension:register'],
        'piezo_force_control.drivers': ['sim = piezo_sim.emulator.sim_driver:SimDriver'],
        'console_scripts': [
            'plant_sim = piezo_sim.plant.node:main',
            'disturbance_observer = piezo_force_control.nodes.observer_node:main',
            'force_controller = piezo_force_control.nodes.controller_node:main',
            'bag_recorder = piezo_force_control.nodes.recorder_node:main',
            'excite = piezo_force_control.nodes.excite_node:main',
            'bringup = piezo_sim.bringup.cli:main',
            'paper_scenarios = piezo_sim.offline.paper_scenarios:main',
            'identify_hysteresis = piezo_sim.studies.identify:main',
            'tune_pi = piezo_sim.studies.tuning:main',
            'tune_2dof = piezo_sim.studies.tune_2dof:main',
            'tune_adrc = piezo_sim.studies.tuning_adrc:main',
            'robustness = piezo_sim.studies.robustness.cli:main',
            'evaluate = piezo_force_control.evaluation.cli:main',
            'demo = piezo_sim.reports.demo:main',
            'stage_bridge = piezo_force_control.nodes.bridge_node:main',
            'stage_emulator = piezo_sim.emulator.cli:main',
            'rate_sweep = piezo_sim.studies.rate_sweep:main',
            'sensitivity = piezo_sim.studies.sensitivity:main',
            'identify = piezo_force_control.stage_id.cli:main',
            'commission = piezo_sim.studies.commission.cli:main',
        ],
    },
)
