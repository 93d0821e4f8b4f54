"""
What defines one simulated stage: its configuration, the object under the tip, the disturbance.

:class:`PlantConfig` holds the stage (nominal model, deviation, hysteresis, amplifier range),
the :class:`Environment` (paper eq. 21), the disturbances and the sensor parameters;
:func:`config_from_params` builds it from the ``plant_sim`` parameter set
(:mod:`piezo_sim.plant.params`). The dynamics that run it are :mod:`piezo_sim.plant.simulator`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import math
from typing import Any

from piezo_force_control.hysteresis import from_params as hysteresis_from_params
from piezo_force_control.hysteresis import PrandtlIshlinskii
from piezo_force_control.model import ActuatorModel
from piezo_sim.plant.disturbances import (environment_schedule, EnvironmentSchedule,
                                          input_disturbance, InputDisturbance, sensor_fault,
                                          SensorFault)
from piezo_sim.plant.sensors import SensorConfig


@dataclass(frozen=True)
class Environment:
    """
    Mass-spring-damper object under the tip (paper eq. 21), unknown to the controller.

    Parameters
    ----------
    stiffness : float
        k_e (N/m), > 0.
    damping : float
        c_e (N s/m), >= 0.
    mass : float
        m_e (kg), >= 0: the part of the object that moves with the tip while in contact.
    contact_position : float
        x_c (m): actuator displacement at which the tip touches the object.

    """

    stiffness: float = 2000.0
    damping: float = 1.0
    mass: float = 0.0
    contact_position: float = 20e-6

    def __post_init__(self) -> None:
        for name in ('stiffness', 'damping', 'mass', 'contact_position'):
            value = getattr(self, name)
            if not math.isfinite(value) or (name != 'contact_position' and value < 0.0):
                raise ValueError(f'environment.{name} = {value!r} must be finite and >= 0')
        if self.stiffness == 0.0:
            raise ValueError('environment.stiffness = 0.0 must be > 0 (N/m)')

    def penetration_for(self, force: float) -> float:
        """Return the static displacement x (m) at which the object pushes back ``force`` (N)."""
        return self.contact_position + force / self.stiffness


@dataclass(frozen=True)
class HarmonicDisturbance:
    """
    Additive input disturbance ``d(t) = A sin(2 pi f t + phi)`` (N).

    Parameters
    ----------
    amplitude : float
        A (N), >= 0; 0 disables it.
    frequency : float
        f (Hz), >= 0.
    phase : float
        phi (rad).

    """

    amplitude: float = 0.0
    frequency: float = 0.0
    phase: float = 0.0

    def __call__(self, time: float) -> float:
        """Return d(t) (N) at ``time`` (s)."""
        if self.amplitude == 0.0:
            return 0.0
        return self.amplitude * math.sin(2.0 * math.pi * self.frequency * time + self.phase)


def steady_control_input(model: ActuatorModel, environment: Environment, force: float) -> float:
    """
    Return the effort T (N) that holds ``force`` (N) on the object at rest.

    From eq. 32 at rest without disturbance: ``T = k x + F_e`` with ``x = x_c + F_e / k_e``.
    The paper's harmonic disturbance is sized as a fraction of this value.
    """
    return model.stiffness * environment.penetration_for(force) + force


@dataclass(frozen=True)
class PlantConfig:
    """
    Everything that defines one simulated stage.

    Parameters
    ----------
    model : ActuatorModel
        Nominal (identified) m, c, k; the simulated stage uses ``model * (1 + deviation)``.
    hysteresis : PrandtlIshlinskii
        The stage's true hysteresis H (V -> m).
    environment : Environment
        The object under the tip.
    deviation : tuple[float, float, float]
        Fractional deviation of the true mass, damping and stiffness from ``model``.
    disturbance : HarmonicDisturbance
        Additive input disturbance.
    force_noise, force_bias, force_bandwidth, position_noise, position_resolution : float
        The sensor model (N, N, Hz, m, m): see :class:`piezo_sim.plant.sensors.SensorConfig`.
    sensor_delay : int
        Measurement delay (control periods), >= 0.
    velocity_measured : bool
        True: the sample's measured velocity is the true one; False: NaN (not measured).
    voltage_min, voltage_max : float
        Amplifier output range (V); commands are clipped to it.
    period : float
        Control period (s): one :meth:`~piezo_sim.plant.simulator.PiezoPlant.step` advances
        this much.
    substeps : int
        Integration sub-steps per period, >= 1.
    seed : int
        Seed of the sensor-noise generator.
    initial_voltage : float
        Voltage held before the start (V); the stage starts at rest at ``H(initial_voltage)``.
    reference_hysteresis : PrandtlIshlinskii or None
        The controller's identified hysteresis, used only for the ground-truth disturbance
        (see :class:`~piezo_sim.plant.simulator.PlantSample`); None: use the true hysteresis.
    extra_disturbance : InputDisturbance or None
        Harmonics, sweep and steps added to ``disturbance`` (:mod:`piezo_sim.plant.disturbances`).
    schedule : EnvironmentSchedule or None
        The object's motion and stiffness changes over time.
    sensor_fault : SensorFault or None
        A force-sensor fault interval.

    """

    model: ActuatorModel
    hysteresis: PrandtlIshlinskii
    environment: Environment = field(default_factory=Environment)
    deviation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    disturbance: HarmonicDisturbance = field(default_factory=HarmonicDisturbance)
    force_noise: float = 0.0
    force_bias: float = 0.0
    force_bandwidth: float = 0.0
    position_noise: float = 0.0
    position_resolution: float = 0.0
    sensor_delay: int = 0
    velocity_measured: bool = True
    voltage_min: float = -20.0
    voltage_max: float = 120.0
    period: float = 1e-4
    substeps: int = 10
    seed: int = 0
    initial_voltage: float = -20.0
    reference_hysteresis: PrandtlIshlinskii | None = None
    extra_disturbance: InputDisturbance | None = None
    schedule: EnvironmentSchedule | None = None
    sensor_fault: SensorFault | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period) and self.period > 0.0):
            raise ValueError(f'period = {self.period!r} s must be finite and > 0')
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f'substeps = {self.substeps!r} must be an integer >= 1')
        if not self.voltage_min < self.voltage_max:
            raise ValueError(f'voltage_min = {self.voltage_min} V must be below '
                             f'voltage_max = {self.voltage_max} V')
        _ = self.sensors  # builds, and so validates, the sensor parameters

    @property
    def sensors(self) -> SensorConfig:
        """Return the sensor parameters."""
        return SensorConfig(self.force_noise, self.force_bias, self.force_bandwidth,
                            self.position_noise, self.position_resolution, self.sensor_delay,
                            self.velocity_measured)

    @property
    def measures_truth(self) -> bool:
        """Return True when the measured x, x' and F are the true ones: exact sensors, no fault."""
        return self.sensors.exact and self.sensor_fault is None

    @property
    def true_model(self) -> ActuatorModel:
        """Return the simulated stage's real m, c, k."""
        return self.model.scaled(*self.deviation)


REFERENCE_PREFIX = 'reference_hysteresis'
"""
Parameter prefix of the controller's identified hysteresis, known to the plant only for
the ground-truth disturbance."""


def config_from_params(values: Mapping[str, Any]) -> PlantConfig:
    """Build a :class:`PlantConfig` from the ``plant_sim`` parameters (:mod:`.params`)."""
    model = ActuatorModel.from_params(values)
    environment = Environment(values['environment.stiffness'], values['environment.damping'],
                              values['environment.mass'], values['environment.contact_position'])
    amplitude = values['disturbance.amplitude'] + values['disturbance.relative_amplitude'] * (
        steady_control_input(model, environment, values['disturbance.reference_force']))
    return PlantConfig(
        model=model,
        hysteresis=hysteresis_from_params(values),
        environment=environment,
        deviation=(values['deviation.mass'], values['deviation.damping'],
                   values['deviation.stiffness']),
        disturbance=HarmonicDisturbance(amplitude, values['disturbance.frequency'],
                                        values['disturbance.phase']),
        force_noise=values['sensor.force_noise'],
        force_bias=values['sensor.force_bias'],
        force_bandwidth=values['sensor.force_bandwidth'],
        position_noise=values['sensor.position_noise'],
        position_resolution=values['sensor.position_resolution'],
        sensor_delay=values['sensor.delay'],
        velocity_measured=values['sensor.velocity_measured'],
        voltage_min=values['voltage_min'],
        voltage_max=values['voltage_max'],
        period=1.0 / values['control_rate'],
        substeps=values['substeps'],
        seed=values['seed'],
        initial_voltage=values['initial_voltage'],
        reference_hysteresis=(hysteresis_from_params(values, REFERENCE_PREFIX)
                              if values[REFERENCE_PREFIX + '.weights'] else None),
        extra_disturbance=input_disturbance(values),
        schedule=environment_schedule(values),
        sensor_fault=sensor_fault(values),
    )
