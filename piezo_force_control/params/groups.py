"""
Grouped parameters: lists that only make sense together, set one at a time (``ros2 param``).

``ros2 param set`` sets one parameter per call and ``ros2 param load`` one after the other, so
a change of ``profile.times`` and ``profile.forces`` passes through a state where they do not
agree. The rule (:data:`~.spec.GROUP_RULE`): a member is accepted if its value is valid on its
own (type, range); its group is applied once the requested values of all its members pass the
node's checks with the rest of the set; until then the values applied before stay in use and
the group is *pending*, with the reason. Anything that is not a group's doing (a scalar out of
range, a force_limit below the profile in use) is rejected as before, and changes nothing.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from piezo_force_control.params.loading import validate
from piezo_force_control.params.registry import specs
from piezo_force_control.params.spec import ParamValue


def groups(node: str) -> dict[str, tuple[str, ...]]:
    """Return ``{group: member names}`` of ``node``'s table, in table order."""
    found: dict[str, list[str]] = {}
    for name, spec in specs(node).items():
        if spec.group:
            found.setdefault(spec.group, []).append(name)
    return {group: tuple(names) for group, names in found.items()}


def resolve(node: str, applied: Mapping[str, Any], requested: Mapping[str, Any],
            changed: Iterable[str] = ()) -> tuple[dict[str, ParamValue], dict[str, str]]:
    """
    Return the set to apply and the pending groups ``{group: reason}`` after a set.

    Parameters
    ----------
    node : str
        Node name of the table.
    applied : mapping
        The complete set in use (valid).
    requested : mapping
        The complete set the parameters hold with this set (what ``ros2 param get`` shows).
    changed : iterable of str
        The names this set changes (checked on their own; named by a cross-check's error).

    Raises
    ------
    ParameterError
        A changed value is invalid on its own, or the set is inconsistent with every group
        that differs from the applied one held at its applied values.

    """
    table = specs(node)
    changed = [name for name in changed if name in table]
    for name in changed:
        table[name].check(requested[name])
    members = groups(node)
    differing = [g for g, names in members.items()
                 if any(requested[n] != applied[n] for n in names)]
    held = dict(requested)
    for group in differing:
        held.update({name: applied[name] for name in members[group]})
    result = validate(node, held, changed)
    pending: dict[str, str] = {}
    for group in differing:
        trial = dict(result, **{name: requested[name] for name in members[group]})
        try:
            result = validate(node, trial, changed)
        except ValueError as error:
            pending[group] = getattr(error, 'reason', str(error))
    return result, pending
