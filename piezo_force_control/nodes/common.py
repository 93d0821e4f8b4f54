"""What every node of the package shares: QoS, parameter binding, message helpers, main()."""

from __future__ import annotations

from collections.abc import Callable, Iterable
import os
import signal
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from piezo_force_control import params
from piezo_force_control import scheduling
from piezo_force_control.messages import topics
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
import yaml

CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=topics.CONTROL_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""Per-step control topics: reliable, so that lockstep never loses a step."""


DIAGNOSTICS_TOPIC = '/diagnostics'
DIAGNOSTICS_PERIOD = 0.1
"""Wall time (s) between two periodic ``/diagnostics`` reports."""
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
HARDWARE_ID = 'piezo_force_control'
"""``/diagnostics`` of the nodes: topic, report period, QoS and hardware_id."""


def qos(topic: topics.Topic) -> QoSProfile:
    """Return the QoS profile of a topic (:func:`piezo_force_control.messages.topics.qos_of`)."""
    latched, depth = topics.qos_of(topic)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


def subscribe_samples(node: Node, on_force: Callable[[bytes], None],
                      on_state: Callable[[bytes], None]) -> None:
    """
    Subscribe ``node`` to the stage's per-step samples, ``force`` and ``joint_states``.

    Both arrive as serialized CDR (``raw``): the callbacks parse them with :mod:`.cdr`.
    """
    node.create_subscription(WrenchStamped, topics.FORCE.name, on_force, qos(topics.FORCE),
                             raw=True)
    node.create_subscription(JointState, topics.JOINT_STATES.name, on_state,
                             qos(topics.JOINT_STATES), raw=True)


def diagnostics_publisher(node: Node) -> Publisher:
    """Return a publisher of ``/diagnostics`` (:data:`DIAGNOSTICS_QOS`) for ``node``."""
    return node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)


_TYPES = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
          bool: ParameterType.PARAMETER_BOOL, str: ParameterType.PARAMETER_STRING,
          list: ParameterType.PARAMETER_DOUBLE_ARRAY}
_BIG = sys.float_info.max


def descriptor(spec: params.ParamSpec) -> ParameterDescriptor:
    """Return the ROS descriptor of a parameter: type, unit in the description, range."""
    unit = f' [{spec.unit}]' if spec.unit else ''
    choices = f' One of: {", ".join(spec.choices)}.' if spec.choices else ''
    kind = _TYPES[spec.kind]
    if spec.kind is list and spec.element is str:
        kind = ParameterType.PARAMETER_STRING_ARRAY
    desc = ParameterDescriptor(name=spec.name, type=kind,
                               description=f'{spec.description}{unit}.{choices}'
                               + (spec.note if spec.group else ''),
                               read_only=spec.read_only)
    if spec.low is not None or spec.high is not None:
        low = -_BIG if spec.low is None else spec.low
        high = _BIG if spec.high is None else spec.high
        if spec.kind is float:
            desc.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                            to_value=float(high))]
        elif spec.kind is int:
            desc.integer_range = [IntegerRange(
                from_value=int(max(low, -2**63)), to_value=int(min(high, 2**63 - 1)))]
        if spec.low_open:
            desc.additional_constraints = f'must be > {spec.low:g}'
    return desc


_ARRAY_TYPES = (Parameter.Type.BYTE_ARRAY, Parameter.Type.BOOL_ARRAY,
                Parameter.Type.INTEGER_ARRAY, Parameter.Type.DOUBLE_ARRAY,
                Parameter.Type.STRING_ARRAY)


def _array_type(spec: params.ParamSpec) -> Parameter.Type:
    return Parameter.Type.STRING_ARRAY if spec.element is str else Parameter.Type.DOUBLE_ARRAY


def _coerced(spec: params.ParamSpec | None, parameter: Parameter) -> Parameter:
    """
    Return ``parameter`` with the type of its table entry where the value means the same.

    ``ros2 param set node gain 3`` sends an INTEGER, ``[0, 1]`` an INTEGER_ARRAY, ``[]``
    (also what ``ros2 param load`` sends for a dumped empty list) a BOOL_ARRAY, and ``1e-05``
    or ``[0.0, 1e-05]`` (also in a load of a dump) a STRING, since PyYAML reads a float
    without a dot as a string: taken as the DOUBLE (or typed array) the table declares,
    instead of "wrong parameter type".
    """
    kind = parameter.type_
    if spec is None:
        return parameter
    if spec.kind is float and kind == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    if kind == Parameter.Type.STRING and spec.kind in (float, list) and spec.element is float:
        try:
            parsed = yaml.safe_load(parameter.value)
            if spec.kind is float:
                return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parsed))
            return Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY,
                             [float(v) for v in parsed])
        except (TypeError, ValueError, yaml.YAMLError):
            return parameter  # not a number: rclpy rejects the type
    if spec.kind is list and kind in _ARRAY_TYPES:
        if not len(parameter.value):
            return Parameter(parameter.name, _array_type(spec), [])
        if spec.element is float and kind == Parameter.Type.INTEGER_ARRAY:
            return Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY,
                             [float(v) for v in parameter.value])
    return parameter


class ParameterBinding:
    """
    Declare a node's parameters from the table and keep them validated and applied.

    Every parameter of ``params.specs(node_name)`` is declared with its descriptor and a value
    (an empty list as a typed empty array), so every one can be got and dumped. A set
    (``ros2 param set``, ``ros2 param load``, a parameter-service call) of table parameters is
    checked with the rest of the set by :func:`piezo_force_control.params.groups.resolve`:
    an invalid value, or one inconsistent with the values in use, is rejected with the reason
    and changes nothing; a member of a group (``profile.times`` / ``profile.forces``) valid on
    its own is accepted, and its group is applied once its members agree (until then
    :attr:`pending` says why and the old values act). Parameters the table does not have
    (rclpy's own: ``use_sim_time``, ``qos_overrides.*``, ``start_type_description_service``)
    are left to rclpy. Types are coerced as :func:`_coerced` says. ``on_change`` is called
    after an accepted set with the complete set in use and the names it applied.

    Parameters
    ----------
    node : Node
        The node.
    node_name : str
        Name of its parameter table in :mod:`piezo_force_control.params`.
    on_change : callable, optional
        ``on_change(values, names)``: the names set (apart from those of a pending group) and
        those of a group applied now.

    """

    def __init__(self, node: Node, node_name: str,
                 on_change: Callable[[dict[str, Any], set[str]], None] | None = None) -> None:
        self._node = node
        self._table = params.specs(node_name)
        self._node_name = node_name
        self._on_change = on_change
        self._coerce_overrides()
        declared = node.declare_parameters('', [
            (name, _array_type(spec) if spec.kind is list and not spec.default
             else spec.default, descriptor(spec))
            for name, spec in self._table.items()])
        # rclpy takes [] for a BYTE_ARRAY, so an empty list is declared by its type, unset;
        # GetParameters answers nothing for a request that names an unset parameter (ros2
        # param get, dump). Set them to the typed empty array (a read-only one cannot be set:
        # its table default is never empty).
        node.set_parameters([Parameter(p.name, _array_type(self._table[p.name]), [])
                             for p in declared if p.type_ == Parameter.Type.NOT_SET
                             and not self._table[p.name].read_only])
        values = {p.name: (list(p.value or ()) if self._table[p.name].kind is list else p.value)
                  for p in declared}
        self.values: dict[str, Any] = params.validate(node_name, values)
        """The set in use (applied), complete and valid."""
        self.requested: dict[str, Any] = dict(self.values)
        """What the parameters hold (differs from :attr:`values` in pending groups)."""
        self.pending: dict[str, str] = {}
        """Pending groups: ``{group: why its requested values are not applied}``."""
        self._resolved: tuple[dict[str, Any], dict[str, str]] | None = None
        node.add_pre_set_parameters_callback(self._coerce)
        node.add_on_set_parameters_callback(self._check)
        node.add_post_set_parameters_callback(self._commit)

    def _coerce_overrides(self) -> None:
        # A params file with `gain: 3` for a double would make declare_parameters raise.
        overrides = getattr(self._node, '_parameter_overrides', {})
        for name, value in list(overrides.items()):
            if value.type_ != Parameter.Type.NOT_SET:  # `[]` in a file: NOT_SET, set later
                overrides[name] = _coerced(self._table.get(name), value)

    def _coerce(self, parameters: list[Parameter]) -> list[Parameter]:
        return [_coerced(self._table.get(p.name), p) for p in parameters]

    def _own(self, parameters: Iterable[Parameter]) -> dict[str, Any]:
        return {p.name: list(p.value) if self._table[p.name].kind is list else p.value
                for p in parameters if p.name in self._table}

    def _check(self, parameters: list[Parameter]) -> SetParametersResult:
        own = self._own(parameters)
        if not own:  # rclpy's own parameters only: rclpy's business
            return SetParametersResult(successful=True)
        try:
            self._resolved = params.groups.resolve(self._node_name, self.values,
                                                   dict(self.requested, **own), own)
        except ValueError as error:
            self._node.get_logger().warning(f'parameter set rejected: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _commit(self, parameters: list[Parameter]) -> None:
        own = self._own(parameters)
        if self._resolved is None or not own:
            return
        values, pending = self._resolved
        self._resolved = None
        self.requested.update(own)
        members = params.groups.groups(self._node_name)
        applied = {name for name in own if self._table[name].group not in pending}
        for group in set(self.pending) - set(pending):
            applied.update(members[group])  # held before, applied now
        logger = self._node.get_logger()
        for group, reason in pending.items():
            if self.pending.get(group) != reason:
                logger.warning(f'group {group} pending (the values in use hold): {reason}')
        for group in set(self.pending) - set(pending):
            logger.info(f'group {group} applied')
        self.pending = pending
        self.values = values
        if applied and self._on_change is not None:
            self._on_change(self.values, applied)


def subscribe_setpoint(node: Node, callback: Callable[[float], None]) -> None:
    """
    Subscribe ``node`` to ``force_setpoint``; ``callback(F_d)`` with each value (N).

    rclpy's default profile (:func:`piezo_force_control.messages.topics.qos_of`), what ``ros2 topic
    pub`` and rqt publish with: no ``incompatible QoS`` warning on either side. The price: the
    last value of a latched publisher started before the node does not reach it (the
    parameter ``force_setpoint`` holds until a message arrives).
    """
    def take(msg: Float64) -> None:
        callback(msg.data)

    node.create_subscription(Float64, topics.FORCE_SETPOINT.name, take,
                             qos(topics.FORCE_SETPOINT))


def float_message(value: float) -> Float64:
    """Return a ``std_msgs/Float64`` holding ``value``."""
    return Float64(data=float(value))


def diagnostic_array(node: Node, level: int, name: str, message: str,
                     values: dict[str, str]) -> DiagnosticArray:
    """
    Return a ``diagnostic_msgs/DiagnosticArray`` with one status of ``node``.

    The status is named ``'<node name>: <name>'`` with :data:`HARDWARE_ID`; ``level`` is a
    :class:`piezo_force_control.supervision.safety.Level` (0 OK, 1 WARN, 2 ERROR), ``values`` its
    key-value pairs. The header is stamped with the node's clock.
    """
    array = DiagnosticArray()
    array.header.stamp = node.get_clock().now().to_msg()
    array.status = [DiagnosticStatus(
        level=bytes([int(level)]), name=f'{node.get_name()}: {name}', message=message,
        hardware_id=HARDWARE_ID,
        values=[KeyValue(key=key, value=value) for key, value in values.items()])]
    return array


def make_executor() -> Executor:
    """
    Return the executor the nodes spin in.

    rclpy's C++ ``EventsExecutor`` (``rclpy.experimental``, in Jazzy's rclpy 7.1) dispatches a
    message for a fraction of the Python ``SingleThreadedExecutor``'s cost, which is what
    bounds the lockstep rate; ``PIEZO_EXECUTOR=single`` selects the classic one.
    """
    if os.environ.get('PIEZO_EXECUTOR', 'events') != 'single':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor()
        except ImportError:
            pass
    return SingleThreadedExecutor()


def realtime_options(node: Node, values: dict[str, Any], real_time: bool) -> scheduling.Options:
    """
    Return the :class:`piezo_force_control.scheduling.Options` a node's parameters ask for.

    ``real_time`` False (lockstep) returns no options, with a warning if any was set:
    lockstep keeps the processes busy as fast as the round trips go, and ``SCHED_FIFO``
    there would take the CPU from everything else on the machine. :func:`spin_node` applies
    what the node keeps in ``realtime_options`` once the node is built.
    """
    options = scheduling.options_from_params(values)
    if options.any and not real_time:
        node.get_logger().warning('realtime_priority, lock_memory and gc_freeze act in real '
                                  'time only (lockstep false): ignored in lockstep')
        return scheduling.Options()
    return options


def start_realtime(nodes: Iterable[Node]) -> scheduling.Report | None:
    """
    Apply the nodes' ``realtime_options`` to this process once; log what was done.

    Several nodes in one process (``composed``): the highest priority and any memory lock
    or gc freeze any of them asks for. A refusal is a warning naming the reason; the process
    goes on under the default policy. Returns the report (None when nothing was asked).
    """
    nodes = list(nodes)
    held = [getattr(n, 'realtime_options', None) for n in nodes]
    asked: list[scheduling.Options] = [o for o in held if o is not None and o.any]
    if not asked:
        return None
    options = scheduling.Options(max(o.priority for o in asked),
                                 any(o.lock_memory for o in asked),
                                 any(o.freeze_gc for o in asked))
    report = scheduling.apply(options)
    logger = nodes[0].get_logger()
    for warning in report.warnings:
        logger.warning(warning)
    logger.info(f'real time: {report.summary()}')
    return report


class _StopFlag:
    """
    The request to end the spin: a plain attribute, safe to set from a signal handler.

    Not a ``threading.Event``: its ``set`` takes a lock, and a second signal whose handler ran
    while the first handler held that lock waited on it for ever (a double Ctrl-C left a
    node hanging until SIGKILL).
    """

    requested = False


_STOP = _StopFlag()
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def stop_spin(*_signal: object) -> None:
    """
    End :func:`spin_node`'s spin after the current callback (its SIGINT/SIGTERM handler).

    Reentrant: it takes no lock, so a handler may interrupt another at any bytecode.
    """
    _STOP.requested = True


def accept_stop_signals() -> None:
    """
    Let SIGINT and SIGTERM in, now that the process handles them (a no-op if never blocked).

    ``bringup`` starts the nodes with both blocked: one sent while a node still imports stays
    pending until this call. Unblocked, Python's ``KeyboardInterrupt`` can land in an
    import's cleanup callback, which swallows it (``Exception ignored in ...``): the node
    then never saw the signal and spun on until it was killed.
    """
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


def ignore_stop_signals() -> None:
    """
    Ignore SIGINT and SIGTERM from now on: the stop is under way.

    A second one is common (a Ctrl-C reaches every process of the terminal's group, then
    ``ros2 launch --noninteractive`` or ``bringup`` sends its own). Ignored, it changes
    nothing, also while the interpreter finalizes, which resets handled signals to SIG_DFL
    (a second SIGINT then killed the process: exit code -2). SIGKILL still ends a hang.
    """
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


def spin_node(factory: Callable[[], Node] | Iterable[Callable[[], Node]],
              args: list[str] | None = None) -> int:
    """
    Create, spin and destroy a node (or several in one executor); return an exit code.

    As ros2/examples nodes do, with one difference: SIGINT and SIGTERM do not shut the
    context down from rclpy's signal thread (which raced the callbacks still running:
    ``publisher's context is invalid``) nor raise ``KeyboardInterrupt`` (inside a callback
    that the C++ EventsExecutor runs, that aborts the process); they call :func:`stop_spin`,
    and the spin ends between two callbacks. Then the nodes leave the executor and are
    destroyed (timers, publishers and all), and the context is shut down last, all in this
    thread. A signal that came before (while the process started) is taken once the handler
    is in place (:func:`accept_stop_signals`). A ``ValueError`` from bad parameters at
    start-up is logged and gives exit code 2.
    A node may end the process itself: it sets ``exit_code`` and calls :func:`stop_spin`.
    Once the nodes are built, their ``realtime_options`` are applied (:func:`start_realtime`).
    ``factory`` may be a list of factories: the nodes share the process and its one executor
    (``composed``).
    """
    factories = [factory] if callable(factory) else list(factory)
    _STOP.requested = False
    for signum in STOP_SIGNALS:
        signal.signal(signum, stop_spin)
    accept_stop_signals()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Node] = []
    executor = None
    code = 0
    try:
        for make in factories:
            nodes.append(make())
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        start_realtime(nodes)
        # spin_once with a timeout, not spin(): the flag is looked at between two calls.
        while rclpy.ok() and not _STOP.requested:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as error:
        print(f'[FATAL] {error}', file=sys.stderr)
        code = 2
    finally:
        ignore_stop_signals()
        for node in nodes:
            code = code or int(getattr(node, 'exit_code', 0))
        if os.environ.get('PIEZO_CPU_REPORT'):
            import time
            names = ', '.join(n.get_name() for n in nodes) or '?'
            print(f'[cpu] {names}: {time.process_time():.2f} s', file=sys.stderr)
        for node in reversed(nodes):
            if executor is not None:
                executor.remove_node(node)
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
    return code
