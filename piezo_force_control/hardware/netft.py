"""
Force from an ATI Net F/T-compatible RDT UDP stream, alone or combined with a stage driver.

Our own small client of the documented RDT protocol (:mod:`.rdt`), not the ``netft`` package:
that package (2.0.1, 2021) reads with blocking ``recv`` in its own thread and keeps neither
sequence numbers nor status words, so it can neither drop an out-of-order or malformed
packet nor tell how old its value is, which the bridge must.
"""

from __future__ import annotations

from collections.abc import Mapping
import socket
import struct
import sys
import time
from typing import Any

from piezo_force_control.hardware import rdt
from piezo_force_control.hardware.driver import (ConnectError, DeviceLimits, DriverError,
                                                 Sample, StageDriver)


_SO_TIMESTAMPNS = 35 if sys.platform.startswith('linux') else None
"""Linux's SO_TIMESTAMPNS (= SCM_TIMESTAMPNS): the kernel stamps each datagram's arrival."""
_TIMESPEC = struct.Struct('@qq')


def _receive(sock: socket.socket) -> tuple[bytes, float]:
    """Return one datagram and its arrival time (s, system time; kernel stamp on Linux)."""
    if _SO_TIMESTAMPNS is None:
        return sock.recv(64), time.time()
    packet, ancillary, _, _ = sock.recvmsg(64, socket.CMSG_SPACE(_TIMESPEC.size))
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(data) >= 16:
            seconds, nanoseconds = _TIMESPEC.unpack(data[:_TIMESPEC.size])
            return packet, seconds + nanoseconds * 1e-9
    return packet, time.time()


class StaleForce(DriverError):
    """No valid RDT packet arrived within ``netft.max_age``."""


class NetFTForce:
    """
    Client of one RDT stream: the newest valid force sample and the packet counters.

    Parameters
    ----------
    values : Mapping
        ``netft.host``, ``netft.port``, ``netft.axis``, ``netft.counts_per_force`` (counts/N),
        ``netft.bias`` (N, subtracted) and ``netft.max_age`` (s) of the ``stage_bridge`` set.

    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.address = (values['netft.host'], values['netft.port'])
        self.index = rdt.AXES[values['netft.axis']]
        self.counts_per_force = values['netft.counts_per_force']
        self.bias = values['netft.bias']
        self.max_age = values['netft.max_age']
        self.validator = rdt.RdtValidator()
        self._socket: socket.socket | None = None
        self._force = 0.0
        self._received = -float('inf')

    def open(self) -> None:
        """Ask the sensor to stream; wait up to ``max_age`` for the first valid packet."""
        host, port = self.address
        try:
            self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._socket.connect(self.address)
            if _SO_TIMESTAMPNS is not None:
                self._socket.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
            self._socket.send(rdt.request(rdt.CMD_START, 0))
            self._socket.settimeout(max(self.max_age, 0.05))
            deadline = time.monotonic() + max(self.max_age, 0.05) * 10
            while time.monotonic() < deadline and self._received == -float('inf'):
                self._take(*_receive(self._socket))
        except OSError as error:
            self.close()
            raise ConnectError(f'Net F/T RDT stream at {host}:{port} unreachable: {error}')
        if self._received == -float('inf'):
            self.close()
            raise ConnectError(f'Net F/T RDT stream at {host}:{port}: no valid packet')
        self._socket.setblocking(False)

    def _take(self, packet: bytes, received: float) -> None:
        record = self.validator.check(packet)
        if record is not None:
            self._force = record.counts[self.index] / self.counts_per_force - self.bias
            self._received = received

    def read(self) -> tuple[float, float]:
        """Return ``(force N, arrival time s)`` of the newest valid packet; StaleForce if old."""
        if self._socket is None:
            raise DriverError('Net F/T stream is not open')
        while True:
            try:
                packet, arrival = _receive(self._socket)
            except BlockingIOError:
                break
            except OSError as error:
                raise StaleForce(f'Net F/T RDT stream at {self.address[0]}:{self.address[1]}: '
                                 f'{error}')
            self._take(packet, arrival)
        age = time.time() - self._received
        if age > self.max_age:
            raise StaleForce(f'Net F/T force is {age * 1e3:.1f} ms old (netft.max_age = '
                             f'{self.max_age * 1e3:g} ms)')
        return self._force, self._received

    def close(self) -> None:
        """Stop the stream and close the socket (idempotent)."""
        if self._socket is not None:
            try:
                self._socket.send(rdt.request(rdt.CMD_STOP, 0))
            except OSError:
                pass
            self._socket.close()
            self._socket = None


class WithNetFTForce(StageDriver):
    """
    A stage driver for voltage and position, with the force from a Net F/T stream.

    The sample time is the stage's; the force is the newest valid RDT value, at most
    ``netft.max_age`` old.
    """

    def __init__(self, stage: StageDriver, force: NetFTForce) -> None:
        super().__init__(stage.values)
        self.stage = stage
        self.force = force

    def open(self) -> DeviceLimits:
        """Open the stage, then the force stream."""
        self.limits = self.stage.open()
        try:
            self.force.open()
        except DriverError:
            self.stage.close()
            raise
        return self.limits

    def read_sample(self) -> Sample:
        """Return the stage's sample with the stream's force."""
        sample = self.stage.read_sample()
        force, _ = self.force.read()
        return sample._replace(force=force)

    def write_voltage(self, voltage: float) -> float:
        """Command ``voltage`` through the stage driver."""
        return self.stage.write_voltage(voltage)

    def safe_stop(self) -> None:
        """Command the safe voltage through the stage driver."""
        self.stage.safe_stop()

    def close(self) -> None:
        """Close the stream and the stage."""
        self.force.close()
        self.stage.close()

    def counters(self) -> dict[str, int]:
        """Return the stage's event counts and the RDT packet counts, prefixed ``rdt_``."""
        counts = dict(self.stage.counters())
        counts.update({f'rdt_{k}': v for k, v in self.force.validator.counters.items()})
        return counts
