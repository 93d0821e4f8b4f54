"""
Topic names, message types and units of the system: the one list every node uses.

Names are relative, so the whole system can run under a namespace; ``/clock`` and
``/diagnostics`` are global by ROS convention. ROS-free: :func:`qos_of` says each topic's
QoS, :mod:`piezo_force_control.nodes.qos` makes the rclpy profiles of it.
"""

from __future__ import annotations

from dataclasses import dataclass

CONTROL_DEPTH = 100
"""History depth of the reliable, volatile per-step topics."""
SETPOINT_DEPTH = 10
"""History depth of ``force_setpoint`` (rclpy's default profile, see :func:`qos_of`)."""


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
    stamped: bool = False


FORCE = Topic('force', 'geometry_msgs/msg/WrenchStamped', 'N', 'plant_sim',
              ('disturbance_observer', 'force_controller', 'excite'),
              'Measured contact force on the axis named by parameter `axis`; header stamp = '
              'sample time of the step, frame_id from parameter `frame_id`', stamped=True)
JOINT_STATES = Topic('joint_states', 'sensor_msgs/msg/JointState', 'm, m/s, N', 'plant_sim',
                     ('disturbance_observer', 'force_controller', 'excite'),
                     "Stage position x (and velocity x' only where measured) of joint "
                     '`joint_name`; header stamp = the sample time of the step, the same as '
                     'the force of that step; in real time with transport_delay >= 1 also '
                     'the effort T (N) of the command applied from this sample on',
                     stamped=True)
COMMAND = Topic('command', 'geometry_msgs/msg/Vector3Stamped', 'V, N, N',
                'force_controller (or excite: vector.y = vector.z = 0)',
                ('plant_sim', 'disturbance_observer'),
                'The answer to one step: header stamp = the stamp of the step it answers; '
                'vector.x = voltage v = H^-1(T / k) (clamped), vector.y = applied effort T '
                '(eq. 32), vector.z = disturbance estimate d_hat used', stamped=True)
ESTIMATE_TERMS = Topic('estimate_terms', 'geometry_msgs/msg/Vector3Stamped', 'N, N s/m',
                       'disturbance_observer', ('force_controller',),
                       'Observer output for the step after the stamped one (eq. 33): '
                       "d_hat = vector.x + vector.y x' at that step's velocity (vector.x = z1, "
                       'vector.y = L m; vector.y = 0 while the estimate is held); vector.z = '
                       'the ZOH form\'s per-step weight 1 - exp(-L dt), with which the '
                       'controller continues the estimate over late terms (NaN: continuous '
                       'form)', stamped=True)
COMMAND_PLAN = Topic('command_plan', 'trajectory_msgs/msg/JointTrajectory', 'V, N, s',
                     'force_controller', ('plant_sim', 'stage_bridge'),
                     'Real time with plan_periods > 0 (proposed_discrete): the commands the law '
                     'plans for the periods after an answer; header stamp = the stamp of the '
                     'step that answer answers; point i: positions = [voltage], effort = [T], '
                     'time_from_start = (i + 1) periods. The stage plays them, in turn, on the '
                     'periods whose answer is late, instead of holding the last command',
                     stamped=True)
VOLTAGE_COMMAND = Topic('voltage_command', 'std_msgs/msg/Float64', 'V', 'force_controller',
                        ('(amplifier)',), 'Amplifier voltage v of each command, for an '
                        'amplifier or a user (published while it has subscribers)')
FORCE_SETPOINT = Topic('force_setpoint', 'std_msgs/msg/Float64', 'N', '(user)',
                       ('force_controller',), 'Desired force F_d; until one arrives the '
                       'parameter `force_setpoint` holds. A reliable publisher of any durability '
                       'matches without a QoS warning (`ros2 topic pub`, rqt); a latched value '
                       'sent before the controller started does not reach it',
                       latched=True)
RECORDED_TIME = Topic('recorder/recorded_time', 'std_msgs/msg/Float64', 's', 'bag_recorder',
                      ('plant_sim', 'stage_bridge'),
                      'Flow control: every message of every step up to this '
                      'sim time is in the bag (transient local, depth 1)', latched=True)
END_OF_RUN = Topic('end_of_run', 'builtin_interfaces/msg/Time', 's',
                   'plant_sim (or stage_bridge)',
                   ('force_controller',), 'The stage ended the run (end_time, duration): the '
                   'stamp of its last sample; the silence that follows is no fault for the '
                   "controller's watchdog", latched=True)
CLOCK = Topic('/clock', 'rosgraph_msgs/msg/Clock', 's', 'plant_sim',
              ('disturbance_observer', 'force_controller', 'bag_recorder'),
              'Simulation time (lockstep mode only)')

GROUND_TRUTH_PREFIX = 'sim/'
"""
Naming convention of optional ground-truth topics: ``sim/<quantity>``, stamped per step.

A simulator may publish what a real stage cannot measure, each as ``sim/<quantity>`` with the
message type of its measured counterpart: ``sim/contact_force`` and ``sim/disturbance``
(WrenchStamped on ``axis``, like ``force``), ``sim/joint_states`` (JointState, like
``joint_states``). The evaluation reads them by this convention where present
(:mod:`piezo_force_control.evaluation.bag`); the simulator defines and registers them
(:func:`register`).
"""


def ground_truth_name(quantity: str) -> str:
    """Return the topic name of a ground-truth quantity (:data:`GROUND_TRUTH_PREFIX`)."""
    return GROUND_TRUTH_PREFIX + quantity


MEASURED_TRUTH = {'contact_force': FORCE, 'joint_states': JOINT_STATES}
"""
Ground-truth quantities whose measured topic is the truth itself when the sensors are exact.

A recorder told so (``bag_recorder``'s ``truth_from_measured``) leaves out their ``sim/*``
topics and notes ``ground_truth: measured`` in the bag; the evaluation then reads each from
its measured topic.
"""


def repeated_truth() -> dict[str, Topic]:
    """Return ``{ground-truth topic name: its measured topic}`` of :data:`MEASURED_TRUTH`."""
    return {ground_truth_name(quantity): measured for quantity, measured in MEASURED_TRUTH.items()}


_OWN_RECORDED = (FORCE, JOINT_STATES, COMMAND, ESTIMATE_TERMS, FORCE_SETPOINT)
_REGISTERED: list[Topic] = []


def register(*added: Topic) -> None:
    """Add topics of an extension (the simulator's ``sim/*``); a known name is replaced."""
    for topic in added:
        _REGISTERED[:] = [t for t in _REGISTERED if t.name != topic.name]
        _REGISTERED.append(topic)


def recorded() -> tuple[Topic, ...]:
    """Return every topic the system records by default, in the order of docs/topics.md."""
    from piezo_force_control import extensions
    extensions.load()
    return _OWN_RECORDED + tuple(_REGISTERED) + (CLOCK,)


def documented() -> tuple[Topic, ...]:
    """Return every topic of the system, for the table of docs/topics.md."""
    return recorded() + (COMMAND_PLAN, VOLTAGE_COMMAND, RECORDED_TIME, END_OF_RUN)


def by_name(name: str) -> Topic | None:
    """Return the system topic called ``name`` (leading ``/`` ignored), or None."""
    for topic in documented():
        if topic.name.lstrip('/') == name.lstrip('/'):
            return topic
    return None


def qos_of(topic: Topic) -> tuple[bool, int]:
    """
    Return ``(transient_local, depth)`` of ``topic``; every topic is reliable, keep last.

    Latched topics: transient local, depth 1; per-step ones: volatile, :data:`CONTROL_DEPTH`.
    ``force_setpoint`` (latched for the recorder: no per-step topic) is rclpy's default
    profile, volatile, :data:`SETPOINT_DEPTH`, which ``ros2 topic pub`` publishes with: a
    transient-local subscription made every such publisher and the subscriber warn
    ``incompatible QoS ... DURABILITY``, and volatile matches publishers of either durability.
    """
    if topic is FORCE_SETPOINT:
        return False, SETPOINT_DEPTH
    return (True, 1) if topic.latched else (False, CONTROL_DEPTH)


def markdown_table() -> str:
    """Return the topic table of docs/topics.md."""
    lines = ['| topic | type | unit | publisher | subscribers | QoS | meaning |',
             '| --- | --- | --- | --- | --- | --- | --- |']
    for topic in documented():
        latched, depth = qos_of(topic)
        qos = f'reliable, {"transient local" if latched else "volatile"}, depth {depth}'
        subscribers = ', '.join(topic.subscribers) or '(recorder only)'
        lines.append(f'| `{topic.name}` | `{topic.type}` | {topic.unit} | {topic.publisher} | '
                     f'{subscribers} | {qos} | {topic.description} |')
    return '\n'.join(lines)
