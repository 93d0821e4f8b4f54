"""
``ControllerNotes``: what the recorder reads from the controller, with lost answers.

The parameter client is replaced by one whose futures complete only when the test answers
them, so a lost response (the service discovery race rclpy logs as "failed to send
response") is a future that is never answered. The expected custom data is written from the
controller's parameters the test gives, not from the code.
"""

import json

from piezo_force_control.nodes import controller_notes
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters
import rclpy.task


class Client:
    """Stands in for ``AsyncParameterClient``: records each request, answers on demand."""

    def __init__(self, node, name):
        self.requests = []  # (names, future), in the order sent

    def services_are_ready(self):
        return True

    def get_parameters(self, names):
        future = rclpy.task.Future()
        self.requests.append((list(names), future))
        return future


class Bag:
    """Stands in for ``BagStorage``: the custom data only."""

    def __init__(self):
        self.custom = {}

    def set_custom_data(self, key, value, replace=True):
        if replace or key not in self.custom:
            self.custom[key] = value


class Logger:
    def debug(self, text):
        pass


class Node:
    def get_logger(self):
        return Logger()


CONTROLLER = {'mode': 'proposed', 'force_setpoint': 0.002, 'profile.sine_amplitude': 0.0005,
              'profile.sine_frequency': 2.0, 'profile.times': [0.0, 1.0],
              'profile.forces': [0.0, 0.003]}


def value(python):
    if isinstance(python, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=python)
    if isinstance(python, list):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                              double_array_value=python)
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=python)


def answer(request):
    names, future = request
    future.set_result(GetParameters.Response(values=[value(CONTROLLER[n]) for n in names]))


def notes(monkeypatch):
    monkeypatch.setattr(controller_notes, 'AsyncParameterClient', Client)
    clock = [100.0]
    monkeypatch.setattr(controller_notes.time, 'monotonic', lambda: clock[0])
    bag = Bag()
    return controller_notes.ControllerNotes(Node(), bag), bag, clock


EXPECTED = {'controller.mode': 'proposed', 'controller': 'proposed',
            'force_setpoint': repr(0.002),
            'profile': json.dumps({'profile.sine_amplitude': 0.0005,
                                   'profile.sine_frequency': 2.0,
                                   'profile.times': [0.0, 1.0], 'profile.forces': [0.0, 0.003]})}


def test_answered_requests_note_mode_setpoint_and_profile(monkeypatch):
    subject, bag, clock = notes(monkeypatch)
    subject.ask()
    client = subject._client
    answer(client.requests[0])
    assert not subject.noted  # the profile's arrays are a second request
    answer(client.requests[1])
    assert subject.noted
    assert bag.custom == EXPECTED
    clock[0] += 10 * controller_notes.RESEND_S
    subject.ask()
    assert len(client.requests) == 2  # nothing asked once noted


def test_a_lost_answer_is_asked_again_and_a_late_one_is_taken_once(monkeypatch):
    subject, bag, clock = notes(monkeypatch)
    subject.ask()
    client = subject._client
    subject.ask()  # no answer yet, not yet due again
    assert len(client.requests) == 1
    clock[0] += 1.5 * controller_notes.RESEND_S
    subject.ask()  # the first answer was lost: the same request again
    assert [names for names, _ in client.requests] == [client.requests[0][0]] * 2
    answer(client.requests[1])
    answer(client.requests[0])  # the lost one arrives late: ignored, no second profile request
    assert len(client.requests) == 3
    clock[0] += 1.5 * controller_notes.RESEND_S
    subject.ask()  # the profile's answer lost too: asked again
    assert len(client.requests) == 4 and client.requests[3][0] == client.requests[2][0]
    answer(client.requests[3])
    assert subject.noted and bag.custom == EXPECTED
    answer(client.requests[2])
    assert bag.custom == EXPECTED and len(client.requests) == 4
