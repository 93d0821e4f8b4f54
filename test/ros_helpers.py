"""Helpers for tests that talk to the nodes over DDS (not a test module)."""

import threading
import time

from geometry_msgs.msg import WrenchStamped
import numpy as np
from piezo_force_control.nodes.common import CONTROL_QOS
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import Float64


class Probe:
    """A node in the test process recording what the system publishes."""

    def __init__(self, topics=('voltage_command', 'sim/contact_force')):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('test_probe', context=self.context)
        self.data = {name: [] for name in topics}
        for name in topics:
            self.node.create_subscription(Float64, name,
                                          lambda msg, name=name: self.data[name].append(msg.data),
                                          CONTROL_QOS)
        # Subscribers on the sensors too, so that the plant (startup_subscribers 3) waits for us.
        self.node.create_subscription(WrenchStamped, 'force', lambda msg: None, CONTROL_QOS)
        for name in ('position', 'velocity'):
            if name not in self.data:
                self.node.create_subscription(Float64, name, lambda msg: None, CONTROL_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for(self, name, count, timeout=10.0):
        deadline = time.monotonic() + timeout
        while len(self.data[name]) < count and time.monotonic() < deadline:
            time.sleep(0.05)
        return np.array(self.data[name])

    def close(self):
        self._stop = True
        self._thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()

    def parameter_client(self, node_name):
        """Return a parameter client of ``node_name``, as `ros2 param` uses one."""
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
                return client
        raise AssertionError(f'the parameter services of {node_name} never answered')

    def call(self, future, timeout=10.0):
        """Wait for a client future that the probe's executor completes."""
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert future.done(), 'no answer from the parameter service'
        return future.result()
