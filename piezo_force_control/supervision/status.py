"""The safety state as one line of ``/diagnostics``: OK, WARN or ERROR with its reason."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
import enum

from piezo_force_control.supervision.safety import SafetySupervisor


class Level(enum.IntEnum):
    """Severity of the safety state, numbered as ``diagnostic_msgs/DiagnosticStatus``."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass(frozen=True)
class Status:
    """
    One line of ``/diagnostics``.

    Attributes
    ----------
    level : Level
        OK, WARN or ERROR.
    message : str
        Human-readable state, with the reason of a fault or warning.

    """

    level: Level
    message: str


def summarize(supervisor: SafetySupervisor, steps: int, clamped: int, slew_limited: int,
              notes: Iterable[str] = ()) -> Status:
    """
    Return the safety state over a reporting window.

    Parameters
    ----------
    supervisor : SafetySupervisor
        The latch and the inputs.
    steps, clamped, slew_limited : int
        Control steps in the window, and how many of them hit the amplifier range or the
        slew limit.
    notes : iterable of str
        Further warnings of the window (an ignored setpoint, ...).

    Returns
    -------
    Status
        ERROR while a fault is latched, WARN when the window had clamped or slew-limited
        steps, notes, or the inputs are incomplete, else OK.

    """
    if supervisor.latched:
        return Status(Level.ERROR, f'fault latched, commanding safe_voltage '
                                   f'{supervisor.config.safe_voltage:g} V: {supervisor.reason}')
    warnings = list(notes)
    if clamped:
        warnings.append(f'voltage clamped to the amplifier range in {clamped} of {steps} steps')
    if slew_limited:
        warnings.append(f'voltage slew-limited in {slew_limited} of {steps} steps')
    if not supervisor.armed:
        warnings.append('waiting for inputs: ' + ', '.join(supervisor.watchdog.missing()))
    if warnings:
        return Status(Level.WARN, '; '.join(warnings))
    return Status(Level.OK, f'controlling ({steps} steps)')
