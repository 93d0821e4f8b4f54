"""
The rosbag2 bag as the recorder uses it: one adapter around the ``rosbags`` ``Writer``.

Open, add a connection (message definition and rihs01 hash from a typestore, offered QoS),
write, flush, set custom metadata, close. Everything but :meth:`BagStorage.flush` and the
chunks' zstd level is public rosbags API. rosbags has no public flush: its writer keeps the
current MCAP chunk in memory until close (sqlite3: one transaction until close), so a killed
recorder would lose the whole run. :meth:`BagStorage.flush` therefore uses rosbags' storage
writers' internals, named here and nowhere else; ``test/test_recording.py`` (``test_flush_*``)
fails if they change. Nor does rosbags take a zstd level: :meth:`BagStorage.open` sets its MCAP
writer's ``compressor`` (``test_a_higher_zstd_level_*`` fails if that changes).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
import sys
from typing import Any

from piezo_force_control.params.device_tables import ZSTD_LEVEL, ZSTD_LEVELS
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import get_typestore, Stores

if sys.version_info >= (3, 14):  # the zstd that rosbags compresses with, chosen as it does
    from compression import zstd  # pragma: no cover - Jazzy runs 3.12
else:
    from backports import zstd

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
"""Storage plugins by the name of parameter ``storage``."""

COMPRESSIONS = ('zstd', 'none')
"""Values of parameter ``compression``: MCAP chunks compressed with zstd, or stored as they are."""


class BagStorage:
    """
    A new rosbag2 bag (version 9, ROS 2 Jazzy typestore) written by one thread.

    Parameters
    ----------
    path : path-like
        The bag folder (must not exist; created by :meth:`open`).
    storage : str
        A key of :data:`STORAGES`.
    compression : str
        One of :data:`COMPRESSIONS`: ``zstd`` compresses each MCAP chunk (the MCAP file's own
        chunk compression, as rosbag2's zstd storage presets write it; the bag's metadata
        then names no rosbag2 compression, and every MCAP reader decompresses the chunks).
        sqlite3 bags are never compressed.
    level : int
        zstd level of the chunks, in ``ZSTD_LEVELS`` (rosbags' own is 3).

    Notes
    -----
    :meth:`open` and everything after it must run in one thread (sqlite3 objects belong to
    the thread that made them); :meth:`set_custom_data` may be called from any thread
    before :meth:`close` (it sets one dict item).

    """

    def __init__(self, path: str | os.PathLike, storage: str = 'mcap',
                 compression: str = 'zstd', level: int = ZSTD_LEVEL) -> None:
        if storage not in STORAGES:
            raise ValueError(f'storage = {storage!r} must be one of {", ".join(STORAGES)}')
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression = {compression!r} must be one of '
                             f'{", ".join(COMPRESSIONS)}')
        self.path = Path(path)
        self.storage = storage
        self.compression = compression if storage == 'mcap' else 'none'
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        if level not in range(ZSTD_LEVELS[0], ZSTD_LEVELS[1] + 1):
            raise ValueError(f'compression_level = {level!r} must be an integer in '
                             f'{ZSTD_LEVELS[0]}..{ZSTD_LEVELS[1]}')
        self.level = level
        self._writer = Writer(self.path, version=9, storage_plugin=STORAGES[storage])
        if self.compression == 'zstd':
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._custom: dict[str, str] = {}

    def knows(self, msgtype: str) -> bool:
        """Return whether the typestore has ``package/msg/Type`` (its definition and hash)."""
        return msgtype in self.typestore.fielddefs

    def open(self) -> None:
        """Create the bag folder and its storage file."""
        self._writer.open()
        storage = self._writer.storage
        if self.compression == 'zstd' and isinstance(storage, McapWriter):
            storage.compressor = functools.partial(zstd.compress, level=self.level)

    def add_connection(self, topic: str, msgtype: str, offered: list[Any]) -> Any:
        """
        Add a topic; return its connection for :meth:`write`.

        ``offered`` are the publishers' QoS as rosbags ``Qos`` (:mod:`.qos`); empty: none
        known (rosbag2 then stores none either).
        """
        return self._writer.add_connection(topic, msgtype, typestore=self.typestore,
                                           offered_qos_profiles=offered)

    def write(self, connection: Any, stamp_ns: int, data: bytes) -> None:
        """Write one serialized (CDR) message logged at ``stamp_ns`` (ns)."""
        self._writer.write(connection, stamp_ns, data)

    def set_custom_data(self, key: str, value: str, replace: bool = True) -> None:
        """Set a custom metadata item; with ``replace=False`` keep one already set."""
        if replace or key not in self._custom:
            self._custom[key] = value
            self._writer.set_custom_data(key, value)

    def custom_data(self) -> dict[str, str]:
        """Return the custom metadata set so far."""
        return dict(self._custom)

    def flush(self) -> None:
        """
        Put what is written so far on disk: MCAP: close the chunk and flush; sqlite3: commit.

        Private rosbags API (no public one exists, module docstring): ``Writer.storage`` (the
        storage writer, None when not open: nothing to do), the storage writer classes
        ``McapWriter`` and ``Sqlite3Writer``, ``McapWriter.chunk.msgs`` (the open chunk's
        messages), ``McapWriter.close_chunk()``, ``McapWriter.bio`` (the file) and
        ``Sqlite3Writer.conn`` (the sqlite3 connection).
        """
        storage = self._writer.storage
        if isinstance(storage, McapWriter):
            if storage.chunk.msgs:
                storage.close_chunk()
            storage.bio.flush()
        elif isinstance(storage, Sqlite3Writer):
            storage.conn.commit()

    def close(self) -> None:
        """Write the summary (MCAP) and metadata.yaml; the bag is then complete."""
        self._writer.close()
