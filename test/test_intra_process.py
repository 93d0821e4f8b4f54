"""In-process delivery between the nodes of one process (nodes/process/intra_process.py)."""

from piezo_force_control.nodes.process.intra_process import IntraProcess


class FakeNode:
    """The few rclpy Node calls the bus makes: names, publishers, subscriptions."""

    def __init__(self, name):
        self.name = name
        self.published = []  # (topic, data) sent to the middleware
        self.subscriptions = []  # (topic, callback, raw)

    def resolve_topic_name(self, topic):
        return '/' + topic

    def create_publisher(self, msg_type, topic, qos):
        node = self

        class Publisher:
            def publish(self, data):
                node.published.append((topic, data))

            def get_subscription_count(self):
                return 0
        return Publisher()

    def create_subscription(self, msg_type, topic, callback, qos, raw=False):
        self.subscriptions.append((topic, callback, raw))
        return object()


class FakeExecutor:
    """Runs the tasks it is given when asked (as an executor's next spin would)."""

    def __init__(self):
        self.tasks = []

    def create_task(self, callback):
        self.tasks.append(callback)

    def spin_once(self):
        tasks, self.tasks = self.tasks, []
        for task in tasks:
            task()


def _system():
    """Wire a controller and an observer as the composed process does."""
    bus = IntraProcess()
    controller, observer = FakeNode('controller'), FakeNode('observer')
    log = []
    command = bus.publisher(controller, None, 'command', None)
    terms = bus.publisher(observer, None, 'estimate_terms', None)

    def controller_force(data):
        log.append(('controller', 'force', data))
        command.publish(b'u' + data)
        log.append(('controller', 'force done', data))

    def observer_command(data):
        log.append(('observer', 'command', data))
        terms.publish(b'd' + data)

    bus.subscribe(controller, None, 'force', controller_force, None)
    bus.subscribe(controller, None, 'estimate_terms',
                  lambda data: log.append(('controller', 'terms', data)), None)
    bus.subscribe(observer, None, 'force', lambda data: log.append(('observer', 'force', data)),
                  None)
    bus.subscribe(observer, None, 'command', observer_command, None)
    executor = FakeExecutor()
    bus.connect(executor)
    return bus, controller, observer, log, executor, command


def test_an_outside_topic_is_taken_once_and_local_ones_not_at_all():
    bus, controller, observer, _log, _executor, _command = _system()
    # One middleware subscription, on the node that asked first, raw; none of command or
    # estimate_terms, which nodes of the process publish.
    assert [(topic, raw) for topic, _, raw in controller.subscriptions] == [('/force', True)]
    assert observer.subscriptions == []
    assert len(bus.subscriptions) == 1


def test_a_sample_reaches_every_node_and_what_they_publish_after_each_callback():
    _bus, controller, observer, log, executor, _command = _system()
    (_topic, deliver, _raw), = controller.subscriptions
    deliver(b'1')
    # Readers in subscription order; what a callback publishes is delivered after it
    # returned (no callback runs inside another), first come first served.
    assert log == [('controller', 'force', b'1'), ('controller', 'force done', b'1'),
                   ('observer', 'force', b'1'), ('observer', 'command', b'u1'),
                   ('controller', 'terms', b'du1')]
    # Everything is published to the middleware too, for the other readers.
    assert controller.published == [('command', b'u1')]
    assert observer.published == [('estimate_terms', b'du1')]
    assert executor.tasks == []


def test_a_message_published_outside_a_delivery_waits_for_the_executor():
    _bus, controller, _observer, log, executor, command = _system()
    command.publish(b'x')  # e.g. from a timer's callback
    assert controller.published == [('command', b'x')]
    assert log == []  # not inside the publishing callback
    executor.spin_once()
    assert log == [('observer', 'command', b'x'), ('controller', 'terms', b'dx')]


def test_without_an_executor_the_delivery_is_immediate():
    bus = IntraProcess()
    node = FakeNode('a')
    got = []
    publisher = bus.publisher(node, None, 'topic', None)
    bus.subscribe(node, None, 'topic', got.append, None)
    bus.connect()
    publisher.publish(b'z')
    assert got == [b'z'] and node.subscriptions == []


def test_a_reader_with_info_gets_the_arrival_or_the_publication_time():
    import time
    bus = IntraProcess()
    node, recorder = FakeNode('controller'), FakeNode('recorder')
    got = []
    command = bus.publisher(node, None, 'command', None)
    bus.subscribe(node, None, 'force', lambda data: command.publish(b'u' + data), None)
    for topic in ('force', 'command'):
        bus.subscribe(recorder, None, topic,
                      lambda data, info, topic=topic: got.append((topic, data, info)), None,
                      info=True)
    bus.connect()
    assert bus.carries('/force') and bus.carries('/command') and not bus.carries('/clock')
    assert bus.is_local('/command') and not bus.is_local('/force')
    assert bus.subscription('/force') is bus.subscriptions[0]
    assert bus.subscription('/command') is None
    (_topic, deliver, _raw), = node.subscriptions
    before = time.time_ns()
    deliver(b'1')
    after = time.time_ns()
    assert [(topic, data) for topic, data, _ in got] == [('force', b'1'), ('command', b'u1')]
    arrival, published = (info['source_timestamp'] for _, _, info in got)
    assert before <= arrival <= published <= after
    assert [info['publication_sequence_number'] for _, _, info in got] == [0, 0]
