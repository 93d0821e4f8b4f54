"""
The simulated stage advancing with the wall clock (zero-order hold between commands).

Every access first integrates the plant up to the current time with the voltage held since
the last command, so a command takes effect at the instant it arrives, up to one plant
period. A background thread keeps the plant current between accesses. When the machine
cannot keep up, at most ``max_catch_up`` seconds are integrated per access and the rest of
the lag is dropped (counted in ``lag_dropped``): simulated time then runs slower than wall
time, never in bursts.
"""

from __future__ import annotations

from collections.abc import Callable
import threading
import time

from piezo_sim.plant.config import PlantConfig
from piezo_sim.plant.simulator import PiezoPlant, PlantSample


class RealTimePlant:
    """
    A :class:`PiezoPlant` in real time, safe to share between threads.

    Parameters
    ----------
    config : PlantConfig
        The stage; its ``period`` is the integration step (s).
    clock : callable, optional
        Monotonic time (s); ``time.monotonic`` by default.
    max_catch_up : float, optional
        Most simulated time (s) integrated in one access.

    """

    def __init__(self, config: PlantConfig, clock: Callable[[], float] = time.monotonic,
                 max_catch_up: float = 0.05) -> None:
        self.plant = PiezoPlant(config)
        self.config = config
        self._clock = clock
        self._lock = threading.RLock()
        self._start = clock()
        self._voltage = config.initial_voltage
        self._max_steps = max(1, int(max_catch_up / config.period))
        self.lag_dropped = 0.0  # s of wall time not simulated
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def _advance(self) -> None:
        due = int((self._clock() - self._start) / self.config.period) - self.plant.steps
        if due > self._max_steps:
            self._start += (due - self._max_steps) * self.config.period
            self.lag_dropped += (due - self._max_steps) * self.config.period
            due = self._max_steps
        for _ in range(due):
            self.plant.step(self._voltage)

    def set_voltage(self, voltage: float) -> float:
        """Hold ``voltage`` (V, clipped to the amplifier) from now on; return the value held."""
        with self._lock:
            self._advance()
            self._voltage = min(max(voltage, self.config.voltage_min), self.config.voltage_max)
            return self._voltage

    @property
    def voltage(self) -> float:
        """Return the voltage held now (V)."""
        return self._voltage

    def sample(self) -> PlantSample:
        """Return the sensors and ground truth now."""
        with self._lock:
            self._advance()
            return self.plant.sample()

    def start(self, interval: float = 0.001) -> None:
        """Keep the plant current from a background thread every ``interval`` (s)."""
        def run() -> None:
            while not self._stop.wait(interval):
                with self._lock:
                    self._advance()
        self._thread = threading.Thread(target=run, name='realtime-plant', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the background thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
