"""
One step of the stage bridge: read the sensors, apply the gated voltage, handle faults.

ROS-free: the ``stage_bridge`` node calls :meth:`StageBridge.step` once per period and
publishes the sample it returns. Faults:

* device error reply (:class:`DeviceError`): counted with its text, the safe voltage is
  commanded and the command voided (only a command answering a later sample applies);
* stale force stream (:class:`~piezo_force_control.hardware.netft.StaleForce`): no sample this
  step (nothing is published), the gate still decides the voltage;
* broken connection (:class:`ConnectionLost`): reconnect up to ``reconnect_attempts`` times,
  ``reconnect_period`` apart (the driver re-reads the device limits and commands the safe
  voltage on open); after the last failure :meth:`step` raises and the node exits.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import time
from typing import Any

from piezo_force_control.hardware.driver import (ConnectError, ConnectionLost, DeviceError,
                                                 DriverError, Sample, StageDriver)
from piezo_force_control.hardware.netft import StaleForce
from piezo_force_control.loop.delayed_command import command_gate
from piezo_force_control.loop.protocol import Decision


class StageBridge:
    """
    A driver behind the command gate, with fault counters.

    Parameters
    ----------
    driver : StageDriver
        An opened driver.
    values : Mapping
        ``safe_voltage`` (V), ``command_timeout`` (s), ``transport_delay`` (periods: the
        command gate, :func:`~piezo_force_control.loop.delayed_command.command_gate`),
        ``reconnect_attempts``, ``reconnect_period`` (s), ``voltage_min`` / ``voltage_max``
        (V).
    clock : callable, optional
        Monotonic time (s) for the watchdog; ``time.monotonic`` by default.
    sleep : callable, optional
        Waits between reconnect attempts; ``time.sleep`` by default.

    """

    def __init__(self, driver: StageDriver, values: Mapping[str, Any],
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.driver = driver
        self.values = dict(values)
        self.gate = command_gate(values['transport_delay'], values['safe_voltage'],
                                 values['command_timeout'])
        self.clock = clock
        self.sleep = sleep
        self.counters = {'device_errors': 0, 'stale_samples': 0, 'reconnects': 0}
        self.last_error = ''
        self.last_decision = Decision(values['safe_voltage'], 'no command')
        self.applied = values['safe_voltage']

    def limit(self, voltage: float) -> float:
        """Return ``voltage`` (V) clamped to [voltage_min, voltage_max] (then the device's)."""
        return min(max(voltage, self.values['voltage_min']), self.values['voltage_max'])

    def step(self) -> Sample | None:
        """Read a sample and apply the gate's voltage; return the sample (None if none)."""
        try:
            try:
                sample: Sample | None = self.driver.read_sample()
            except StaleForce as error:  # no sample this period; the voltage still goes out
                sample = None
                self.counters['stale_samples'] += 1
                self.last_error = str(error)
            # The sample is published after this step: its answer is filed by its stamp.
            decision = self.gate.tick(self.clock(), None if sample is None else sample.time)
            self.last_decision = decision
            self.applied = self.driver.write_voltage(self.limit(decision.voltage))
        except DeviceError as error:
            self._device_error(error)
            return None
        except ConnectionLost as error:
            self._reconnect(error)
            return None
        return sample

    def _device_error(self, error: DeviceError) -> None:
        self.counters['device_errors'] += 1
        self.last_error = str(error)
        self.gate.void(time.time())
        self.last_decision = Decision(self.gate.safe_voltage, 'device error')
        try:
            self.driver.safe_stop()
            self.applied = self.gate.safe_voltage
        except DriverError:
            pass  # the next step reports what is wrong

    def _reconnect(self, error: DriverError) -> None:
        self.last_error = str(error)
        attempts = self.values['reconnect_attempts']
        self.gate.void(time.time())
        self.last_decision = Decision(self.gate.safe_voltage, 'reconnecting')
        for _ in range(attempts):
            self.sleep(self.values['reconnect_period'])
            try:
                self.driver.open()  # re-reads the limits, commands the safe voltage
            except (ConnectError, ConnectionLost):
                continue
            self.counters['reconnects'] += 1
            self.applied = self.gate.safe_voltage
            self.gate.void(time.time())
            return
        raise ConnectionLost(f'{error}; gave up after {attempts} reconnect attempt(s)')

    def shutdown(self) -> None:
        """Command the safe voltage and close the driver (best effort, idempotent)."""
        try:
            self.driver.safe_stop()
        except (DriverError, ValueError):
            pass
        finally:
            self.driver.close()
