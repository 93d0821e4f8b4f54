"""One emulated stage: the real-time plant behind a GCS TCP server and an RDT UDP streamer."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from piezo_force_control import params
from piezo_sim.emulator.gcs_server import GcsDevice, GcsServer
from piezo_sim.emulator.rdt_server import RdtServer
from piezo_sim.emulator.realtime import RealTimePlant
from piezo_sim.plant.config import config_from_params


class Emulator:
    """
    A simulated stage reachable as a PI controller (TCP) and a Net F/T sensor (UDP).

    Parameters
    ----------
    plant_values : Mapping, optional
        ``plant_sim`` parameters (defaults: ``plant_sim``'s); the device's voltage range is
        the plant's amplifier range unless ``device`` says otherwise.
    device : GcsDevice, optional
        What the controller reports (identification, axis, unit, limits).
    host : str
        Address both servers listen on.
    gcs_port, rdt_port : int
        Ports (0: a free one; ``rdt_port=None``: no RDT streamer).
    rdt_rate : float
        RDT records per second.

    """

    def __init__(self, plant_values: Mapping[str, Any] | None = None,
                 device: GcsDevice | None = None, host: str = '127.0.0.1', gcs_port: int = 0,
                 rdt_port: int | None = 0, rdt_rate: float = 2000.0) -> None:
        values = params.load_params(params.NODE_PLANT, overrides=plant_values or {})
        config = config_from_params(values)
        device = device or replace(GcsDevice(), voltage_min=config.voltage_min,
                                   voltage_max=config.voltage_max)
        self.plant = RealTimePlant(config)
        self.gcs = GcsServer(self.plant, device, host, gcs_port)
        self.rdt = None if rdt_port is None else RdtServer(self.plant, host, rdt_port,
                                                           rdt_rate)

    def start(self) -> Emulator:
        """Start the plant and the servers; return self."""
        self.plant.start()
        self.gcs.start()
        if self.rdt is not None:
            self.rdt.start()
        return self

    def close(self) -> None:
        """Stop the servers and the plant."""
        self.gcs.close()
        if self.rdt is not None:
            self.rdt.close()
        self.plant.stop()

    def __enter__(self) -> Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
