"""
The desired force F_d of each step: the ``force_setpoint`` parameter or message, or a profile.

A profile (``profile.*`` parameters, :mod:`.profiles`) starts at the first step after it was
set and plays on the steps' stamps; a ``force_setpoint`` message ends it. A setpoint not below
``force_limit`` is never taken.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import math
from typing import Any

from piezo_force_control.loop.profiles import from_params as profile_from_params
from piezo_force_control.loop.profiles import Profile
from piezo_force_control.params.spec import p as _p, ParamSpec


PARAMS: tuple[ParamSpec, ...] = (
    # The rows of force_controller that are no law's own (controller_specs adds those).
    _p('force_setpoint', 0.05, 'N', 'Desired force F_d until a force_setpoint message arrives'),
)
"""The setpoint row of :class:`SetpointSource`."""

Note = Callable[[str], None]
"""``note(text)``: report an ignored input or a changed setting."""


class SetpointSource:
    """
    Where F_d (N) comes from, and what a setpoint message or a new parameter set changes.

    Parameters
    ----------
    values : mapping
        The ``force_controller`` parameter set.

    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.setpoint: float = float(values['force_setpoint'])
        self.profile: Profile | None = profile_from_params(values)
        self.profile_start: int | None = None  # stamp (ns) of the profile's t = 0

    def at(self, stamp: int) -> float:
        """Return F_d (N) of the step stamped ``stamp`` (ns): the profile's, or the held one."""
        if self.profile is None:
            return self.setpoint
        if self.profile_start is None:
            self.profile_start = stamp
        return self.profile((stamp - self.profile_start) * 1e-9)

    def take(self, value: float, force_limit: float, note: Note) -> None:
        """
        Take a finite ``force_setpoint`` message ``value`` (N).

        One not below ``force_limit`` (N) is ignored with a note: the setpoint in use, or the
        running profile, holds. Otherwise it ends a profile.
        """
        if not value < force_limit:
            note(f'force_setpoint message {value:g} N ignored: not below force_limit '
                 f'{force_limit:g} N (holding {self.setpoint:g} N)')
            return
        if self.profile is not None:
            note(f'force_setpoint message {value:g} N ends the setpoint profile')
            self.profile = None
        self.setpoint = value

    def ignore_not_finite(self, value: float, note: Note) -> bool:
        """Return True (with a note) if the message ``value`` is not finite and so ignored."""
        if math.isfinite(value):
            return False
        note(f'force_setpoint message {value!r} ignored: not finite (holding '
             f'{self.setpoint:g} N)')
        return True

    def apply(self, values: Mapping[str, Any], changed: set[str], force_limit: float,
              note: Note) -> None:
        """
        Take a validated parameter set; ``force_limit`` (N) is the new limit.

        A new profile restarts at the next step (the same profile set again, as a load of a
        dump does, plays on). A changed ``force_setpoint``, or a setpoint in use that is not
        below the new limit, gives the parameter's value.
        """
        profile = profile_from_params(values)  # validated: params.cross_check
        if profile != self.profile:
            self.profile = profile
            self.profile_start = None
        if 'force_setpoint' in changed or not self.setpoint < force_limit:
            if 'force_setpoint' not in changed:
                note(f'force_setpoint {self.setpoint:g} N is not below the new force_limit '
                     f'{force_limit:g} N: back to the parameter force_setpoint '
                     f'{values["force_setpoint"]:g} N')
            self.setpoint = float(values['force_setpoint'])
