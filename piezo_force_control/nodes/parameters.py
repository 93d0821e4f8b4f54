"""
A node's ROS parameters from the one table: descriptors, type coercion, validated sets.

:class:`ParameterBinding` declares every parameter of a node's table
(:mod:`piezo_force_control.params`) and keeps the set in use validated and applied.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
import sys
from typing import Any

from piezo_force_control import params
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter
import yaml

_TYPES = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
          bool: ParameterType.PARAMETER_BOOL, str: ParameterType.PARAMETER_STRING,
          list: ParameterType.PARAMETER_DOUBLE_ARRAY}
_BIG = sys.float_info.max


def descriptor(spec: params.ParamSpec) -> ParameterDescriptor:
    """Return the ROS descriptor of a parameter: type, unit in the description, range."""
    unit = f' [{spec.unit}]' if spec.unit else ''
    choices = f' One of: {", ".join(spec.choices)}.' if spec.choices else ''
    kind = _TYPES[spec.kind]
    if spec.kind is list and spec.element is str:
        kind = ParameterType.PARAMETER_STRING_ARRAY
    desc = ParameterDescriptor(name=spec.name, type=kind,
                               description=f'{spec.description}{unit}.{choices}'
                               + (spec.note if spec.group else ''),
                               read_only=spec.read_only)
    if spec.low is not None or spec.high is not None:
        low = -_BIG if spec.low is None else spec.low
        high = _BIG if spec.high is None else spec.high
        if spec.kind is float:
            desc.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                            to_value=float(high))]
        elif spec.kind is int:
            desc.integer_range = [IntegerRange(
                from_value=int(max(low, -2**63)), to_value=int(min(high, 2**63 - 1)))]
        if spec.low_open:
            desc.additional_constraints = f'must be > {spec.low:g}'
    return desc


_ARRAY_TYPES = (Parameter.Type.BYTE_ARRAY, Parameter.Type.BOOL_ARRAY,
                Parameter.Type.INTEGER_ARRAY, Parameter.Type.DOUBLE_ARRAY,
                Parameter.Type.STRING_ARRAY)


def _array_type(spec: params.ParamSpec) -> Parameter.Type:
    return Parameter.Type.STRING_ARRAY if spec.element is str else Parameter.Type.DOUBLE_ARRAY


def _coerced(spec: params.ParamSpec | None, parameter: Parameter) -> Parameter:
    """
    Return ``parameter`` with the type of its table entry where the value means the same.

    ``ros2 param set node gain 3`` sends an INTEGER, ``[0, 1]`` an INTEGER_ARRAY, ``[]``
    (also what ``ros2 param load`` sends for a dumped empty list) a BOOL_ARRAY, and ``1e-05``
    or ``[0.0, 1e-05]`` (also in a load of a dump) a STRING, since PyYAML reads a float
    without a dot as a string: taken as the DOUBLE (or typed array) the table declares,
    instead of "wrong parameter type".
    """
    kind = parameter.type_
    if spec is None:
        return parameter
    if spec.kind is float and kind == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    if kind == Parameter.Type.STRING and spec.kind in (float, list) and spec.element is float:
        try:
            parsed = yaml.safe_load(parameter.value)
            if spec.kind is float:
                return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parsed))
            return Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY,
                             [float(v) for v in parsed])
        except (TypeError, ValueError, yaml.YAMLError):
            return parameter  # not a number: rclpy rejects the type
    if spec.kind is list and kind in _ARRAY_TYPES:
        if not len(parameter.value):
            return Parameter(parameter.name, _array_type(spec), [])
        if spec.element is float and kind == Parameter.Type.INTEGER_ARRAY:
            return Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY,
                             [float(v) for v in parameter.value])
    return parameter


class ParameterBinding:
    """
    Declare a node's parameters from the table and keep them validated and applied.

    Every parameter of ``params.specs(node_name)`` is declared with its descriptor and a value
    (an empty list as a typed empty array), so every one can be got and dumped. A set
    (``ros2 param set``, ``ros2 param load``, a parameter-service call) of table parameters is
    checked with the rest of the set by :func:`piezo_force_control.params.groups.resolve`:
    an invalid value, or one inconsistent with the values in use, is rejected with the reason
    and changes nothing; a member of a group (``profile.times`` / ``profile.forces``) valid on
    its own is accepted, and its group is applied once its members agree (until then
    :attr:`pending` says why and the old values act). Parameters the table does not have
    (rclpy's own: ``use_sim_time``, ``qos_overrides.*``, ``start_type_description_service``)
    are left to rclpy. Types are coerced as :func:`_coerced` says. ``on_change`` is called
    after an accepted set with the complete set in use and the names it applied.

    Parameters
    ----------
    node : Node
        The node.
    node_name : str
        Name of its parameter table in :mod:`piezo_force_control.params`.
    on_change : callable, optional
        ``on_change(values, names)``: the names set (apart from those of a pending group) and
        those of a group applied now.

    """

    def __init__(self, node: Node, node_name: str,
                 on_change: Callable[[dict[str, Any], set[str]], None] | None = None) -> None:
        self._node = node
        self._table = params.specs(node_name)
        self._node_name = node_name
        self._on_change = on_change
        self._coerce_overrides()
        declared = node.declare_parameters('', [
            (name, _array_type(spec) if spec.kind is list and not spec.default
             else spec.default, descriptor(spec))
            for name, spec in self._table.items()])
        # rclpy takes [] for a BYTE_ARRAY, so an empty list is declared by its type, unset;
        # GetParameters answers nothing for a request that names an unset parameter (ros2
        # param get, dump). Set them to the typed empty array (a read-only one cannot be set:
        # its table default is never empty).
        node.set_parameters([Parameter(p.name, _array_type(self._table[p.name]), [])
                             for p in declared if p.type_ == Parameter.Type.NOT_SET
                             and not self._table[p.name].read_only])
        values = {p.name: (list(p.value or ()) if self._table[p.name].kind is list else p.value)
                  for p in declared}
        self.values: dict[str, Any] = params.validate(node_name, values)
        """The set in use (applied), complete and valid."""
        self.requested: dict[str, Any] = dict(self.values)
        """What the parameters hold (differs from :attr:`values` in pending groups)."""
        self.pending: dict[str, str] = {}
        """Pending groups: ``{group: why its requested values are not applied}``."""
        self._resolved: tuple[dict[str, Any], dict[str, str]] | None = None
        node.add_pre_set_parameters_callback(self._coerce)
        node.add_on_set_parameters_callback(self._check)
        node.add_post_set_parameters_callback(self._commit)

    def _coerce_overrides(self) -> None:
        # A params file with `gain: 3` for a double would make declare_parameters raise.
        overrides = getattr(self._node, '_parameter_overrides', {})
        for name, value in list(overrides.items()):
            if value.type_ != Parameter.Type.NOT_SET:  # `[]` in a file: NOT_SET, set later
                overrides[name] = _coerced(self._table.get(name), value)

    def _coerce(self, parameters: list[Parameter]) -> list[Parameter]:
        return [_coerced(self._table.get(p.name), p) for p in parameters]

    def _own(self, parameters: Iterable[Parameter]) -> dict[str, Any]:
        return {p.name: list(p.value) if self._table[p.name].kind is list else p.value
                for p in parameters if p.name in self._table}

    def _check(self, parameters: list[Parameter]) -> SetParametersResult:
        own = self._own(parameters)
        if not own:  # rclpy's own parameters only: rclpy's business
            return SetParametersResult(successful=True)
        try:
            self._resolved = params.groups.resolve(self._node_name, self.values,
                                                   dict(self.requested, **own), own)
        except ValueError as error:
            self._node.get_logger().warning(f'parameter set rejected: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _commit(self, parameters: list[Parameter]) -> None:
        own = self._own(parameters)
        if self._resolved is None or not own:
            return
        values, pending = self._resolved
        self._resolved = None
        self.requested.update(own)
        members = params.groups.groups(self._node_name)
        applied = {name for name in own if self._table[name].group not in pending}
        for group in set(self.pending) - set(pending):
            applied.update(members[group])  # held before, applied now
        logger = self._node.get_logger()
        for group, reason in pending.items():
            if self.pending.get(group) != reason:
                logger.warning(f'group {group} pending (the values in use hold): {reason}')
        for group in set(self.pending) - set(pending):
            logger.info(f'group {group} applied')
        self.pending = pending
        self.values = values
        if applied and self._on_change is not None:
            self._on_change(self.values, applied)
