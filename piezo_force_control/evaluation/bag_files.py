"""
Bags as storage: the typestore, closed or not, topics and counts, metadata, salvage.

No :class:`~piezo_force_control.evaluation.trace.Trace` here: :mod:`.bag` builds on these to
read and write the control loop's runs. ROS-free (``rosbags``, ``mcap``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


class BagError(ValueError):
    """A bag cannot be read as a run of the system (the message says why)."""


def typestore() -> Any:
    """Return the rosbags typestore of ROS 2 Jazzy."""
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


def _mcap_file(path: Path) -> Path:
    if path.is_file():
        return path
    files = sorted(path.glob('*.mcap'))
    if not files:
        raise BagError(f'{path}: no .mcap file to salvage')
    return files[0]


def salvage(source: str | os.PathLike, destination: str | os.PathLike,
            storage: str = 'mcap') -> int:
    """
    Rewrite the readable part of an unclosed MCAP bag (recorder killed) as a closed bag.

    The ``mcap`` stream reader reads the file from the start up to the first incomplete
    record; every complete chunk's messages are kept (``bag_recorder`` closes a chunk every
    ``flush_period``). Types come from the schema records, definitions and hashes from the
    ROS 2 Jazzy typestore.

    Parameters
    ----------
    source : path-like
        The bag folder or its ``.mcap`` file.
    destination : path-like
        New bag folder.
    storage : str
        Storage of the new bag: ``mcap`` or ``sqlite3``.

    Returns
    -------
    int
        Number of messages recovered.

    """
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader
    from mcap.records import Channel, Message, Schema
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugins = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
    store = typestore()
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    messages: list[tuple[int, int, bytes]] = []
    with open(_mcap_file(Path(source)), 'rb') as stream:
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    channels[record.id] = (record.topic, schemas.get(record.schema_id, ''))
                elif isinstance(record, Message):
                    messages.append((record.log_time, record.channel_id, record.data))
        except (McapError, EOFError, ValueError):
            pass  # the end of what the killed recorder had flushed
    writer = Writer(Path(destination), version=9, storage_plugin=plugins[storage])
    writer.open()
    connections: dict[int, Any] = {}
    try:
        for channel_id, (topic, msgtype) in channels.items():
            if msgtype in store.fielddefs:
                connections[channel_id] = writer.add_connection(topic, msgtype, typestore=store)
        messages.sort(key=lambda m: m[0])
        count = 0
        for log_time, channel_id, data in messages:
            if channel_id in connections:
                writer.write(connections[channel_id], log_time, data)
                count += 1
    finally:
        writer.close()
    return count


def custom_data(path: str | os.PathLike) -> dict[str, str]:
    """Return the ``custom_data`` of a bag's metadata.yaml (empty if none)."""
    import yaml
    try:
        with open(Path(path) / 'metadata.yaml', encoding='utf-8') as stream:
            info = (yaml.safe_load(stream) or {}).get('rosbag2_bagfile_information', {})
    except OSError:
        return {}
    return {str(k): str(v) for k, v in (info.get('custom_data') or {}).items()}


def is_closed_bag(path: str | os.PathLike) -> bool:
    """Return True when ``path`` is a bag folder with its metadata.yaml (a closed bag)."""
    return (Path(path) / 'metadata.yaml').is_file()


def bag_topics(path: str | os.PathLike) -> dict[str, int]:
    """Return ``{topic: message count}`` of a closed bag."""
    from rosbags.highlevel import AnyReader
    with AnyReader([Path(path)], default_typestore=typestore()) as reader:
        counts: dict[str, int] = {}
        for connection in reader.connections:
            counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
        return counts
