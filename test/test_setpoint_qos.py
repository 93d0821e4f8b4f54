"""
``force_setpoint`` reaches the controller from a reliable publisher of either durability.

Without an ``incompatible QoS`` warning on either side: ``ros2 topic pub`` (volatile) made the
controller's transient-local subscription and the publisher warn on every call.
"""

from pathlib import Path
import subprocess
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from piezo_force_control import params
from piezo_force_control.messages import topics
from piezo_force_control.nodes.diagnostics import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC
from piezo_sim.bringup import processes
from piezo_sim.offline.runner import params_files
import pytest

pytest.importorskip('rclpy')
import rclpy  # noqa: E402, I100
from rclpy.context import Context  # noqa: E402
from rclpy.event_handler import PublisherEventCallbacks  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

pytestmark = pytest.mark.ros


class Listener:
    """Spins a node in a thread that keeps the controller's newest force_setpoint_N."""

    def __init__(self):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('setpoint_probe', context=self.context)
        self.setpoints = []
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on,
                                      DIAGNOSTICS_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on(self, msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.endswith('safety') and 'force_setpoint_N' in values:
                self.setpoints.append(float(values['force_setpoint_N']))

    def _spin(self):
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_setpoint(self, value, timeout=30.0):
        deadline = time.monotonic() + timeout
        while not (self.setpoints and self.setpoints[-1] == value):
            assert time.monotonic() < deadline, (
                f'the controller never reported force_setpoint {value} N: {self.setpoints[-5:]}')
            time.sleep(0.01)

    def close(self):
        self._stop = True
        self._thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def _controller(log):
    out = open(log, 'w', encoding='utf-8')
    proc = subprocess.Popen(processes.node_command(params.NODE_CONTROLLER,
                                                   params_files('nominal'),
                                                   ['use_sim_time:=false']),
                            stdout=out, stderr=subprocess.STDOUT)
    out.close()
    return proc


def _publisher(listener, durability, incompatible):
    profile = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=durability)
    events = PublisherEventCallbacks(incompatible_qos=incompatible.append)
    return listener.node.create_publisher(Float64, topics.FORCE_SETPOINT.name, profile,
                                          event_callbacks=events)


@pytest.mark.parametrize('durability', [DurabilityPolicy.VOLATILE,
                                        DurabilityPolicy.TRANSIENT_LOCAL])
def test_a_publisher_like_ros2_topic_pub_sets_the_setpoint_without_a_qos_warning(
        tmp_path, durability):
    listener = Listener()
    log = tmp_path / 'force_controller.log'
    proc = _controller(log)
    incompatible = []
    try:
        listener.wait_for_setpoint(0.05)  # the parameter, until a message arrives
        publisher = _publisher(listener, durability, incompatible)  # VOLATILE: the default
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() < 1:  # what `ros2 topic pub` waits for
            assert time.monotonic() < deadline, f'the controller never matched a {durability}'
            time.sleep(0.01)
        publisher.publish(Float64(data=0.03))
        listener.wait_for_setpoint(0.03)
    finally:
        listener.close()
        codes = processes.stop({params.NODE_CONTROLLER: proc})
    text = Path(log).read_text()
    assert codes[params.NODE_CONTROLLER] == 0, text
    # Both sides find an incompatible endpoint at discovery, before the match: by now.
    assert 'incompatible' not in text.lower() and not incompatible, text
