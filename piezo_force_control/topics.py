"""
Topic names, message types and units of the system: the one list every node uses.

Names are relative, so the whole system can run under a namespace; ``/clock`` and
``/diagnostics`` are global by ROS convention. ROS-free: the QoS profiles that go with
``Topic.latched`` live in :mod:`piezo_force_control.nodes.common`.
"""

from __future__ import annotations

from dataclasses import dataclass

CONTROL_DEPTH = 100
"""History depth of the reliable, volatile per-step topics."""


@dataclass(frozen=True)
class Topic:
    """One topic of the system."""

    name: str
    type: str
    unit: str
    publisher: str
    subscribers: tuple[str, ...]
    description: str
    latched: bool = False


FORCE = Topic('force', 'geometry_msgs/msg/WrenchStamped', 'N', 'plant_sim',
              ('disturbance_observer', 'force_controller'),
              'Measured contact force on the axis named by parameter `axis`; header stamp = '
              'sample time, frame_id from parameter `frame_id`')
JOINT_STATES = Topic('joint_states', 'sensor_msgs/msg/JointState', 'm, m/s', 'plant_sim',
                     ('disturbance_observer', 'force_controller'),
                     'Stage position x (and velocity x\' only where measured); header stamp = '
                     'the sample time of the step, the same as the force of that step')
COMMAND = Topic('command', 'geometry_msgs/msg/Vector3Stamped', 'V, N, N', 'force_controller',
                ('plant_sim', 'disturbance_observer'),
                'The answer to one step: header stamp = the stamp of the step it answers; '
                'vector.x = voltage v, vector.y = applied effort T, vector.z = d_hat used')
POSITION = Topic('position', 'std_msgs/msg/Float64', 'm', 'plant_sim',
                 ('disturbance_observer', 'force_controller'), 'Actuator displacement x')
VELOCITY = Topic('velocity', 'std_msgs/msg/Float64', 'm/s', 'plant_sim',
                 ('disturbance_observer', 'force_controller'), "Actuator velocity x'")
VOLTAGE_COMMAND = Topic('voltage_command', 'std_msgs/msg/Float64', 'V', 'force_controller',
                        ('plant_sim',), 'Amplifier voltage v = H^-1(T / k), clamped')
CONTROL_EFFORT = Topic('control_effort', 'std_msgs/msg/Float64', 'N', 'force_controller',
                       ('disturbance_observer',), 'Applied control effort T (paper eq. 32)')
DISTURBANCE_ESTIMATE = Topic('disturbance_estimate', 'std_msgs/msg/Float64', 'N',
                             'disturbance_observer', ('force_controller',),
                             'Observer output d_hat (paper eq. 33)')
FORCE_SETPOINT = Topic('force_setpoint', 'std_msgs/msg/Float64', 'N', '(user)',
                       ('force_controller',), 'Desired force F_d; until one arrives the '
                       'parameter `force_setpoint` holds', latched=True)
SIM_DISTURBANCE = Topic('sim/disturbance', 'std_msgs/msg/Float64', 'N', 'plant_sim', (),
                        'Ground truth: lumped disturbance d the observer should see')
SIM_CONTACT_FORCE = Topic('sim/contact_force', 'std_msgs/msg/Float64', 'N', 'plant_sim', (),
                          'Ground truth: noise-free contact force F_e')
RECORDED_TIME = Topic('recorder/recorded_time', 'std_msgs/msg/Float64', 's', 'bag_recorder',
                      ('plant_sim',), 'Flow control: every message of every step up to this '
                      'sim time is in the bag (transient local, depth 1)', latched=True)
CLOCK = Topic('/clock', 'rosgraph_msgs/msg/Clock', 's', 'plant_sim',
              ('disturbance_observer', 'force_controller', 'bag_recorder'),
              'Simulation time (lockstep mode only)')

ALL = (FORCE, POSITION, VELOCITY, VOLTAGE_COMMAND, CONTROL_EFFORT, DISTURBANCE_ESTIMATE,
       FORCE_SETPOINT, SIM_DISTURBANCE, SIM_CONTACT_FORCE, CLOCK)
"""Every topic the system records, in the README's order."""

DOCUMENTED = ALL + (RECORDED_TIME,)
"""Every topic of the system, for the README's table."""


def markdown_table() -> str:
    """Return the README's topic table."""
    lines = ['| topic | type | unit | publisher | subscribers | QoS | meaning |',
             '| --- | --- | --- | --- | --- | --- | --- |']
    for topic in DOCUMENTED:
        qos = ('reliable, transient local, depth 1' if topic.latched
               else f'reliable, volatile, depth {CONTROL_DEPTH}')
        subscribers = ', '.join(topic.subscribers) or '(recorder only)'
        lines.append(f'| `{topic.name}` | `{topic.type}` | {topic.unit} | {topic.publisher} | '
                     f'{subscribers} | {qos} | {topic.description} |')
    return '\n'.join(lines)
