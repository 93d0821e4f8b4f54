"""
Which node has which parameter table: the control side's nodes, and those extensions register.

:data:`NODES` is filled on first use (:func:`nodes`): first the tables that extensions
registered (:mod:`piezo_force_control.extensions`; the simulator's ``plant_sim``), then the
control side's own, in the order of docs/parameters.md. The ``force_controller`` table takes
the registered control laws' rows and names (:mod:`piezo_force_control.laws.registry`), so a
law registered or removed rebuilds it (:func:`refresh`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from piezo_force_control import extensions
from piezo_force_control.params import device_tables, tables
from piezo_force_control.params.spec import (NODE_BRIDGE, NODE_CONTROLLER, NODE_EXCITE,
                                             NODE_OBSERVER, NODE_RECORDER, ParamSpec,
                                             ParamValue)

Check = Callable[[Mapping[str, Any]], None]
"""A node's own cross-check of a complete value set; raises ``ParameterError``."""

NODES: dict[str, tuple[ParamSpec, ...]] = {}
"""Every node's parameter table by node name (filled on first use, see :func:`nodes`)."""

_REGISTERED: dict[str, tuple[Callable[[], tuple[ParamSpec, ...]], Check | None]] = {}
_built_for_laws: int | None = None  # laws.registry.generation() the tables were built for


def register_node(node: str, build: Callable[[], tuple[ParamSpec, ...]],
                  check: Check | None = None) -> None:
    """
    Add (or replace) the parameter table of a node that the control side does not know.

    Parameters
    ----------
    node : str
        Node name, e.g. ``plant_sim``.
    build : callable
        Returns the node's table; called when the tables are (re)built.
    check : callable, optional
        Cross-check of a complete value set of the node, run after the generic ones
        (:func:`~piezo_force_control.params.checks.cross_check`).

    """
    _REGISTERED[node] = (build, check)
    NODES.clear()  # rebuilt with the new table on the next use


def unregister_node(node: str) -> None:
    """Remove a table that :func:`register_node` added (unknown names are ignored)."""
    if _REGISTERED.pop(node, None) is not None:
        NODES.clear()


def _build_nodes() -> None:
    global _built_for_laws
    from piezo_force_control.laws import registry as laws  # its laws import this package
    extensions.load()
    built = {node: build() for node, (build, _) in _REGISTERED.items()}
    built[NODE_OBSERVER] = tables.shared() + tables.observer() + tables.REALTIME
    built[NODE_RECORDER] = device_tables.recorder_specs()
    built[NODE_CONTROLLER] = (tables.shared() + tables.AMPLIFIER
                              + tables.controller_specs(laws.MODES, laws.specs())
                              + tables.hysteresis_specs('Identified (compensation)')
                              + tables.REALTIME)
    built[NODE_BRIDGE] = device_tables.BRIDGE + tables.REALTIME
    built[NODE_EXCITE] = (tuple(s for s in tables.shared() if not s.name.startswith('model.'))
                          + tables.AMPLIFIER + device_tables.EXCITE)
    for node, table in built.items():
        names = [spec.name for spec in table]
        twice = sorted({name for name in names if names.count(name) > 1})
        if twice:
            raise ValueError(f'the table of {node} declares {", ".join(twice)} more than once')
    NODES.update(built)
    _built_for_laws = laws.generation()


def nodes() -> dict[str, tuple[ParamSpec, ...]]:
    """Return :data:`NODES`, built first if needed (also after a law was added or removed)."""
    from piezo_force_control.laws import registry as laws
    if not NODES or laws.generation() != _built_for_laws:
        NODES.clear()
        _build_nodes()
    return NODES


def node_check(node: str) -> Check | None:
    """Return the own cross-check a registered node brought, if any."""
    nodes()
    entry = _REGISTERED.get(node)
    return None if entry is None else entry[1]


def specs(node: str) -> dict[str, ParamSpec]:
    """Return the parameter table of ``node`` by name."""
    table = nodes()
    try:
        return {spec.name: spec for spec in table[node]}
    except KeyError:
        raise KeyError(f'no parameter table for node {node!r}; known: {", ".join(table)}')


def defaults(node: str) -> dict[str, ParamValue]:
    """Return ``{name: default}`` for ``node``."""
    return {name: spec.default for name, spec in specs(node).items()}
