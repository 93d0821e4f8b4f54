"""
The nodes' parameters through their services, called exactly as the ``ros2 param`` verbs do.

ros2cli's verbs are thin clients of rclpy's parameter services: ``dump`` is
ListParameters then GetParameters of every name, ``get`` GetParameters of one, ``set``
SetParameters of one, ``load`` reads the file with rclpy's ``parameter_dict_from_yaml_file``
and sends SetParameters of each (one request; rclpy sets them one at a time), and a loader
may use SetParametersAtomically. The nodes run as ``ros2 run`` starts them (a process with
``--ros-args``), the client is a node in the test process.
"""

from pathlib import Path
import subprocess
import threading
import time

from piezo_force_control import params
from piezo_sim.bringup import processes
import pytest
import yaml

pytest.importorskip('rclpy')
from builtin_interfaces.msg import Time  # noqa: E402, I100
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from piezo_force_control.nodes.diagnostics import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import (GetParameters, ListParameters, SetParameters,  # noqa: E402
                                SetParametersAtomically)
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python  # noqa
from rclpy.qos import QoSProfile  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

pytestmark = pytest.mark.ros

READ_ONLY = 'Trying to set a read-only parameter'
"""rclpy's reason for a set of a read-only parameter (what ``ros2 param load`` prints)."""
TIMEOUT = 60.0
"""Longest wait (s) for a service answer or a diagnostics report on a loaded machine."""


class ParamCli:
    """A client node that talks to a node's parameter services as the ros2 param verbs do."""

    def __init__(self):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('param_cli', context=self.context)
        self.reports = []  # (monotonic, DiagnosticStatus)
        self._lock = threading.Lock()
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics,
                                      DIAGNOSTICS_QOS)
        self.clock = self.node.create_publisher(Clock, '/clock', QoSProfile(depth=10))
        self._clients = {}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.01)

    def _on_diagnostics(self, msg):
        with self._lock:
            self.reports.extend((time.monotonic(), status, msg.header.stamp)
                                for status in msg.status)

    def close(self):
        self._stop = True
        self._thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()

    def connect(self, node):
        """
        Wait until a (new) process of ``node`` answers its parameter services.

        A service can be discovered before its replies can reach us (a DDS matching race,
        as in ``ros_helpers.Probe.parameter_client``): a harmless GetParameters is repeated
        until one is answered.
        """
        for key in [k for k in self._clients if k[0] == node]:
            self.node.destroy_client(self._clients.pop(key))
        client = self._client(node, 'get_parameters', GetParameters)
        for _ in range(10):
            future = client.call_async(GetParameters.Request(names=['use_sim_time']))
            deadline = time.monotonic() + 3.0
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.005)
            if future.done():
                return
        raise AssertionError(f'the parameter services of {node} never answered')

    def _client(self, node, service, srv_type):
        key = (node, service)
        if key not in self._clients:
            client = self.node.create_client(srv_type, f'/{node}/{service}')
            assert client.wait_for_service(timeout_sec=TIMEOUT), f'no /{node}/{service}'
            self._clients[key] = client
        return self._clients[key]

    def call(self, node, service, srv_type, request):
        """Call ``/node/service`` (after :meth:`connect`); return the response."""
        future = self._client(node, service, srv_type).call_async(request)
        deadline = time.monotonic() + TIMEOUT
        while not future.done():
            assert time.monotonic() < deadline, f'/{node}/{service} never answered'
            time.sleep(0.005)
        return future.result()

    def get(self, node, names):
        """``ros2 param get``: GetParameters; return the ParameterValues."""
        return self.call(node, 'get_parameters', GetParameters,
                         GetParameters.Request(names=list(names))).values

    def dump(self, node):
        """``ros2 param dump``: ListParameters, GetParameters of all; return {name: value}."""
        names = sorted(self.call(node, 'list_parameters', ListParameters,
                                 ListParameters.Request()).result.names)
        values = self.get(node, names)
        assert len(values) == len(names), f'GetParameters answered {len(values)} of {names}'
        return {name: parameter_value_to_python(value) for name, value in zip(names, values)}

    def set(self, node, parameters):
        """``ros2 param set`` (one) / ``load`` (each): SetParameters; return the results."""
        return self.call(node, 'set_parameters', SetParameters,
                         SetParameters.Request(parameters=parameters)).results

    def set_atomically(self, node, parameters):
        """SetParametersAtomically; return the one result."""
        return self.call(node, 'set_parameters_atomically', SetParametersAtomically,
                         SetParametersAtomically.Request(parameters=parameters)).result

    def load(self, node, path):
        """``ros2 param load``: the file as rclpy reads it, SetParameters of each."""
        parameters = list(parameter_dict_from_yaml_file(str(path), True).values())
        return parameters, self.set(node, parameters)

    def wait_report(self, node, predicate, since, what):
        """Return the first ``/diagnostics`` values of ``node`` after ``since`` passing it."""
        deadline = time.monotonic() + TIMEOUT
        while True:
            with self._lock:
                reports = [(status, stamp) for t, status, stamp in self.reports
                           if t >= since and status.name.startswith(f'{node}:')]
            for status, stamp in reports:
                values = {kv.key: kv.value for kv in status.values}
                if predicate(values, stamp):
                    return values
            assert time.monotonic() < deadline, f'{node} never reported {what}'
            time.sleep(0.01)


def write_dump(path, node, values):
    """Write ``values`` as ``ros2 param dump`` prints them (nested at the dots)."""
    tree = {}
    for name, value in values.items():
        branch = tree
        head, *rest = name.split('.')
        while rest:
            branch = branch.setdefault(head, {})
            head, *rest = rest
        branch[head] = value
    Path(path).write_text(yaml.dump({f'/{node}': {'ros__parameters': tree}},
                                    default_flow_style=False))


def _value(value):
    """Return a ParameterValue as ``ros2 param set`` makes it from the typed string."""
    from rclpy.parameter import get_parameter_value
    return get_parameter_value(string_value=value)


def _start(cli, node, tmp_path, tag, files=(), extra=()):
    log = open(tmp_path / f'{node}.{tag}.log', 'w', encoding='utf-8')
    proc = subprocess.Popen(processes.node_command(node, list(files), list(extra)),
                            stdout=log, stderr=subprocess.STDOUT)
    log.close()
    try:
        cli.connect(node)
    except BaseException:
        _stop(node, proc, tmp_path, tag)
        raise
    return proc


def _stop(node, proc, tmp_path, tag):
    code = processes.stop({node: proc})[node]
    assert code == 0, (tmp_path / f'{node}.{tag}.log').read_text()


NODE_ARGS = {
    params.NODE_CONTROLLER: [],
    params.NODE_OBSERVER: [],
    params.NODE_PLANT: [],
    params.NODE_EXCITE: [],
    params.NODE_BRIDGE: ['driver:=sim'],
    params.NODE_RECORDER: ['bag_path:={tmp}/bag_{tag}'],
}


def _args(node, tmp_path, tag):
    return [a.format(tmp=tmp_path, tag=tag) for a in NODE_ARGS[node]]


@pytest.fixture
def cli():
    client = ParamCli()
    yield client
    client.close()


@pytest.mark.parametrize('node', list(NODE_ARGS))
def test_dump_load_and_params_file_round_trip(cli, tmp_path, node):
    """Dump answers every name; loading the dump changes nothing; the dump starts the node."""
    proc = _start(cli, node, tmp_path, 'a', extra=_args(node, tmp_path, 'a'))
    try:
        dumped = cli.dump(node)
        table = params.specs(node)
        assert set(table) <= set(dumped)
        assert {'use_sim_time', 'start_type_description_service'} <= set(dumped)
        assert all(value is not None for value in dumped.values()), dumped
        assert dumped['use_sim_time'] is False
        path = tmp_path / 'dump.yaml'
        write_dump(path, node, dumped)

        sent, results = cli.load(node, path)
        failed = {p.name: r.reason for p, r in zip(sent, results) if not r.successful}
        assert all(reason.startswith(READ_ONLY) for reason in failed.values()), failed
        assert not set(failed) & {n for n, s in table.items() if not s.read_only}, failed
        assert cli.dump(node) == dumped

        writable = [p for p in sent if p.name not in failed]
        assert cli.set_atomically(node, writable).successful
        assert cli.dump(node) == dumped
    finally:
        _stop(node, proc, tmp_path, 'a')

    extra = _args(node, tmp_path, 'b')  # after the file: a recorder needs a new bag folder
    proc = _start(cli, node, tmp_path, 'b', files=[path], extra=extra)
    try:
        again = cli.dump(node)
    finally:
        _stop(node, proc, tmp_path, 'b')
    if node == params.NODE_RECORDER:
        again['bag_path'] = dumped['bag_path']
    assert again == dumped


def _pending(values, stamp):
    return 'pending.profile' in values


def test_a_profile_set_one_member_at_a_time_applies_when_both_agree(cli, tmp_path):
    node = params.NODE_CONTROLLER
    proc = _start(cli, node, tmp_path, 'a')
    try:
        since = time.monotonic()
        [result] = cli.set(node, [Parameter(name='profile.times',
                                            value=_value('[0.0, 0.1]'))])
        assert result.successful, result.reason
        report = cli.wait_report(node, _pending, since, 'the profile pending')
        assert 'equal length' in report['pending.profile'] and report['profile'] == 'off'
        assert [v.double_array_value.tolist() for v in cli.get(node, ['profile.times'])] == [
            [0.0, 0.1]]  # what was set, though the profile in use is still none

        since = time.monotonic()
        [result] = cli.set(node, [Parameter(name='profile.forces',
                                            value=_value('[0.05, 0.1]'))])
        assert result.successful, result.reason
        report = cli.wait_report(node, lambda v, s: not _pending(v, s), since, 'no pending')
        assert report['profile'] == 'waiting'  # applied: it starts with the first step

        # Forces valid on their own (>= 0 N) that the profile check refuses (above force_limit):
        # accepted, the profile in use holds, and the reason is reported.
        since = time.monotonic()
        [result] = cli.set(node, [Parameter(name='profile.forces',
                                            value=_value('[0.05, 0.6]'))])
        assert result.successful, result.reason
        report = cli.wait_report(node, _pending, since, 'the profile pending')
        assert 'not below force_limit 0.5 N' in report['pending.profile']
        assert report['profile'] == 'waiting'  # the one applied before

        # Rejections name the parameter that was set, and change nothing.
        [result] = cli.set(node, [Parameter(name='force_setpoint', value=_value('0.6'))])
        assert not result.successful
        assert result.reason.startswith('force_setpoint = 0.6 N rejected: must stay below '
                                        'force_limit = 0.5 N'), result.reason
        [result] = cli.set(node, [Parameter(name='profile.forces', value=_value('[0.05, -1.0]'))])
        assert not result.successful and 'profile.forces' in result.reason

        # ros2 param load of a file with both (one at a time) and the atomic variant.
        path = tmp_path / 'profile.yaml'
        write_dump(path, node, {'profile.forces': [0.02, 0.04, 0.04],
                                'profile.times': [0.0, 0.01, 0.2]})
        since = time.monotonic()
        _, results = cli.load(node, path)
        assert all(r.successful for r in results), results
        cli.wait_report(node, lambda v, s: not _pending(v, s), since, 'no pending')
        since = time.monotonic()
        result = cli.set_atomically(node, [
            Parameter(name='profile.times', value=_value('[]')),
            Parameter(name='profile.forces', value=_value('[]'))])
        assert result.successful, result.reason
        report = cli.wait_report(node, lambda v, s: v.get('profile') == 'off', since,
                                 'the profile off')
        assert not _pending(report, None)
    finally:
        _stop(node, proc, tmp_path, 'a')


def test_use_sim_time_switches_the_node_clock_as_rclpy_does(cli, tmp_path):
    """The controller's /diagnostics stamps follow /clock once use_sim_time is set true."""
    node = params.NODE_CONTROLLER
    proc = _start(cli, node, tmp_path, 'a')
    try:
        [result] = cli.set(node, [Parameter(name='use_sim_time', value=_value('true'))])
        assert result.successful, result.reason
        sim = Time(sec=4242, nanosec=0)
        since = time.monotonic()

        def on_sim_time(values, stamp):
            cli.clock.publish(Clock(clock=sim))  # until the node has it
            return stamp.sec == sim.sec

        cli.wait_report(node, on_sim_time, since, f'a stamp of /clock {sim.sec} s')
        [value] = cli.get(node, ['use_sim_time'])
        assert value.type == ParameterType.PARAMETER_BOOL and value.bool_value
        [result] = cli.set(node, [Parameter(name='use_sim_time',
                                            value=ParameterValue(type=ParameterType.PARAMETER_BOOL,
                                                                 bool_value=False))])
        assert result.successful, result.reason
        since = time.monotonic()
        cli.wait_report(node, lambda v, s: s.sec > 1_000_000_000, since, 'a system-time stamp')
    finally:
        _stop(node, proc, tmp_path, 'a')
