"""
Driver ``pi_gcs``: a PI digital piezo controller (E-727 / E-712 / E-709 class) over TCP.

Through the vendor's own ``pipython`` (``GCSDevice`` on its pure-Python ``PISocket`` TCP
gateway, no vendor DLL). Open loop: servo off (``SVO``), the amplifier voltage set with
``SVA``; position from the axis sensor (``POS?``, in the unit ``PUN?`` reports); force from
an analog input line (``TAV?``, V) through a calibration ``F = force_gain * u + force_offset``.
The device's own limits are read, never assumed: output voltage range (``VMI?`` / ``VMA?``
of the piezo channel) and travel (``TMN?`` / ``TMX?``). ``open`` refuses (ConfigMismatch)
an axis the controller does not have (``SAI?``), another position unit, or a configured
voltage range outside the device's. In the loop the error queue is read once per step
(``ERR?`` after ``SVA``) and a non-zero code raises DeviceError with PI's text for it.

A loop step is two exchanges, not four: a GCS controller executes the lines it receives in
order and answers each query in turn, so the sample is one write of ``POS?`` and ``TAV?``
and one read of both answers, and the command one write of ``SVA`` and ``ERR?`` (what
pipython's own ``embederr`` sends) and one read of the error code. pipython's reader takes one
answer per exchange, so these two exchanges are read here, on pipython's socket, with GCS's
framing (an answer ends with a line feed that no space precedes).
"""

from __future__ import annotations

from collections.abc import Mapping
import math
import select
import socket
import time
from typing import Any

from piezo_force_control.hardware.driver import (ConfigMismatch, ConnectError, ConnectionLost,
                                                 DeviceError, DeviceLimits, DriverError,
                                                 Sample, StageDriver)
from pipython import GCSDevice, GCSError
from pipython.pidevice.interfaces.pigateway import PI_CONTROLLER_CODEPAGE
from pipython.pidevice.interfaces.pisocket import PISocket

UNITS = {'um': 1e-6, 'µm': 1e-6, 'nm': 1e-9, 'mm': 1e-3, 'm': 1.0}
"""Metres per position unit, by the (lower-case) name ``PUN?`` answers."""


class _Socket(PISocket):
    """
    ``PISocket`` that waits for replies in ``select`` and may be closed twice.

    pipython's own ``read`` polls a non-blocking socket: the waiting thread spins holding the
    GIL, which starves the node's executor thread (Python hands the GIL over every 5 ms).
    This one blocks in ``select`` up to the reply timeout, and a connection closed by the
    controller raises at once instead of reading empty strings until the timeout. Framing,
    parsing and error handling stay pipython's (``GCSMessages``). ``close`` tolerates the
    second call that ``GCSDevice.__del__`` makes.
    """

    # PISocket's state (pipython has no type information)
    _socket: socket.socket | None  # None once closed
    _timeout: int  # reply timeout (ms)
    _connected: bool

    def read(self) -> str:
        sock = self._socket
        if sock is None:
            raise ConnectionResetError('connection closed')
        ready, _, _ = select.select([sock], [], [], self._timeout / 1000.0)
        if not ready:
            return ''
        try:
            received = sock.recv(2048)
        except BlockingIOError:
            return ''
        if not received:
            raise ConnectionResetError('connection closed by the controller')
        return received.decode(encoding=PI_CONTROLLER_CODEPAGE, errors='ignore')

    def close(self) -> None:
        if self._socket is None:
            return
        sock, self._socket, self._connected = self._socket, None, False
        try:
            sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        sock.close()


def _split_answers(received: str) -> list[str]:
    """Return the whole answers in ``received``, each without its final line feed."""
    answers, start = [], 0
    for i, char in enumerate(received):
        if char == '\n' and (i == 0 or received[i - 1] != ' '):
            answers.append(received[start:i])
            start = i + 1
    return answers


def _keyed_value(answer: str, key: str) -> float:
    """
    Return the number of a one-line answer ``key=value`` (``POS? 1``: ``1=12.5``).

    pipython's ``getdict_oneitem`` would take the value whatever the key; this refuses an
    answer about another axis or channel.
    """
    name, sign, value = answer.strip().partition('=')
    if not sign or name.strip() != key:
        raise ValueError(f'answer {answer!r} is not {key}=<value>')
    return float(value)


def _text(error: GCSError) -> str:
    return GCSError.translate_error(error.val) if hasattr(error, 'val') else str(error)


class PiGcsDriver(StageDriver):
    """
    A PI GCS 2 controller through ``pipython``'s TCP socket.

    Parameters
    ----------
    values : Mapping
        ``host``, ``port``, ``connect_timeout`` (s), ``reply_timeout`` (s), ``stage_axis``,
        ``output_channel``, ``position_unit``, ``force_channel``, ``force_gain`` (N/V),
        ``force_offset`` (N), ``voltage_min`` / ``voltage_max`` (V, the range the control side
        was configured for) and ``safe_voltage`` (V) of the ``stage_bridge`` set.

    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        super().__init__(values)
        self.where = f'{values["host"]}:{values["port"]}'
        self.axis = str(values['stage_axis'])
        self.channel = int(values['output_channel'])
        self.force_channel = int(values['force_channel'])
        self._device: Any = None
        self._socket: _Socket | None = None
        self._scale = 1e-6  # m per position unit

    # -- connection ----------------------------------------------------------------------
    def _connect(self) -> None:
        host, port = self.values['host'], self.values['port']
        previous = socket.getdefaulttimeout()
        socket.setdefaulttimeout(self.values['connect_timeout'])  # PISocket connects blocking
        try:
            self._socket = _Socket(host, port)
        except OSError as error:
            raise ConnectError(f'cannot reach the PI GCS controller at {host}:{port} '
                               f'(connect_timeout {self.values["connect_timeout"]:g} s): '
                               f'{error.strerror or error}') from None
        finally:
            socket.setdefaulttimeout(previous)
        self._socket.settimeout(int(self.values['reply_timeout'] * 1000))
        try:
            self._device = GCSDevice(gateway=self._socket)  # asks CSV? for the GCS version
        except GCSError as error:
            raise ConnectionLost(f'PI GCS controller at {self.where} does not answer: '
                                 f'{_text(error)}') from None

    def open(self) -> DeviceLimits:
        """Connect, check axis, unit and ranges against the device; command the safe voltage."""
        self.close()
        self._connect()
        try:
            limits = self._configure()
        except (DriverError, ConfigMismatch):
            self.close()
            raise
        except GCSError as error:
            self.close()
            raise DeviceError(getattr(error, 'val', -1), _text(error)) from None
        except OSError as error:
            self.close()
            raise ConnectionLost(f'PI GCS controller at {self.where}: {error}') from None
        self.limits = limits
        self.write_voltage(self.values['safe_voltage'])
        return limits

    def _configure(self) -> DeviceLimits:
        dev, axis, values = self._device, self.axis, self.values
        dev.errcheck = True
        identification = dev.qIDN().strip()
        dev.qERR()  # start with an empty error queue
        axes = dev.qSAI()
        if axis not in axes:
            raise ConfigMismatch(f'stage_axis = {axis!r}: the controller at {self.where} '
                                 f'({identification}) has axes {", ".join(axes)}')
        unit = str(dev.qPUN(axis)[axis]).strip().lower()
        if unit != values['position_unit'] or unit not in UNITS:
            raise ConfigMismatch(f'position_unit = {values["position_unit"]!r}: axis {axis} '
                                 f'of the controller at {self.where} reports {unit!r}')
        self._scale = UNITS[unit]
        try:
            low = float(dev.qVMI(self.channel)[self.channel])
            high = float(dev.qVMA(self.channel)[self.channel])
        except GCSError as error:
            raise ConfigMismatch(f'output_channel = {self.channel}: the controller at '
                                 f'{self.where} refuses VMI?/VMA?: {_text(error)}') from None
        for name in ('voltage_min', 'voltage_max', 'safe_voltage'):
            if not low <= values[name] <= high:
                raise ConfigMismatch(f'{name} = {values[name]:g} V lies outside the output '
                                     f'range [{low:g}, {high:g}] V that channel {self.channel} '
                                     f'of the controller at {self.where} reports')
        travel = (float(dev.qTMN(axis)[axis]) * self._scale,
                  float(dev.qTMX(axis)[axis]) * self._scale)
        try:
            dev.qTAV(self.force_channel)
        except GCSError as error:
            raise ConfigMismatch(f'force_channel = {self.force_channel}: the controller at '
                                 f'{self.where} refuses TAV?: {_text(error)}') from None
        dev.SVO(axis, False)  # open loop: SVA sets the amplifier voltage
        if dev.qSVO(axis)[axis]:
            raise ConfigMismatch(f'axis {axis} of the controller at {self.where} stays in '
                                 'closed loop (SVO? = 1)')
        dev.errcheck = False  # the loop asks ERR? itself, once per step
        return DeviceLimits(low, high, travel[0], travel[1], identification)

    # -- the loop ------------------------------------------------------------------------
    def _exchange(self, what: str, lines: str, answers: int) -> list[str]:
        """
        Send ``lines`` in one write; return the ``answers`` (>= 1) answers that follow, in order.

        An answer ends with a line feed that no space precedes (GCS: the lines of a
        multi-line answer but the last end with a space). No answer within ``reply_timeout``,
        or a closed socket, raises ConnectionLost naming the controller and the commands.
        """
        sock = self._socket
        if sock is None or self._device is None:
            raise ConnectionLost(f'PI GCS controller at {self.where} is not connected')
        received = ''
        timeout = self.values['reply_timeout']
        try:
            sock.send(lines)
            deadline = time.monotonic() + timeout
            while True:
                received += sock.read()  # waits up to reply_timeout; '' when nothing came
                whole = _split_answers(received)
                if len(whole) >= answers:
                    break
                if time.monotonic() >= deadline:
                    raise ConnectionLost(f'PI GCS controller at {self.where}: {what}: no '
                                         f'answer within reply_timeout {timeout:g} s')
        except OSError as error:  # a closed socket
            raise ConnectionLost(f'PI GCS controller at {self.where}: {what}: '
                                 f'{error}') from None
        return whole[:answers]

    def read_sample(self) -> Sample:
        """Return position (``POS?``, m) and force (``TAV?`` calibrated, N): one exchange."""
        now = time.time()
        channel = str(self.force_channel)
        what = 'POS?/TAV?'
        pos, tav = self._exchange(what, f'POS? {self.axis}\nTAV? {channel}\n', 2)
        try:
            position = _keyed_value(pos, self.axis) * self._scale
            volts = _keyed_value(tav, channel)
        except ValueError as error:  # a garbled answer, or the empty one of a failed query
            raise ConnectionLost(f'PI GCS controller at {self.where}: {what}: '
                                 f'{error}') from None
        force = self.values['force_gain'] * volts + self.values['force_offset']
        if not (math.isfinite(position) and math.isfinite(force)):
            raise ConnectionLost(f'PI GCS controller at {self.where}: non-finite reading '
                                 f'(POS? {position!r}, TAV? {volts!r})')
        return Sample(now, position, force)

    def write_voltage(self, voltage: float) -> float:
        """Send ``SVA`` with ``voltage`` clamped to the device range and ``ERR?``: one exchange."""
        value = self.limits.clamp(voltage)
        (answer,) = self._exchange('SVA/ERR?', f'SVA {self.axis} {value!r}\nERR?\n', 1)
        try:
            code = int(answer)
        except ValueError:
            raise ConnectionLost(f'PI GCS controller at {self.where}: ERR?: garbled answer '
                                 f'{answer!r}') from None
        if code:
            raise DeviceError(code, GCSError.translate_error(code))
        return value

    def close(self) -> None:
        """Close the socket (idempotent); the controller keeps the last voltage."""
        sock, device, self._socket, self._device = self._socket, self._device, None, None
        if device is not None and sock is not None:  # a device has its socket
            # pipython keeps connection callbacks per class: a closed device's callback would
            # talk over its dead socket when the next connection opens.
            sock.unregister_connection_status_changed_callback(device.connection_status_changed)
        if sock is not None:
            sock.close()
