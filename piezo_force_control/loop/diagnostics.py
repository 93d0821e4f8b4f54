"""
What the control loop reports on ``/diagnostics``: the window's counts, its notes, its values.

The node publishes a report now and then (:meth:`LoopReport.values`) and at once when the
safety level changes; every periodic report starts a new window (:meth:`LoopReport.restart`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from piezo_force_control.laws.chain import Command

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
