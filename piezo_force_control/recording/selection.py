"""The recorded topics: entries of parameter ``topics`` resolved to names, types and rules."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import importlib
from typing import Any

from piezo_force_control.messages import topics
from piezo_force_control.recording import stamping


@dataclass
class RecordedTopic:
    """
    One recorded topic.

    Attributes
    ----------
    name : str
        Fully resolved topic name.
    type : str
        Message type, ``package/msg/Type``.
    msg_class : type
        Python message class (for the subscription).
    latched : bool
        Whether it is a latched system topic (transient local, depth 1).
    system : Topic or None
        The system topic of :mod:`piezo_force_control.messages.topics`, None for a user topic.
    rule : str
        Stamp rule, :data:`~.stamping.OWN` or :data:`~.stamping.BEFORE`.

    """

    name: str
    type: str
    msg_class: Any
    latched: bool
    system: topics.Topic | None
    rule: str = stamping.BEFORE


def topic_spec(entry: str) -> tuple[str, str, topics.Topic | None]:
    """
    Return ``(name, type, system topic or None)`` of an entry of parameter ``topics``.

    An entry is a topic of :func:`piezo_force_control.messages.topics.recorded` by name (``force``,
    ``/clock``), or ``name:package/msg/Type`` for any other topic (reliable, volatile).
    """
    name, _, msgtype = entry.partition(':')
    if not msgtype:
        for topic in topics.recorded():
            if topic.name.lstrip('/') == name.lstrip('/'):
                return name if name.startswith('/') else topic.name, topic.type, topic
        known = ', '.join(topic.name for topic in topics.recorded())
        raise ValueError(f"topics entry {entry!r} is not a system topic ({known}); write "
                         "'name:package/msg/Type' for another one")
    return name, msgtype, None


def message_class(msgtype: str) -> Any:
    """Return the Python message class of ``package/msg/Type``."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def select(entries: Sequence[str], resolve: Callable[[str], str],
           load: Callable[[str], Any] = message_class) -> tuple[list[RecordedTopic], int | None]:
    """
    Resolve the entries of parameter ``topics``; return the topics and the reference's index.

    Parameters
    ----------
    entries : sequence of str
        Entries as :func:`topic_spec` reads them; a name given twice is recorded once.
    resolve : callable
        Relative name -> fully resolved name (the node's ``resolve_topic_name``).
    load : callable
        Message type -> message class.

    Returns
    -------
    list of RecordedTopic
        The topics, each with its stamp rule (:func:`~.stamping.rule`).
    int or None
        Index of the time reference (:func:`~.stamping.reference`), None without one.

    """
    recorded: list[RecordedTopic] = []
    for entry in entries:
        name, msgtype, system = topic_spec(entry)
        resolved = resolve(name)
        if all(t.name != resolved for t in recorded):
            recorded.append(RecordedTopic(resolved, msgtype, load(msgtype),
                                          bool(system and system.latched), system))
    systems = [topic.system for topic in recorded]
    for topic in recorded:
        topic.rule = stamping.rule(topic.system)
    return recorded, stamping.reference(systems)
