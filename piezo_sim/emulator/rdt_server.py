"""
An ATI Net F/T-compatible RDT streamer on UDP (loopback), backed by the real-time stage.

On a start request (:func:`piezo_force_control.hardware.rdt.request`) it streams one record
per ``1 / rate`` seconds to the requester, the contact force in counts on the configured
axis; a stop request ends the stream. Faults for tests, each for the next ``n`` packets:
:meth:`RdtServer.malformed` (truncated packets), :meth:`RdtServer.out_of_order` (each packet
sent after its successor), :meth:`RdtServer.bad_status` (a non-zero status word) and
:meth:`RdtServer.pause` (nothing sent for a while: late packets, a stale stream).
"""

from __future__ import annotations

import socket
import threading
import time

from piezo_force_control.hardware import rdt
from piezo_sim.emulator.realtime import RealTimePlant


class RdtServer:
    """
    The emulated sensor.

    Parameters
    ----------
    plant : RealTimePlant
        The stage whose contact force is measured.
    host, port : str, int
        Address to listen on; port 0 picks a free one.
    rate : float
        Records per second (Net F/T: up to 7000).
    counts_per_force : float
        Calibration (counts/N).
    axis : str
        Component (x, y, z) that carries the force.

    """

    def __init__(self, plant: RealTimePlant, host: str = '127.0.0.1', port: int = 0,
                 rate: float = 2000.0, counts_per_force: float = 1e6, axis: str = 'z') -> None:
        self.plant = plant
        self.rate = rate
        self.counts_per_force = counts_per_force
        self.index = rdt.AXES[axis]
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.bind((host, port))
        self.socket.settimeout(0.05)
        self.port = self.socket.getsockname()[1]
        self.sent = 0
        self._client: tuple[str, int] | None = None
        self._faults = {'malformed': 0, 'out_of_order': 0, 'status': 0}
        self._pause_until = 0.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def start(self) -> RdtServer:
        """Listen for requests and stream from background threads; return self."""
        for target, name in ((self._listen, 'rdt-listen'), (self._stream, 'rdt-stream')):
            thread = threading.Thread(target=target, name=name, daemon=True)
            thread.start()
            self._threads.append(thread)
        return self

    def close(self) -> None:
        """Stop streaming and close the socket."""
        self._stop.set()
        for thread in self._threads:
            thread.join()
        self.socket.close()

    def malformed(self, n: int = 1) -> None:
        """Fault: the next ``n`` packets are truncated."""
        with self._lock:
            self._faults['malformed'] += n

    def out_of_order(self, n: int = 1) -> None:
        """Fault: the next ``n`` packets are each sent after the one that follows it."""
        with self._lock:
            self._faults['out_of_order'] += n

    def bad_status(self, n: int = 1) -> None:
        """Fault: the next ``n`` packets carry a non-zero status word."""
        with self._lock:
            self._faults['status'] += n

    def pause(self, seconds: float) -> None:
        """Fault: send nothing for ``seconds`` (the stream goes stale, then resumes)."""
        with self._lock:
            self._pause_until = time.monotonic() + seconds

    def _listen(self) -> None:
        while not self._stop.is_set():
            try:
                packet, address = self.socket.recvfrom(64)
            except (socket.timeout, OSError):
                continue
            try:
                command, _ = rdt.parse_request(packet)
            except ValueError:
                continue
            with self._lock:
                self._client = address if command == rdt.CMD_START else None

    def _take(self, name: str) -> bool:
        with self._lock:
            if self._faults[name] > 0:
                self._faults[name] -= 1
                return True
            return False

    def _stream(self) -> None:
        period = 1.0 / self.rate
        deadline = time.monotonic()
        sequence = 0
        held: bytes | None = None
        while not self._stop.is_set():
            deadline += period
            delay = deadline - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
            else:
                deadline = time.monotonic()
            with self._lock:
                client, paused = self._client, time.monotonic() < self._pause_until
            if client is None or paused:
                continue
            sequence = (sequence + 1) & 0xFFFFFFFF
            counts = [0] * 6
            counts[self.index] = int(round(self.plant.sample().force * self.counts_per_force))
            status = 0x80000000 if self._take('status') else 0  # one fault per packet
            packet = rdt.encode(rdt.Record(sequence, sequence, status, tuple(counts)))
            if not status and self._take('malformed'):
                packet = packet[:20]
            elif not status and held is None and self._take('out_of_order'):
                held = packet
                continue
            self._send(packet, client)
            if held is not None:
                self._send(held, client)
                held = None

    def _send(self, packet: bytes, client: tuple[str, int]) -> None:
        try:
            self.socket.sendto(packet, client)
            self.sent += 1
        except OSError:
            pass
