"""
The one interface of a stage driver, its errors, and the registry that picks one by name.

A driver opens a connection (reading the device's own limits), reads one sample (position,
force, sample time), writes one voltage (clamped to the device's limits), commands the safe
voltage and closes. The control side never imports the simulator: a driver another package
brings (the simulator's ``sim``) is an entry point of group :data:`DRIVER_GROUP`, loaded by
its import path only when chosen.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
import importlib
from importlib import metadata
import math
from typing import Any, NamedTuple


class DriverError(RuntimeError):
    """A driver failed; ``str()`` is one line naming what failed."""


class ConnectError(DriverError):
    """The device could not be reached (host, port and the OS reason in the message)."""


class ConnectionLost(DriverError):
    """An open connection broke (closed by the peer, reply timeout)."""


class DeviceError(DriverError):
    """
    The device reported an error (for GCS: the ``ERR?`` code and its text).

    Parameters
    ----------
    code : int
        The device's error code.
    text : str
        The device's or vendor library's text for ``code``.

    """

    def __init__(self, code: int, text: str) -> None:
        super().__init__(f'device error {code}: {text}')
        self.code = code
        self.text = text


class ConfigMismatch(ValueError):
    """The configured axis, unit or range does not match what the device reports."""


@dataclass(frozen=True)
class DeviceLimits:
    """
    What the device reports about itself when opened.

    Parameters
    ----------
    voltage_min, voltage_max : float
        Output voltage range of the amplifier channel (V).
    position_min, position_max : float
        Travel range of the axis (m); infinite where the device does not say.
    identification : str
        The device's identification string (e.g. ``*IDN?``).

    """

    voltage_min: float
    voltage_max: float
    position_min: float = -math.inf
    position_max: float = math.inf
    identification: str = ''

    def __post_init__(self) -> None:
        if not (math.isfinite(self.voltage_min) and math.isfinite(self.voltage_max)
                and self.voltage_min < self.voltage_max):
            raise DriverError(f'device voltage range [{self.voltage_min}, {self.voltage_max}] V '
                              'is not a finite, non-empty interval')

    def clamp(self, voltage: float) -> float:
        """Return ``voltage`` (V) clamped to [voltage_min, voltage_max]; NaN is refused."""
        if not math.isfinite(voltage):
            raise ValueError(f'voltage {voltage!r} is not finite')
        return min(max(voltage, self.voltage_min), self.voltage_max)


class Sample(NamedTuple):
    """
    One reading of the stage's sensors.

    Attributes
    ----------
    time : float
        Sample time (s, system time, ``time.time()``): when the sensors were read.
    position : float
        Displacement x (m).
    force : float
        Contact force (N), calibrated.
    velocity : float
        Velocity x' (m/s) where the source measures it, else NaN (a real stage does not).

    """

    time: float
    position: float
    force: float
    velocity: float = math.nan


class StageDriver(ABC):
    """
    A stage: voltage out, position and force in.

    Parameters
    ----------
    values : Mapping
        The ``stage_bridge`` parameter set (see :mod:`piezo_force_control.params`).

    """

    limits: DeviceLimits

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.values = dict(values)

    @abstractmethod
    def open(self) -> DeviceLimits:
        """Connect, check the configuration against the device, return its limits."""

    @abstractmethod
    def read_sample(self) -> Sample:
        """Return the newest sensor reading."""

    @abstractmethod
    def write_voltage(self, voltage: float) -> float:
        """Command ``voltage`` (V) clamped to the device limits; return the value sent."""

    def safe_stop(self) -> None:
        """Command the safe voltage (parameter ``safe_voltage``); best effort."""
        self.write_voltage(self.values['safe_voltage'])

    @abstractmethod
    def close(self) -> None:
        """Release the connection (idempotent)."""

    def counters(self) -> dict[str, int]:
        """Return driver-specific event counters for ``/diagnostics`` (e.g. dropped packets)."""
        return {}


DRIVERS: dict[str, str] = {
    'pi_gcs': 'piezo_force_control.hardware.pi_gcs:PiGcsDriver',
}
"""This package's stage drivers by the name of parameter ``driver`` (import paths)."""

DRIVER_GROUP = 'piezo_force_control.drivers'
"""Entry-point group of the drivers other packages bring (``sim``: the simulated stage)."""


def drivers() -> dict[str, str]:
    """Return every known driver's import path by name: :data:`DRIVERS` and the entry points."""
    found = dict(DRIVERS)
    for entry in metadata.entry_points(group=DRIVER_GROUP):
        found.setdefault(entry.name, entry.value)
    return found


NETFT_SUFFIX = '+netft'


def _load(path: str) -> type:
    module, _, name = path.partition(':')
    return getattr(importlib.import_module(module), name)


def make_driver(values: Mapping[str, Any]) -> StageDriver:
    """
    Return the (unopened) driver that parameter ``driver`` names.

    ``pi_gcs`` and ``sim`` drive voltage and read position and force; ``<driver>+netft``
    (``pi_gcs+netft`` in the parameter table) takes the force from a Net F/T RDT stream.
    """
    name = values['driver']
    base = name[:-len(NETFT_SUFFIX)] if name.endswith(NETFT_SUFFIX) else name
    known = drivers()
    if base not in known:
        raise ValueError(f'driver = {name!r}: unknown; known: '
                         + ', '.join(list(known) + [d + NETFT_SUFFIX for d in known]))
    stage = _load(known[base])(values)
    if base == name:
        return stage
    from piezo_force_control.hardware.netft import NetFTForce, WithNetFTForce
    return WithNetFTForce(stage, NetFTForce(values))
