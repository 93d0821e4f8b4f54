"""
The ATI Net F/T RDT (Raw Data Transfer) UDP protocol: packets and their validation (pure).

From the publicly documented protocol (ATI Net F/T manual, "UDP interface using RDT"; all
fields big-endian): a request is ``uint16 header = 0x1234, uint16 command, uint32
sample_count`` (command 2 starts streaming, 0 stops; 0 samples = forever); each record is
``uint32 rdt_sequence, uint32 ft_sequence, uint32 status, int32 Fx, Fy, Fz, Tx, Ty, Tz`` with
forces in counts (divide by the sensor's counts per force). The validator drops a record of
the wrong size, with a non-zero status word, or not newer than the last accepted one
(sequence numbers compared modulo 2^32), and counts each reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import struct
from typing import NamedTuple

RDT_PORT = 49152
"""UDP port of a Net F/T sensor's RDT server."""
HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START = 0x0002
REQUEST = struct.Struct('>HHI')
RECORD = struct.Struct('>III6i')
AXES = {'x': 0, 'y': 1, 'z': 2}


def request(command: int, samples: int = 0) -> bytes:
    """Return an RDT request packet (8 bytes)."""
    return REQUEST.pack(HEADER, command, samples)


def parse_request(packet: bytes) -> tuple[int, int]:
    """Return ``(command, sample_count)`` of a request; ValueError if it is not one."""
    if len(packet) != REQUEST.size:
        raise ValueError(f'RDT request of {len(packet)} bytes, expected {REQUEST.size}')
    header, command, samples = REQUEST.unpack(packet)
    if header != HEADER:
        raise ValueError(f'RDT request header 0x{header:04x}, expected 0x{HEADER:04x}')
    return command, samples


class Record(NamedTuple):
    """One RDT record: sequence numbers, status word, forces and torques in counts."""

    rdt_sequence: int
    ft_sequence: int
    status: int
    counts: tuple[int, int, int, int, int, int]


def encode(record: Record) -> bytes:
    """Return the 36-byte packet of ``record``."""
    return RECORD.pack(record.rdt_sequence, record.ft_sequence, record.status, *record.counts)


def newer(sequence: int, last: int) -> bool:
    """Return True if ``sequence`` comes after ``last`` (serial-number arithmetic mod 2^32)."""
    difference = (sequence - last) & 0xFFFFFFFF
    return 0 < difference < 0x80000000


@dataclass
class RdtValidator:
    """
    Accept RDT packets that are well-formed, error-free and newer than the last one accepted.

    Attributes
    ----------
    counters : dict of str to int
        ``accepted``, ``malformed`` (wrong size), ``status`` (non-zero status word) and
        ``out_of_order`` (sequence not after the last accepted, duplicates included).

    """

    last: int | None = None
    counters: dict[str, int] = field(default_factory=lambda: dict.fromkeys(
        ('accepted', 'malformed', 'status', 'out_of_order'), 0))

    def check(self, packet: bytes) -> Record | None:
        """Return the record of ``packet`` if accepted, else None (and count why)."""
        if len(packet) != RECORD.size:
            self.counters['malformed'] += 1
            return None
        fields = RECORD.unpack(packet)
        record = Record(fields[0], fields[1], fields[2], tuple(fields[3:]))
        if record.status != 0:
            self.counters['status'] += 1
            return None
        if self.last is not None and not newer(record.rdt_sequence, self.last):
            self.counters['out_of_order'] += 1
            return None
        self.last = record.rdt_sequence
        self.counters['accepted'] += 1
        return record
