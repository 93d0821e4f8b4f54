"""
What the control loop reports on ``/diagnostics``: the window's counts, its notes, its values.

The node publishes a report now and then (:meth:`LoopReport.values`) and at once when the
safety level changes; every periodic report starts a new window (:meth:`LoopReport.restart`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from piezo_force_control.laws.chain import Command
from piezo_force_control.loop.protocol import Counts
from piezo_force_control.supervision.safety import SafetySupervisor

MAX_NOTES = 3
"""Notes kept per window (the first ones; later ones are only logged)."""


@dataclass
class Window:
    """Counts of one reporting window of ``/diagnostics``."""

    steps: int = 0
    clamped: int = 0
    slew_limited: int = 0


Notify = Callable[[str, str], None]
"""``notify(level, text)``: level ``'error'`` (a fault latched) or ``'warning'``."""


class LoopReport:
    """
    The counts and notes of the current reporting window.

    Parameters
    ----------
    notify : callable
        Called with ``('warning', text)`` for every note (the node logs it).

    """

    def __init__(self, notify: Notify) -> None:
        self._notify = notify
        self.window = Window()
        self.notes: list[str] = []

    def note(self, text: str) -> None:
        """Report an ignored input or a changed setting in this window."""
        if text not in self.notes and len(self.notes) < MAX_NOTES:
            self.notes.append(text)
        self._notify('warning', text)

    def count(self, command: Command) -> None:
        """Count one answer sent."""
        window = self.window
        window.steps += 1
        window.clamped += command.clamped
        window.slew_limited += command.slew_limited

    def restart(self) -> None:
        """Start a new window: no steps, no notes."""
        self.window = Window()
        self.notes = []


def report_values(safety: SafetySupervisor, voltage: float | None, counts: Counts,
                  report: LoopReport, mode: str, setpoint: float, task: dict[str, str],
                  now: float) -> dict[str, str]:
    """
    Return the key-values of a ``/diagnostics`` report at ``now`` (s).

    ``voltage`` (V) is the last one sent (None before the first answer), ``counts`` the step
    book's, ``mode`` the law in charge, ``setpoint`` F_d (N) and ``task`` the task state.
    """
    window = report.window
    values = {
        'fault': str(safety.latched).lower(),
        'reason': safety.reason,
        'faults': str(safety.faults),
        'mode': mode,
        'force_setpoint_N': f'{setpoint:.6g}',
        'force_limit_N': f'{safety.config.force_limit:g}',
        'safe_voltage_V': f'{safety.config.safe_voltage:g}',
        'voltage_V': '' if voltage is None else f'{voltage:.6g}',
        'steps': str(window.steps),
        'clamped_steps': str(window.clamped),
        'slew_limited_steps': str(window.slew_limited),
        'watchdog_timeout_ms': f'{safety.config.watchdog_timeout * 1e3:.4g}',
        'resent_steps': str(counts.answered),
        'duplicate_messages': str(counts.duplicate),
        'late_messages': str(counts.late),
    }
    values.update(task)
    for name, age in safety.watchdog.ages(now).items():
        values[f'age_{name}_ms'] = f'{age * 1e3:.4g}'
    return values
