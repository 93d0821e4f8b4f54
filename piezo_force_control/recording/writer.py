"""The recorder's writer thread: stamps, orders, writes and flushes the messages (ROS-free)."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
import threading
import time
from typing import Any

from piezo_force_control.recording.selection import RecordedTopic
from piezo_force_control.recording.stamping import References
from piezo_force_control.recording.storage import BagStorage

HOLD_TIMEOUT = 0.1
"""Wall time (s) after which a message still waiting for a later reference is written."""
WRITE_PERIOD = 0.02
"""Wall time (s) between two batches of the writer thread."""


class BagWriterThread(threading.Thread):
    """
    The thread that owns the bag: stamps, orders, writes and flushes.

    The executor thread appends ``(source_ns, topic index, bytes, stamp_ns or None)`` to
    :attr:`inbox` (and the publishers' offered QoS of a topic to :attr:`offered` before its
    first message); this thread takes them every :data:`WRITE_PERIOD`, stamps those without
    a stamp by :meth:`References.stamp_before`, writes them in (stamp, publication) order,
    and every ``flush_period`` flushes the bag (:meth:`BagStorage.flush`). A message without
    a stamp is held until a later reference has arrived (its stamp is then certain) or for
    :data:`HOLD_TIMEOUT`.

    Parameters
    ----------
    bag : BagStorage
        The bag, not yet open (this thread opens it).
    recorded : sequence of RecordedTopic
        The topics, by index.
    references : References
        The time references, appended by the executor thread.
    flush_period : float
        Wall time (s) between two flushes; 0: only at close.

    """

    def __init__(self, bag: BagStorage, recorded: Sequence[RecordedTopic],
                 references: References, flush_period: float) -> None:
        super().__init__(name='bag_writer', daemon=True)
        self.bag = bag
        self.topics = list(recorded)
        self.references = references
        self.flush_period = flush_period
        self.inbox: deque[tuple[int, int, bytes, int | None]] = deque()
        self.offered: dict[int, list[Any]] = {}
        self.counts = [0] * len(self.topics)
        self.error: BaseException | None = None
        self.opened = threading.Event()
        self._connections: dict[int, Any] = {}
        self._pending: list[tuple[int, int, bytes, int | None, float]] = []
        self._stop_event = threading.Event()
        self._last_flush = time.monotonic()

    def stop(self) -> None:
        """Ask the thread to write everything, close the bag and end."""
        self._stop_event.set()

    def run(self) -> None:
        """Open the bag, write batches until stopped, then the rest, then close the bag."""
        try:
            self.bag.open()  # here: sqlite3 objects belong to the thread that made them
        except BaseException as error:
            self.error = error
            self.opened.set()
            return
        self.opened.set()
        try:
            while not self._stop_event.wait(WRITE_PERIOD):
                self._batch(final=False)
                if self.flush_period > 0.0 and \
                        time.monotonic() - self._last_flush >= self.flush_period:
                    self.flush()
            self._batch(final=True)
            self.bag.close()
        except BaseException as error:  # reported by the node, which then stops
            self.error = error

    def _batch(self, final: bool) -> None:
        inbox, pending, now = self.inbox, self._pending, time.monotonic()
        while inbox:
            pending.append(inbox.popleft() + (now,))
        if not pending:
            return
        refs = self.references
        if final:
            ready, self._pending = pending, []
        else:
            newest = refs.source[-1] if len(refs) else -1
            ready, self._pending = [], []
            for item in pending:
                if item[3] is not None or item[0] < newest or now - item[4] > HOLD_TIMEOUT:
                    ready.append(item)
                else:
                    self._pending.append(item)
        stamp_before = refs.stamp_before
        rows = [(stamp_before(source) if stamp is None else stamp, source, index, data)
                for source, index, data, stamp, _ in ready]
        rows.sort(key=lambda row: (row[0], row[1]))
        write, counts, connections = self.bag.write, self.counts, self._connections
        for stamp, _, index, data in rows:
            connection = connections.get(index)
            if connection is None:
                connection = self._connect(index)
            write(connection, stamp, data)
            counts[index] += 1

    def _connect(self, index: int) -> Any:
        topic = self.topics[index]
        connection = self.bag.add_connection(topic.name, topic.type, self.offered.get(index, []))
        self._connections[index] = connection
        return connection

    def flush(self) -> None:
        """Put what is written so far on disk (:meth:`BagStorage.flush`)."""
        self._last_flush = time.monotonic()
        self.bag.flush()
