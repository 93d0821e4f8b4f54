"""
A PI GCS 2 controller on TCP (loopback), backed by the real-time simulated stage.

It speaks the subset of GCS that ``pipython`` and the ``pi_gcs`` driver use: ``*IDN?``,
``CSV?``, ``SAI?``, ``ERR?``, ``PUN?``, ``POS?``, ``TMN?``, ``TMX?``, ``SVO``/``SVO?``,
``SVA``/``SVA?``, ``VOL?``, ``VMI?``, ``VMA?`` and ``TAV?``. Framing as GCS: one command per
line; a multi-line answer ends every line but the last with a space before the line feed.
Errors as GCS: an unknown command (2), axis (15), analog input (14) or a value out of range
(17) sets the error code that ``ERR?`` returns and clears; a query that fails answers an empty
line. Faults for tests: :meth:`GcsServer.drop_connections` (the controller hangs up),
:meth:`GcsServer.inject_error` (the next ``ERR?`` reports a device error).

Units: position in micrometres (``PUN?`` = ``UM``); the force sensor on analog input 1 reads
``u = force_sensitivity * F + force_offset_volts`` (V).
"""

from __future__ import annotations

from dataclasses import dataclass
import socket
import socketserver
import threading
import time

from piezo_sim.emulator.realtime import RealTimePlant

E_UNKNOWN_COMMAND = 2
E_SERVO_ON = 5
E_INVALID_ANALOG_INPUT = 14
E_INVALID_AXIS = 15
E_OUT_OF_RANGE = 17


@dataclass
class GcsDevice:
    """What the emulated controller reports about itself (see the module docstring)."""

    axis: str = '1'
    channel: int = 1
    unit: str = 'UM'
    voltage_min: float = -20.0
    voltage_max: float = 120.0
    travel_min: float = 0.0         # um
    travel_max: float = 420.0       # um
    force_channel: int = 1
    force_sensitivity: float = 10.0   # V/N
    force_offset_volts: float = 0.0   # V
    identification: str = ('(c)2026 Physik Instrumente (PI) GmbH & Co. KG, E-727 '
                           '(piezo_sim emulator), 0000000001, 0.1.0')


class GcsServer(socketserver.ThreadingTCPServer):
    """
    The emulated controller; ``serve_forever`` in a thread, ``port`` after binding.

    Parameters
    ----------
    plant : RealTimePlant
        The stage the controller drives and reads.
    device : GcsDevice
        Identification, units and limits.
    host, port : str, int
        Address to listen on; port 0 picks a free one.

    """

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, plant: RealTimePlant, device: GcsDevice, host: str = '127.0.0.1',
                 port: int = 0) -> None:
        super().__init__((host, port), _Handler)
        self.plant = plant
        self.device = device
        self.port = self.server_address[1]
        self.lock = threading.Lock()
        self.error = 0
        self.servo = True  # a controller starts in closed loop
        self.commands = 0
        self.voltages: list[tuple[float, float]] = []  # (monotonic s, V) of every SVA applied
        self.errors: list[tuple[float, int]] = []  # (monotonic s, code) of every ERR? != 0
        self._clients: set[socket.socket] = set()
        self._thread: threading.Thread | None = None

    def start(self) -> GcsServer:
        """Serve from a background thread; return self."""
        self._thread = threading.Thread(target=self.serve_forever, name='gcs-server',
                                        daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop serving and hang up every client."""
        self.shutdown()
        self.drop_connections()
        self.server_close()

    def drop_connections(self) -> None:
        """Fault: hang up on every connected client (the listening socket stays)."""
        with self.lock:
            clients, self._clients = set(self._clients), set()
        for client in clients:
            try:
                client.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            client.close()

    def inject_error(self, code: int) -> None:
        """Fault: the next ``ERR?`` reports ``code`` (a device error reply)."""
        with self.lock:
            self.error = code

    def _set_error(self, code: int) -> None:
        with self.lock:
            if not self.error:
                self.error = code

    # -- commands ------------------------------------------------------------------------
    def execute(self, line: str) -> str | None:
        """Return the answer to one command line (None for a set command)."""
        self.commands += 1
        words = line.split()
        if not words:
            return None
        command, args = words[0].upper(), words[1:]
        handler = getattr(self, '_q_' + command[:-1].lstrip('*') if command.endswith('?')
                          else '_c_' + command, None)
        if handler is None:
            self._set_error(E_UNKNOWN_COMMAND)
            return '' if command.endswith('?') else None
        return handler(args)

    def _axes(self, args: list[str]) -> list[str] | None:
        axes = args or [self.device.axis]
        if any(a != self.device.axis for a in axes):
            self._set_error(E_INVALID_AXIS)
            return None
        return axes

    def _per_axis(self, args: list[str], value: object) -> str:
        axes = self._axes(args)
        return '' if axes is None else ' \n'.join(f'{a}={value}' for a in axes)

    def _per_channel(self, args: list[str], valid: int, value: object, code: int) -> str:
        channels = args or [str(valid)]
        if channels != [str(valid)]:
            self._set_error(code)
            return ''
        return f'{valid}={value}'

    def _q_IDN(self, args: list[str]) -> str:
        return self.device.identification

    def _q_CSV(self, args: list[str]) -> str:
        return '2.0'

    def _q_SAI(self, args: list[str]) -> str:
        return self.device.axis

    def _q_ERR(self, args: list[str]) -> str:
        with self.lock:
            code, self.error = self.error, 0
            if code:
                self.errors.append((time.monotonic(), code))
        return str(code)

    def _q_PUN(self, args: list[str]) -> str:
        return self._per_axis(args, self.device.unit)

    def _q_POS(self, args: list[str]) -> str:
        return self._per_axis(args, f'{self.plant.sample().measured_position * 1e6:.9f}')

    def _q_TMN(self, args: list[str]) -> str:
        return self._per_axis(args, f'{self.device.travel_min:g}')

    def _q_TMX(self, args: list[str]) -> str:
        return self._per_axis(args, f'{self.device.travel_max:g}')

    def _q_SVO(self, args: list[str]) -> str:
        return self._per_axis(args, int(self.servo))

    def _q_SVA(self, args: list[str]) -> str:
        return self._per_axis(args, f'{self.plant.voltage:.6f}')

    def _q_VOL(self, args: list[str]) -> str:
        return self._per_channel(args, self.device.channel, f'{self.plant.voltage:.6f}',
                                 E_INVALID_AXIS)

    def _q_VMI(self, args: list[str]) -> str:
        return self._per_channel(args, self.device.channel, f'{self.device.voltage_min:g}',
                                 E_INVALID_AXIS)

    def _q_VMA(self, args: list[str]) -> str:
        return self._per_channel(args, self.device.channel, f'{self.device.voltage_max:g}',
                                 E_INVALID_AXIS)

    def _q_TAV(self, args: list[str]) -> str:
        dev = self.device
        volts = dev.force_sensitivity * self.plant.sample().force + dev.force_offset_volts
        return self._per_channel(args, dev.force_channel, f'{volts:.9f}',
                                 E_INVALID_ANALOG_INPUT)

    def _pairs(self, args: list[str]) -> list[tuple[str, float]] | None:
        if not args or len(args) % 2:
            self._set_error(1)  # parameter syntax error
            return None
        try:
            pairs = [(args[i], float(args[i + 1])) for i in range(0, len(args), 2)]
        except ValueError:
            self._set_error(1)
            return None
        return pairs if self._axes([a for a, _ in pairs]) is not None else None

    def _c_SVO(self, args: list[str]) -> None:
        pairs = self._pairs(args)
        if pairs is not None:
            self.servo = bool(pairs[-1][1])

    def _c_SVA(self, args: list[str]) -> None:
        pairs = self._pairs(args)
        if pairs is None:
            return
        value = pairs[-1][1]
        if self.servo:
            self._set_error(E_SERVO_ON)
        elif not self.device.voltage_min <= value <= self.device.voltage_max:
            self._set_error(E_OUT_OF_RANGE)
        else:
            self.plant.set_voltage(value)
            self.voltages.append((time.monotonic(), value))


class _Handler(socketserver.StreamRequestHandler):
    def handle(self) -> None:
        server: GcsServer = self.server  # type: ignore[assignment]
        self.connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        with server.lock:
            server._clients.add(self.connection)
        try:
            for raw in self.rfile:
                line = raw.decode('cp1252', errors='replace').strip()
                if not line or ord(line[0]) < 32:
                    continue  # single-character commands (#24 stop, #5 ...) are not emulated
                answer = server.execute(line)
                if answer is not None:
                    self.wfile.write((answer + '\n').encode('cp1252'))
        except OSError:
            pass
        finally:
            with server.lock:
                server._clients.discard(self.connection)
