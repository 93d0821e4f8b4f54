"""Helpers for tests that talk to the nodes over DDS (not a test module)."""

import threading
import time
import traceback
import warnings

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from piezo_force_control import params
from piezo_force_control.messages import cdr, topics
from piezo_force_control.nodes.diagnostics import DIAGNOSTICS_QOS
from piezo_force_control.nodes.qos import CONTROL_QOS, qos
from piezo_force_control.nodes.recorder_node import RECORDED_TIME_QOS
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

FRAME = b'piezo_tip'
JOINT = b'piezo_z'
AXIS = cdr.AXES['z']
SENSORS = (topics.FORCE.name, topics.JOINT_STATES.name)

# name: (message type, encode(stamp_ns, value) -> bytes, decode(bytes) -> value, stamped)
CODECS = {
    'force': (WrenchStamped, lambda s, v: cdr.wrench(s, FRAME, AXIS, v),
              lambda d: cdr.wrench_force(d, AXIS), True),
    'joint_states': (JointState, lambda s, v: cdr.joint_state(s, FRAME, JOINT, *v),
                     cdr.joint_state_values, True),
    'command': (Vector3Stamped, lambda s, v: cdr.vector3(s, b'', *v), cdr.vector3_values,
                True),
    'estimate_terms': (Vector3Stamped, lambda s, v: cdr.vector3(s, b'', v[0], v[1], 0.0),
                       lambda d: cdr.vector3_values(d)[:2], True),
}
_FLOAT = (Float64, lambda s, v: cdr.float64(v), cdr.float64_value, False)
_WRENCH = (WrenchStamped, lambda s, v: cdr.wrench(s, FRAME, AXIS, v),
           lambda d: cdr.wrench_force(d, AXIS), True)


def codec(name):
    """Return (type, encode, decode, stamped) of topic ``name``."""
    if name in CODECS:
        return CODECS[name]
    if name in ('sim/contact_force', 'sim/disturbance'):
        return _WRENCH
    return _FLOAT


class Probe:
    """
    A node in the test process: publishes what it plays, records what the system sends.

    Everything goes as serialized CDR (:mod:`piezo_force_control.messages.cdr`), as the nodes send
    it. ``record`` topics are kept decoded in ``data`` (``force``: the z force; ``joint_states``:
    (position, velocity); ``command``: (voltage, effort, d_hat); ``estimate_terms``: (offset,
    gain); Float64: the value) with header stamps (ns, None if unstamped) in ``stamps`` and
    arrival times. ``sensors_subscribed`` adds subscriptions to ``force`` and ``joint_states``
    so that a plant with ``startup_subscribers`` 3 waits for the probe. ``flow_control``
    reports on ``recorder/recorded_time`` as bag_recorder does (every tenth ``force``), so a
    plant with ``wait_for_recorder`` never runs further ahead than the probe's queues hold
    (call ``start_flow`` when the probe is ready). ``run_listener`` subscribes to
    ``end_of_run`` after ``/diagnostics``, as bringup's listener does, so that a plant with one
    more ``end_of_run_subscribers`` waits for the probe and the probe hears its run reports.
    Its executor spins in a thread; the test waits on the recorded lists.
    """

    def __init__(self, publish=(), record=(), sensors_subscribed=False, flow_control=False,
                 run_listener=False):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('test_probe', context=self.context)
        # force_setpoint too is volatile (as `ros2 topic pub`): the controller's volatile
        # subscription alone matches it, so it takes each message exactly once, as a mirror
        # fed each message once does (a transient-local one can reach it twice).
        self.pub = {name: self.node.create_publisher(codec(name)[0], name, CONTROL_QOS)
                    for name in publish}
        self.data = {name: [] for name in record}
        self.stamps = {name: [] for name in record}
        self.arrival = {name: [] for name in record}  # monotonic (s)
        self.arrival_ns = {name: [] for name in record}  # system time, as header stamps
        self._lock = threading.Lock()
        self.subs = {name: self.node.create_subscription(
            codec(name)[0], name, lambda data, name=name: self._on(name, data), CONTROL_QOS,
            raw=True) for name in record}
        if sensors_subscribed:
            for name in SENSORS:
                if name not in self.data:
                    self.node.create_subscription(codec(name)[0], name, lambda data: None,
                                                  CONTROL_QOS, raw=True)
        self._progress = (self.node.create_publisher(Float64, topics.RECORDED_TIME.name,
                                                     RECORDED_TIME_QOS)
                          if flow_control else None)
        self.diagnostics = []  # (monotonic, status)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      DIAGNOSTICS_QOS)
        if run_listener:  # after /diagnostics, as bringup's listener (RunMonitor) subscribes
            self.node.create_subscription(TimeMsg, topics.END_OF_RUN.name, lambda msg: None,
                                          qos(topics.END_OF_RUN))
        self._reset = self.node.create_client(Trigger, f'/{params.NODE_CONTROLLER}/reset_fault')
        self._params = {}
        # The C++ EventsExecutor keeps up with the full loop's topics under load, where the
        # Python one lost messages of a reliable depth-100 queue.
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self.errors = []  # what the executor raised in the spin thread (monotonic s: text)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on(self, name, data):
        _, _, decode, stamped = codec(name)
        value = decode(data)
        with self._lock:  # stamps and data stay index-aligned for readers
            self.stamps[name].append(cdr.stamp(data) if stamped else None)
            self.data[name].append(value)
        self.arrival[name].append(time.monotonic())
        self.arrival_ns[name].append(time.time_ns())
        if name == 'force' and self._progress is not None and len(self.stamps[name]) % 10 == 0:
            self._progress.publish(Float64(data=self.stamps[name][-1] * 1e-9))

    def records(self, name):
        """Return [(stamp, value)] of ``name`` received so far (a consistent copy)."""
        with self._lock:
            return list(zip(self.stamps[name], self.data[name]))

    def records_from(self, name, start):
        """Return [(stamp, value)] of ``name`` received from the ``start``-th one on."""
        with self._lock:
            return list(zip(self.stamps[name][start:], self.data[name][start:]))

    def answers(self, name, stamp_ns):
        """Return the values of ``name`` stamped ``stamp_ns`` received so far."""
        return [value for stamp, value in self.records(name) if stamp == stamp_ns]

    def _on_diagnostics(self, msg):
        now = time.monotonic()
        self.diagnostics.extend((now, status) for status in msg.status)

    def _spin(self):
        # An exception out of the executor (a callback's, or the executor's own) would end
        # this thread without a word, and the test would wait for messages that no longer
        # come: it is kept, named in every failed wait and warned of at close, and the
        # probe spins on.
        while not self._stop and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.01)
            except Exception:  # noqa: B902 (any: the thread must live)
                if self._stop or not self.context.ok():
                    break
                self.errors.append(f'{time.monotonic():.3f}: {traceback.format_exc()}')
                if len(self.errors) > 100:
                    break

    def close(self):
        """Stop the executor thread and shut the probe's context down."""
        self._stop = True
        self._thread.join()
        if self.errors:
            warnings.warn(f'the probe\'s executor raised {len(self.errors)} time(s); the first: '
                          f'{self.errors[0]}')
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()

    # -- waiting -------------------------------------------------------------------------

    def wait(self, predicate, timeout, what):
        """Wait until ``predicate()``; after ``timeout`` s fail naming ``what``, spin errors."""
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, f'timed out waiting for {what}' + (
                f'; the probe\'s executor raised: {self.errors}' if self.errors else '')
            time.sleep(0.0002)

    def wait_stamped(self, name, stamp_ns, timeout, count=1):
        """Wait for ``count`` messages of ``name`` stamped ``stamp_ns``; return their values."""
        found = []

        def seen():
            found[:] = self.answers(name, stamp_ns)
            return len(found) >= count

        self.wait(seen, timeout, f'{count} {name} stamped {stamp_ns} ns')
        return found

    def wait_for(self, name, count, timeout=10.0):
        """Wait until ``count`` messages of ``name`` are in; return what is in (no failure)."""
        deadline = time.monotonic() + timeout
        while len(self.data[name]) < count and time.monotonic() < deadline:
            time.sleep(0.01)
        return list(self.data[name])

    def call(self, future, timeout=20.0):
        """Wait for a client future that the probe's executor completes."""
        self.wait(future.done, timeout, 'a service answer')
        return future.result()

    # -- talking to the system -----------------------------------------------------------

    def publish(self, name, value, stamp_ns=0):
        """
        Publish ``value`` on ``name`` as CDR bytes, stamped ``stamp_ns`` if the type is.

        ``force``: the z force (N); ``joint_states``: (position, velocity); ``command``:
        (voltage, effort, d_hat); ``estimate_terms``: (offset, gain); else a Float64.
        """
        self.pub[name].publish(codec(name)[1](stamp_ns, value))

    def start_flow(self):
        """Report ``recorded_time`` 0: a plant with ``wait_for_recorder`` may start."""
        self._progress.publish(Float64(data=0.0))

    def reset(self):
        """Call the controller's ``~/reset_fault``; return (success, message)."""
        assert self._reset.wait_for_service(timeout_sec=20.0), 'no reset_fault service'
        answer = self.call(self._reset.call_async(Trigger.Request()))
        return answer.success, answer.message

    def parameter_client(self, node_name):
        """Return a parameter client of ``node_name`` (as `ros2 param` uses one), answering."""
        client = self._params.get(node_name)
        if client is not None:
            return client
        client = AsyncParameterClient(self.node, node_name)
        assert client.wait_for_services(timeout_sec=20.0), f'no parameter services of {node_name}'
        # Services can be discovered before their replies can reach us (a DDS matching race):
        # warm up with a harmless request until one is answered.
        for _ in range(5):
            future = client.get_parameters(['use_sim_time'])
            deadline = time.monotonic() + 3.0
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.01)
            if future.done():
                self._params[node_name] = client
                return client
        raise AssertionError(f'the parameter services of {node_name} never answered')

    def set_parameters(self, node, parameters, atomically=False):
        """Set ``parameters`` on ``node``; return the SetParametersResult list."""
        client = self.parameter_client(node)
        if atomically:
            return [self.call(client.set_parameters_atomically(parameters)).result]
        return self.call(client.set_parameters(parameters)).results

    def get_parameter(self, node, name):
        """Return the ParameterValue of ``name`` on ``node``."""
        return self.call(self.parameter_client(node).get_parameters([name])).values[0]

    # -- diagnostics ---------------------------------------------------------------------

    def statuses(self, name, since=0.0):
        """Return the DiagnosticStatus messages of ``name`` received after ``since``."""
        return [status for t, status in list(self.diagnostics)
                if t >= since and status.name == name]

    def wait_status(self, name, level, words, since, timeout=20.0):
        """
        Return the first status of ``name`` at ``level`` with ``words`` after ``since``.

        ``level`` may be a tuple of accepted levels.
        """
        found = []
        levels = [bytes([x]) for x in (level if isinstance(level, tuple) else (level,))]

        def seen():
            found[:] = [s for s in self.statuses(name, since)
                        if s.level in levels and all(w in s.message for w in words)]
            return bool(found)

        self.wait(seen, timeout, f'a level-{level} diagnostic of {name} with {words}')
        status = found[0]
        assert status.hardware_id == 'piezo_force_control'
        return status
