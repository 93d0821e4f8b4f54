"""
Extension point: packages that add parameter tables or topics to the system (a simulator).

The control side is hardware-agnostic: it declares its own nodes' parameters and topics
only. A package that brings more (the simulator: the simulated plant's parameters and its
``sim/*`` ground-truth topics) registers them with
:func:`piezo_force_control.params.register_node` and
:func:`piezo_force_control.messages.topics.register` from a function without arguments, named by an
entry point of group :data:`GROUP` in its ``setup.py``. :func:`load` calls every such function
once, on the first use of a parameter table or of the topic list, so params loading, validation,
the docs generator and the recorder cover the extension's parameters and topics without importing
it by name.
"""

from __future__ import annotations

from importlib import metadata

GROUP = 'piezo_force_control.extensions'
"""Entry-point group of the registration functions."""

_loaded = False


def load() -> None:
    """Call every registration function of group :data:`GROUP` (once per process)."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for entry in metadata.entry_points(group=GROUP):
        entry.load()()
