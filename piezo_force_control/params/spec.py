"""
One parameter's declaration and check (:class:`ParamSpec`), the error it raises, node names.

Nothing here knows a particular parameter: the tables are in :mod:`.tables` and
:mod:`.device_tables` (and in extensions, :mod:`.registry`; the control laws' rows in their
own modules). It imports nothing of the package, so the core may declare its rows with it
(:func:`p`) and write its cross-checks with :func:`blame` and :func:`below`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any, Union

ParamValue = Union[bool, int, float, str, list]

NODE_PLANT = 'plant_sim'
"""The simulator's node: its table is registered by the simulator package (an extension)."""
NODE_OBSERVER = 'disturbance_observer'
NODE_CONTROLLER = 'force_controller'
NODE_RECORDER = 'bag_recorder'
NODE_BRIDGE = 'stage_bridge'
NODE_EXCITE = 'excite'


class ParameterError(ValueError):
    """A parameter value was rejected; the message names the parameter, value and limit."""

    def __init__(self, name: str, value: Any, reason: str, unit: str = '') -> None:
        super().__init__(f'{name} = {value!r}{" " + unit if unit else ""} rejected: {reason}')
        self.name = name
        self.value = value
        self.reason = reason


def blame(changed: frozenset[str], *names: str) -> str:
    """Return the first of ``names`` that was just set, else the first of ``names``."""
    return next((name for name in names if name in changed), names[0])


def below(values: Mapping[str, Any], changed: frozenset[str], low: str, high: str,
          unit: str) -> None:
    """Raise naming the parameter just set unless ``values[low] < values[high]``."""
    if values[low] < values[high]:
        return
    if blame(changed, low, high) == low:
        raise ParameterError(low, values[low], f'must stay below {high} = {values[high]:g} '
                             f'{unit}', unit)
    raise ParameterError(high, values[high], f'must stay above {low} = {values[low]:g} {unit}',
                         unit)


GROUP_RULE = ('set one at a time, a member valid on its own is accepted; the group acts once '
              'its members agree, until then the values in use hold (pending.<group> in '
              'force_controller\'s /diagnostics, a warning in the log)')
"""The rule for grouped parameters, as descriptions and the README's table state it."""


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter: type (from the default), unit, physical range and description.

    ``low``/``high`` are inclusive unless ``low_open`` (then the value must be > low).
    ``read_only`` marks structural values (rates, topic layout) fixed after start-up.
    ``group`` names the parameters that only make sense together (equal-length lists): a
    live set of one member is checked on its own and the group is applied once its members
    agree (:func:`~.groups.resolve`, :data:`GROUP_RULE`).
    """

    name: str
    default: ParamValue
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    read_only: bool = False
    choices: tuple[str, ...] = ()
    group: str = ''

    @property
    def note(self) -> str:
        """Return the flags the description gets (read-only, group), '' if none."""
        if self.read_only:
            return ' (read-only)'
        return f' (group {self.group}: {GROUP_RULE})' if self.group else ''

    @property
    def kind(self) -> type:
        """Python type of the value (arrays are ``list``)."""
        return type(self.default)

    @property
    def element(self) -> type:
        """Element type of an array parameter (``float`` when its default is empty)."""
        return type(self.default[0]) if isinstance(self.default, list) and self.default else float

    def check(self, value: Any) -> ParamValue:
        """Return ``value`` if it fits this parameter, else raise :class:`ParameterError`."""
        kind = self.kind
        if kind is float:
            if isinstance(value, int) and not isinstance(value, bool):
                value = float(value)  # `ros2 param set node gain 3` sends an integer
            if not isinstance(value, float):
                raise ParameterError(self.name, value, f'expects a double ({self.unit or "-"})')
            self._check_range(value)
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(self.name, value, 'expects an integer')
            self._check_range(value)
        elif kind is bool:
            if not isinstance(value, bool):
                raise ParameterError(self.name, value, 'expects true or false')
        elif kind is str:
            if not isinstance(value, str):
                raise ParameterError(self.name, value, 'expects a string')
            if self.choices and value not in self.choices:
                raise ParameterError(self.name, value,
                                     f'must be one of {", ".join(self.choices)}')
        elif self.element is str:
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise ParameterError(self.name, value, 'expects a list of strings')
            value = list(value)
        else:
            if not isinstance(value, (list, tuple)) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise ParameterError(self.name, value, 'expects a list of doubles')
            value = [float(v) for v in value]
            for v in value:
                self._check_range(v)
        return value

    def _check_range(self, value: float) -> None:
        if not math.isfinite(value):
            raise ParameterError(self.name, value, 'must be finite')
        if self.low is not None:
            if self.low_open and not value > self.low:
                raise ParameterError(self.name, value,
                                     f'must be > {self.low} {self.unit}'.rstrip())
            if not self.low_open and value < self.low:
                raise ParameterError(self.name, value,
                                     f'must be >= {self.low} {self.unit}'.rstrip())
        if self.high is not None and value > self.high:
            raise ParameterError(self.name, value, f'must be <= {self.high} {self.unit}'.rstrip())


def p(name: str, default: ParamValue, unit: str, description: str, **kw: Any) -> ParamSpec:
    return ParamSpec(name, default, unit, description, **kw)
