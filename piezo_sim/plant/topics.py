"""
The simulator's ground-truth topics ``sim/*``, registered with the control side's topic list.

Named by the convention of :data:`piezo_force_control.messages.topics.GROUND_TRUTH_PREFIX` (the
evaluation reads them by that convention without importing this module); :func:`register`
adds them to :func:`piezo_force_control.messages.topics.recorded`, so the recorder records them and
docs/topics.md lists them.
"""

from __future__ import annotations

from piezo_force_control.messages.topics import Topic

SIM_DISTURBANCE = Topic('sim/disturbance', 'geometry_msgs/msg/WrenchStamped', 'N', 'plant_sim',
                        (), 'Ground truth: lumped disturbance d the observer should see (on '
                        '`axis`; stamp of the step)', stamped=True)
SIM_CONTACT_FORCE = Topic('sim/contact_force', 'geometry_msgs/msg/WrenchStamped', 'N',
                          'plant_sim', (), 'Ground truth: noise-free contact force F_e (on '
                          '`axis`; stamp of the step)', stamped=True)
SIM_JOINT_STATES = Topic('sim/joint_states', 'sensor_msgs/msg/JointState', 'm, m/s',
                         'plant_sim', (), 'Ground truth: true position and velocity of the '
                         'stage (stamp of the step)', stamped=True)

ALL = (SIM_DISTURBANCE, SIM_CONTACT_FORCE, SIM_JOINT_STATES)
"""The ground-truth topics, in the order of docs/topics.md."""


def register() -> None:
    """Add the ground-truth topics to the system's topic list."""
    from piezo_force_control.messages import topics
    topics.register(*ALL)
