"""
Simulated piezo stage in contact with an unknown environment (paper eq. 30).

``m x'' + c x' + k x = k H(v) - F_e + d(t)`` with H a generalized Prandtl-Ishlinskii
hysteresis, and an environment ``F_e = m_e x'' + c_e x' + k_e (x - x_c)`` that pushes back only
while the tip touches it (``x > x_c`` and ``F_e >= 0``; no adhesion).

The amplifier voltage is held over each control period (zero-order hold). Inside the period the
linear dynamics are integrated exactly (matrix exponential) over ``substeps`` sub-steps, with the
contact mode and the disturbance re-evaluated at each sub-step (the disturbance at the sub-step's
midpoint).

The stage's configuration is :mod:`piezo_sim.plant.config`; the sensors (noise, quantisation,
bandwidth, offset, delay, velocity or not) are :mod:`piezo_sim.plant.sensors`; the sample keeps
the true x, x' and F_e as ground truth.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from piezo_force_control.hysteresis import HysteresisState
from piezo_sim.plant.config import PlantConfig
from piezo_sim.plant.sensors import SensorModel
from scipy.linalg import expm


class PlantSample(NamedTuple):
    """
    What the stage's sensors (and the simulator's ground truth) show at one instant.

    Attributes
    ----------
    time : float
        Simulation time (s).
    position : float
        True displacement x (m).
    velocity : float
        True velocity x' (m/s).
    force : float
        Measured contact force (N): true force through the sensor model (bandwidth, bias,
        noise, delay).
    contact_force : float
        True, noise-free contact force F_e (N).
    disturbance : float
        Lumped disturbance d (N) that the observer should see: ``m x'' + c x' + k x + F_e - T``
        with the nominal m, c, k and ``T = k H_ref(v)``, the effort the controller believes it
        applied (``H_ref``: the controller's identified hysteresis, or the true one when the
        plant is not told it). It holds the external disturbance, the parameter deviation and
        the hysteresis-identification residue.
    measured_position : float
        Position sensor (m): noise, quantisation, delay.
    measured_velocity : float
        Velocity sensor (m/s): the true velocity (delayed) or NaN when not measured.

    """

    time: float
    position: float
    velocity: float
    force: float
    contact_force: float
    disturbance: float
    measured_position: float = math.nan
    measured_velocity: float = math.nan


def _discretise(mass: float, damping: float, stiffness: float, h: float) -> tuple[float, ...]:
    """Return (phi11, phi12, phi21, phi22, gamma1, gamma2) of ``M x'' + C x' + K x = u``."""
    a = np.array([[0.0, 1.0, 0.0],
                  [-stiffness / mass, -damping / mass, 1.0 / mass],
                  [0.0, 0.0, 0.0]])
    e = expm(a * h)
    return (float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1]),
            float(e[0, 2]), float(e[1, 2]))


class PiezoPlant:
    """
    The simulated stage; :meth:`step` advances one control period.

    Parameters
    ----------
    config : PlantConfig
        Stage, environment, disturbances and integration settings.

    """

    def __init__(self, config: PlantConfig) -> None:
        self.config = config
        true = config.true_model
        env = config.environment
        h = config.period / config.substeps
        self._free = _discretise(true.mass, true.damping, true.stiffness, h)
        self._contact = _discretise(true.mass + env.mass, true.damping + env.damping,
                                    true.stiffness + env.stiffness, h)
        self._contact_by_stiffness = {env.stiffness: self._contact}
        self._true = true
        # The object now (x_c, k_e): the configured one unless a schedule moves or changes it.
        self._contact_position = env.contact_position
        self._stiffness = env.stiffness
        # The stage's true hysteresis and (ground truth only) the controller's identified one,
        # each a forward model with its play state; the amplifier clip is the plant's.
        v0 = self._clip(config.initial_voltage)
        self._hysteresis = HysteresisState(config.hysteresis, v0)
        self._reference = (None if config.reference_hysteresis is None
                           else HysteresisState(config.reference_hysteresis, v0))
        self._sensors = SensorModel(config.sensors, config.period, config.seed)
        self.reset()

    def _clip(self, voltage: float) -> float:
        """Return ``voltage`` (V) clipped to the amplifier range."""
        low, high = self.config.voltage_min, self.config.voltage_max
        return low if voltage < low else (high if voltage > high else voltage)

    def reset(self) -> None:
        """Return to rest at the initial voltage, time 0, and re-seed the sensor noise."""
        cfg = self.config
        self._voltage = self._clip(cfg.initial_voltage)
        self._drive = self._hysteresis.reset(self._voltage)
        if self._reference is not None:
            self._reference.reset(self._voltage)
        self.position = self._drive  # at rest: k x = k H(v0)
        self.velocity = 0.0
        self.steps = 0
        self._reading = 0.0  # last force reading (a stuck sensor holds it)
        self._rest_shift = 0.0  # contact-position shift of force-continuous stiffness changes
        self._stiffness = cfg.environment.stiffness
        self._contact = self._contact_by_stiffness[self._stiffness]
        self._environment_at(0.0, self.position)
        if self.position > cfg.environment.contact_position:
            raise ValueError('the stage must start out of contact: H(initial_voltage) = '
                             f'{self.position:.3e} m is beyond environment.contact_position')
        self._sensors.reset(self.position, self.velocity, self._contact_now()[1])

    @property
    def time(self) -> float:
        """Return the simulated time in seconds: ``steps * period``, free of rounding drift."""
        return self.steps * self.config.period

    @property
    def voltage(self) -> float:
        """Amplifier voltage held over the current period (V), after clipping."""
        return self._voltage

    def _environment_at(self, time: float, position: float) -> None:
        """
        Set the object's contact position and stiffness (and matrices) at ``time`` (s).

        A stiffness change under load keeps the spring force: the object's rest position moves
        by ``(x - x_c) (1 - k_old / k_new)`` at the change (a layer that stiffens or gives
        way under the tip), so the force changes through the dynamics, not by a jump.
        """
        schedule = self.config.schedule
        if schedule is None:
            return
        env = self.config.environment
        stiffness = schedule.stiffness(time, env.stiffness)
        if stiffness != self._stiffness:
            penetration = position - self._contact_position
            if penetration > 0.0:
                self._rest_shift += penetration * (1.0 - self._stiffness / stiffness)
            self._stiffness = stiffness
            if stiffness not in self._contact_by_stiffness:
                true = self._true
                self._contact_by_stiffness[stiffness] = _discretise(
                    true.mass + env.mass, true.damping + env.damping, true.stiffness + stiffness,
                    self.config.period / self.config.substeps)
            self._contact = self._contact_by_stiffness[stiffness]
        self._contact_position = env.contact_position + schedule.offset(time) + self._rest_shift

    def _input_disturbance(self, time: float) -> float:
        """Return the external input disturbance d(t) (N): harmonic plus the extra one."""
        cfg = self.config
        value = cfg.disturbance(time)
        if cfg.extra_disturbance is not None:
            value += cfg.extra_disturbance(time)
        return value

    def _in_contact(self, position: float, velocity: float, load: float) -> bool:
        """
        Return True when the tip presses on the object: touching, and a force >= 0.

        ``load`` (N) is the force on the stage besides its own and the object's reaction (the
        drive k H(v) plus the external disturbance). The object never pulls (no adhesion):
        contact ends where its force ``m_e x'' + c_e x' + k_e (x - x_c)``, with the
        acceleration of the joint motion, would be negative.
        """
        env = self.config.environment
        if not position > self._contact_position:
            return False
        spring = env.damping * velocity + self._stiffness * (position - self._contact_position)
        if env.mass == 0.0:
            return spring >= 0.0
        true = self._true
        acceleration = (load - (true.damping + env.damping) * velocity - true.stiffness * position
                        - self._stiffness * (position - self._contact_position)
                        ) / (true.mass + env.mass)
        return env.mass * acceleration + spring >= 0.0

    def _contact_now(self) -> tuple[float, float]:
        """Return the true acceleration (m/s^2) and contact force F_e (N) now."""
        true = self._true
        env = self.config.environment
        x, xd = self.position, self.velocity
        self._environment_at(self.time, x)
        force = true.stiffness * self._drive + self._input_disturbance(self.time)
        if self._in_contact(x, xd, force):
            spring = self._stiffness * (x - self._contact_position)
            acceleration = (force - (true.damping + env.damping) * xd - true.stiffness * x
                            - spring) / (true.mass + env.mass)
            return acceleration, env.mass * acceleration + env.damping * xd + spring
        return (force - true.damping * xd - true.stiffness * x) / true.mass, 0.0

    def _truth(self) -> tuple[float, float]:
        """Return the true contact force F_e and lumped disturbance d (N) now."""
        acceleration, contact = self._contact_now()
        nominal = self.config.model
        believed = self._drive if self._reference is None else self._reference.displacement
        disturbance = (nominal.mass * acceleration + nominal.damping * self.velocity
                       + nominal.stiffness * self.position + contact
                       - nominal.stiffness * believed)
        return contact, disturbance

    def sample(self) -> PlantSample:
        """Return the sensors and ground truth at the current time."""
        contact, disturbance = self._truth()
        position, velocity, force = self._sensors.reading
        fault = self.config.sensor_fault
        if fault is not None and fault.active(self.time):
            force = self._reading if fault.kind == 'stuck' else force + fault.offset
        self._reading = force
        return PlantSample(self.time, self.position, self.velocity, force, contact, disturbance,
                           position, velocity)

    def step(self, voltage: float) -> None:
        """Hold ``voltage`` (V, clipped to the amplifier range) for one period."""
        if not math.isfinite(voltage):
            raise ValueError(f'voltage command {voltage!r} is not finite')
        cfg = self.config
        self._voltage = self._clip(voltage)
        self._drive = self._hysteresis.step(self._voltage)  # H(v), v clipped to the amplifier
        if self._reference is not None:
            self._reference.step(self._voltage)
        drive = self._true.stiffness * self._drive
        h = cfg.period / cfg.substeps
        t0 = self.time
        x, xd = self.position, self.velocity
        for i in range(cfg.substeps):
            self._environment_at(t0 + i * h, x)
            u = drive + self._input_disturbance(t0 + (i + 0.5) * h)
            if self._in_contact(x, xd, u):
                p11, p12, p21, p22, g1, g2 = self._contact
                u += self._stiffness * self._contact_position
            else:
                p11, p12, p21, p22, g1, g2 = self._free
            x, xd = p11 * x + p12 * xd + g1 * u, p21 * x + p22 * xd + g2 * u
        self.position, self.velocity = x, xd
        self.steps += 1
        self._sensors.measure(x, xd, self._contact_now()[1])
