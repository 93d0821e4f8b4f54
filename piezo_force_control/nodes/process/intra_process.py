"""
In-process delivery of serialized messages between the nodes of one process (``composed``).

rclpy has no intra-process transport: two nodes of one process that read the same topic each
take every sample from the middleware, and a message one of them publishes for the other
makes the round trip through it too. In lockstep that is most of the cost of a step (per
step the observer and the controller would take six deliveries, of which two are needed;
``benchmarks/bench_throughput.py`` measures it). :class:`IntraProcess` is what rclcpp's
intra-process communication does for a component container, for the per-step topics the
nodes take as serialized CDR (``raw``):

* a topic that a node of the process publishes (``command``, ``estimate_terms``) reaches the
  nodes of the process that read it by a direct call; it is still published to the middleware
  for every other reader (the plant, a recorder, ``ros2 topic echo``);
* a topic from outside (``force``, ``joint_states``) gets one middleware subscription for the
  process (made by :meth:`IntraProcess.connect` once every node is built, on the first node
  that asked for it, with its QoS), whose messages go to every node that reads it, in the
  order the nodes subscribed.

A reader may ask for a message info like rclpy's (``subscribe(..., info=True)``: called
``callback(data, info)``), as ``bag_recorder`` does. Its ``source_timestamp`` (system time,
ns) is taken when a local message is published, and when an outside one reaches the process:
rclpy's ``EventsExecutor`` (Jazzy) fails on subscriptions that ask for the middleware's info
("null argument to internal routine"), so an outside message's publication time is not
known here; it is earlier by the transit. ``publication_sequence_number`` is 0: no gap can
be seen here (a direct call loses nothing; what the middleware lost shows in the bag's stamps).

Deliveries are queued and run one after the other, never inside another callback: a
message published by a callback reaches the readers after that callback returns (in the same
executor callback), so no node's step is re-entered while it runs. A message published
outside a delivery (a timer, a service) is delivered by a task of the executor. The graph
shows one subscription of each outside topic per process, not per node.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
import functools
import time
from typing import Any

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription


@dataclass(frozen=True)
class _Reader:
    node: Node
    msg_type: Any
    qos: QoSProfile
    callback: Callable[..., None]
    info: bool  # called callback(data, info)


class IntraPublisher:
    """A publisher of serialized messages that also delivers them in process."""

    def __init__(self, bus: IntraProcess, publisher: Publisher, topic: str) -> None:
        self._bus = bus
        self._publisher = publisher
        self.topic = topic

    def publish(self, data: bytes) -> None:
        """Publish ``data`` (CDR) to the middleware, then deliver it to the local readers."""
        self._publisher.publish(data)
        self._bus.deliver_local(self.topic, data)

    def get_subscription_count(self) -> int:
        """Return the middleware subscriptions matched (the local readers not counted)."""
        return self._publisher.get_subscription_count()


class IntraProcess:
    """The nodes of one process, their raw subscriptions and what they publish to each other."""

    def __init__(self) -> None:
        self._readers: dict[str, list[_Reader]] = {}
        self._published: set[str] = set()
        self._queue: deque[tuple[_Reader, bytes, dict | None]] = deque()
        self._delivering = False
        self._executor: Any = None
        self._subscription_of: dict[str, Subscription] = {}
        self.subscriptions: list[Subscription] = []
        """The middleware subscriptions :meth:`connect` made, one per outside topic."""

    def publisher(self, node: Node, msg_type: Any, topic: str, qos: QoSProfile
                  ) -> IntraPublisher:
        """Return a publisher of ``topic`` for ``node`` (CDR ``bytes`` to ``publish``)."""
        name = node.resolve_topic_name(topic)
        self._published.add(name)
        return IntraPublisher(self, node.create_publisher(msg_type, topic, qos), name)

    def subscribe(self, node: Node, msg_type: Any, topic: str, callback: Callable[..., None],
                  qos: QoSProfile, info: bool = False) -> None:
        """
        Have ``callback(data)`` called with each message (CDR bytes) of ``topic``.

        ``info``: ``callback(data, info)`` with the message info (module docstring).
        """
        name = node.resolve_topic_name(topic)
        self._readers.setdefault(name, []).append(_Reader(node, msg_type, qos, callback, info))

    def carries(self, topic: str) -> bool:
        """Return whether ``topic`` (resolved name) has local readers: the bus delivers it."""
        return topic in self._readers

    def is_local(self, topic: str) -> bool:
        """Return whether a node of the process publishes ``topic`` (resolved name)."""
        return topic in self._published

    def subscription(self, topic: str) -> Subscription | None:
        """Return the middleware subscription :meth:`connect` made for ``topic``, or None."""
        return self._subscription_of.get(topic)

    def connect(self, executor: Any = None) -> None:
        """
        Subscribe to each topic no node of the process publishes: once, for every reader.

        Call it once every node is built; ``executor`` runs the deliveries of messages
        published outside a delivery (None: they are delivered at once).
        """
        self._executor = executor
        for name, readers in self._readers.items():
            if name in self._published:
                continue
            first = readers[0]
            subscription = first.node.create_subscription(
                first.msg_type, name, functools.partial(self._deliver_outside, name),
                first.qos, raw=True)
            self.subscriptions.append(subscription)
            self._subscription_of[name] = subscription

    def deliver_local(self, topic: str, data: bytes) -> None:
        """
        Deliver a message a node of the process published to the local readers of ``topic``.

        Within a delivery it is queued behind it; otherwise (a timer's or a service's
        callback published it) a task of the executor delivers it, after that callback.
        """
        if self._queue_for(topic, data) and not self._delivering:
            if self._executor is not None:
                self._executor.create_task(self._run)
            else:
                self._run()

    def _deliver_outside(self, topic: str, data: bytes) -> None:
        if self._queue_for(topic, data):
            self._run()

    def _queue_for(self, topic: str, data: bytes) -> bool:
        readers = self._readers.get(topic, ())
        info = None
        for reader in readers:
            if reader.info and info is None:
                info = {'source_timestamp': time.time_ns(), 'publication_sequence_number': 0}
            self._queue.append((reader, data, info))
        return bool(readers)

    def _run(self) -> None:
        if self._delivering:
            return
        self._delivering = True
        try:
            queue = self._queue
            while queue:
                reader, data, info = queue.popleft()
                if reader.info:
                    reader.callback(data, info)
                else:
                    reader.callback(data)
        finally:
            self._delivering = False


def raw_publisher(node: Node, bus: IntraProcess | None, msg_type: Any, topic: str,
                  qos: QoSProfile) -> Publisher | IntraPublisher:
    """Return a publisher of serialized messages: through ``bus`` if given, else plain."""
    if bus is None:
        return node.create_publisher(msg_type, topic, qos)
    return bus.publisher(node, msg_type, topic, qos)


def raw_subscription(node: Node, bus: IntraProcess | None, msg_type: Any, topic: str,
                     callback: Callable[[bytes], None], qos: QoSProfile) -> None:
    """Subscribe ``node`` to ``topic`` as serialized CDR: through ``bus`` if given."""
    if bus is None:
        node.create_subscription(msg_type, topic, callback, qos, raw=True)
    else:
        bus.subscribe(node, msg_type, topic, callback, qos)
