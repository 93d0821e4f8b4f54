"""
Driver ``sim`` of the bridge: the simulated plant, in process, advancing in real time.

It lives on the simulator side so that the control side never imports ``piezo_sim``; the
bridge loads it by the entry point ``sim`` of group
``piezo_force_control.drivers`` (:func:`piezo_force_control.hardware.driver.drivers`).
"""

from __future__ import annotations

from collections.abc import Mapping
import time
from typing import Any

from piezo_force_control import params
from piezo_force_control.hardware.driver import (ConfigMismatch, DeviceLimits, Sample,
                                                 StageDriver)
from piezo_sim.emulator.realtime import RealTimePlant
from piezo_sim.plant.config import config_from_params


class SimDriver(StageDriver):
    """
    :class:`~piezo_sim.emulator.realtime.RealTimePlant` behind the driver interface.

    The plant is ``plant_sim``'s parameter set (``sim.params_file``, else its defaults); the
    device limits are its amplifier range. It reads what the simulated sensors measure
    (``sensor.*``: by default position and force with noise, no velocity).
    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        super().__init__(values)
        self.plant: RealTimePlant | None = None

    def open(self) -> DeviceLimits:
        """Start the simulated stage at its initial voltage, then command the safe voltage."""
        files = [self.values['sim.params_file']] if self.values['sim.params_file'] else []
        config = config_from_params(params.load_params(params.NODE_PLANT, files))
        low, high = config.voltage_min, config.voltage_max
        for name in ('voltage_min', 'voltage_max', 'safe_voltage'):
            if not low <= self.values[name] <= high:
                raise ConfigMismatch(f'{name} = {self.values[name]:g} V lies outside the '
                                     f'simulated amplifier range [{low:g}, {high:g}] V')
        self.close()
        self.plant = RealTimePlant(config)
        self.plant.start()
        self.limits = DeviceLimits(low, high, identification='piezo_sim PiezoPlant (sim)')
        self.write_voltage(self.values['safe_voltage'])
        return self.limits

    def read_sample(self) -> Sample:
        """Return the simulated sensors now (sample time: system time)."""
        now = time.time()
        sample = self.plant.sample()
        return Sample(now, sample.measured_position, sample.force, sample.measured_velocity)

    def write_voltage(self, voltage: float) -> float:
        """Hold ``voltage`` clamped to the amplifier range from now on."""
        return self.plant.set_voltage(self.limits.clamp(voltage))

    def close(self) -> None:
        """Stop and forget the simulated stage."""
        if self.plant is not None:
            self.plant.stop()
        self.plant = None
