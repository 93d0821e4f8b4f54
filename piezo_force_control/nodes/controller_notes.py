"""
What the bag's metadata says of the controller that ran, read from the controller itself.

``bag_recorder`` asks ``force_controller`` once its parameter services are up: its ``mode``
(custom data ``controller.mode``, and ``controller`` unless a label was given), its initial
``force_setpoint`` and its setpoint profile (``profile``, JSON), so that ``evaluate`` names
the law that ran and needs no ``--setpoint``. Parameter changes during the run are not
recorded.

A request without an answer after ``RESEND_S`` is sent again: a service's first response can
be lost while its writer has not yet matched the client's reader (rclpy logs "failed to send
response"), and on a loaded machine that window is long.
"""

from __future__ import annotations

import json
import time
from typing import Any, Callable

from piezo_force_control import params
from piezo_force_control.loop.profiles import PARAMETERS as PROFILE
from piezo_force_control.recording.storage import BagStorage
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient

RESEND_S = 1.0
"""Wall time (s) after which an unanswered request is sent again."""


class ControllerNotes:
    """
    Read the controller's mode, setpoint and profile into a bag's custom data.

    Parameters
    ----------
    node : Node
        The recorder node (its parameter client and logger).
    bag : BagStorage
        The bag whose custom data is set.

    """

    def __init__(self, node: Node, bag: BagStorage) -> None:
        self._node = node
        self._bag = bag
        self._client = AsyncParameterClient(node, params.NODE_CONTROLLER)
        self._request: tuple[list[str], Callable[[Any], None]] | None = None
        """What is asked and waits for its answer (names, callback), None if nothing."""
        self._sent = 0.0
        self._sine: dict[str, float] = {}
        self.noted = False
        """The controller's answers are in (or could not be read)."""

    def ask(self) -> None:
        """Ask the controller once its services are ready; ask again if no answer came."""
        if self.noted or not self._client.services_are_ready():
            return
        if self._request is None:
            self._send((['mode', 'force_setpoint', *PROFILE[2:]], self._on_parameters))
        elif time.monotonic() - self._sent > RESEND_S:
            self._send(self._request)

    def _send(self, request: tuple[list[str], Callable[[Any], None]]) -> None:
        self._request = request
        self._sent = time.monotonic()
        names, done = request

        def answered(future: Any) -> None:
            if self._request is request:  # the first answer to this request, sent or re-sent
                self._request = None
                done(future)

        self._client.get_parameters(names).add_done_callback(answered)

    def _on_parameters(self, future: Any) -> None:
        self.noted = True
        try:
            mode, setpoint, *sine = future.result().values
        except Exception as error:  # an older controller, or gone: nothing to note
            self._node.get_logger().debug(f'controller parameters not read: {error!r}')
            return
        if mode.type == ParameterType.PARAMETER_STRING:
            # What ran, from the controller itself; the parameter `controller` stays the label.
            self._bag.set_custom_data('controller.mode', mode.string_value)
            self._bag.set_custom_data('controller', mode.string_value, replace=False)
        if setpoint.type == ParameterType.PARAMETER_DOUBLE:
            self._bag.set_custom_data('force_setpoint', repr(setpoint.double_value))
        # The breakpoint arrays apart: a controller that leaves an empty array parameter unset
        # (older versions did) makes GetParameters answer nothing for the whole request.
        self._sine = {name: value.double_value for name, value in zip(PROFILE[2:], sine)}
        self.noted = False  # noted once the profile is read too
        self._send((list(PROFILE[:2]), self._on_profile))

    def _on_profile(self, future: Any) -> None:
        self.noted = True
        try:
            arrays = future.result().values
        except Exception as error:  # gone: nothing to note
            self._node.get_logger().debug(f'controller profile not read: {error!r}')
            return
        shape = dict(self._sine, **{name: list(value.double_array_value)
                                    for name, value in zip(PROFILE[:2], arrays)})
        if shape.get('profile.times') or shape.get('profile.sine_amplitude'):
            # The setpoint profile the controller plays (read_trace evaluates it by stamp).
            self._bag.set_custom_data('profile', json.dumps(shape))
