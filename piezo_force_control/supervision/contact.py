"""
Approach, contact detection, hand-over, contact loss and retract (``contact.*`` parameters).

In free space the impedance law (eq. 19 with ``F_e = 0``) accelerates the tip toward the
object until ``C_c x' = F_d``, and the impact at that speed overshoots the force. With
``contact.enabled`` the :class:`ContactSupervisor` runs a phase machine in front of the force
law, stepped by :class:`~piezo_force_control.loop.control_loop.ControlLoop` with every sample:

* ``approach``: a position servo (:class:`ApproachServo`) moves the tip toward the object at
  ``contact.approach_speed``;
* ``contact``: entered when the measured force reaches ``contact.detect_force``; the force law
  takes over from the servo's applied effort (``ForceController.hand_over``: PI presets its
  integrator, the robust laws preset S so that their first effort is that effort);
* contact loss: a force below ``contact.release_force`` (below ``detect_force``: hysteresis)
  for ``contact.release_time`` goes back to ``approach`` from where the tip is, at the
  re-approach speed: ``contact.reapproach_speed``, or with 0 the speed at which the force law
  can meet the object it just lost without overshooting the setpoint (a law with an object
  model, :meth:`~piezo_force_control.laws.chain.ForceController.catch_speed`, with the margin
  ``F_d - contact.detect_force`` and a latency of ``1 + transport_delay`` periods), never
  below ``contact.approach_speed``; a law without an object model re-approaches at
  ``contact.approach_speed``;
* ``retract``: on command the servo backs away at the approach speed to ``home``, the first
  position out of contact (force below ``contact.release_force``) seen since the loop
  started, also while the supervision was off; ``retracted`` holds it until an approach
  command. Without such a position (in contact from the first sample) retract refuses.

The servo's effort is the model's static and dynamic terms along a reference motion
``x_r(t)``, ``v_r``, with a critically damped error response of bandwidth w (rad/s), and the
disturbance estimate subtracted as in eq. 34::

    T = k x_r + c v_r + m (w^2 (x_r - x) + 2 w (v_r - x')) - d_hat
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
import math
from typing import Any

from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.params.spec import p as _p, ParamSpec


PARAMS: tuple[ParamSpec, ...] = (
    _p('contact.enabled', False, '', 'Approach at a limited speed, detect contact, hand over to '
       'the force law, re-approach after a contact loss, retract on command (false: the force '
       'law from the first step)'),
    _p('contact.approach_speed', 2e-3, 'm/s', 'Approach, re-approach and retract speed',
       low=0.0, low_open=True),
    _p('contact.detect_force', 5e-3, 'N', 'Measured force that declares contact (must lie '
       'below force_setpoint)', low=0.0, low_open=True),
    _p('contact.release_force', 1e-3, 'N', 'Force below which, for contact.release_time, '
       'contact counts as lost (below contact.detect_force: hysteresis)', low=0.0),
    _p('contact.release_time', 5e-4, 's', 'Time below contact.release_force that declares a '
       'contact loss', low=0.0),
    _p('contact.reapproach_speed', 0.0, 'm/s', 'Speed of the re-approach after a contact '
       'loss (0: the speed at which the force law meets the object it lost without '
       'overshooting the setpoint, if it has an object model, else contact.approach_speed; '
       'never below contact.approach_speed)', low=0.0),
    _p('contact.servo_bandwidth', 300.0, 'Hz', 'Bandwidth of the approach/retract position '
       'servo', low=0.0, low_open=True),
)
"""The ``contact.*`` rows of :class:`ContactConfig`."""

APPROACH = 'approach'
CONTACT = 'contact'
RETRACT = 'retract'
RETRACTED = 'retracted'
PHASES = (APPROACH, CONTACT, RETRACT, RETRACTED)
"""Phase names, as ``/diagnostics`` shows them."""

CatchSpeed = Callable[[float, float], 'float | None']
"""``catch_speed(margin N, latency s)``: a force law's re-contact speed (m/s) or None."""


@dataclass(frozen=True)
class ContactConfig:
    """
    The ``contact.*`` parameters (no defaults here: the parameter table's are the ones).

    Attributes
    ----------
    enabled : bool
        Run the phase machine (False: the force law from the first step, as in the paper).
    approach_speed : float
        Speed (m/s) of approach and retract, > 0.
    detect_force : float
        Force (N) at which contact is declared, > release_force.
    release_force : float
        Force (N) below which, for ``release_time``, contact counts as lost, >= 0.
    release_time : float
        Time (s) the force must stay below ``release_force``.
    servo_bandwidth : float
        Bandwidth w / (2 pi) (Hz) of the approach servo, > 0.
    reapproach_speed : float
        Speed (m/s) after a contact loss; 0: from the force law's model (module docstring).
    transport_delay : int
        Periods between a sample and the period its command acts over (the shared
        ``transport_delay``).

    """

    enabled: bool
    approach_speed: float
    detect_force: float
    release_force: float
    release_time: float
    servo_bandwidth: float
    reapproach_speed: float
    transport_delay: int

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> ContactConfig:
        """Build from the ``force_controller`` parameter set."""
        return cls(bool(values['contact.enabled']), float(values['contact.approach_speed']),
                   float(values['contact.detect_force']), float(values['contact.release_force']),
                   float(values['contact.release_time']), float(values['contact.servo_bandwidth']),
                   float(values['contact.reapproach_speed']), int(values['transport_delay']))


def check(values: Mapping[str, Any]) -> str | None:
    """Return why the ``contact.*`` parameters are inconsistent, or None."""
    if not values['contact.enabled']:
        return None
    if not values['contact.release_force'] < values['contact.detect_force']:
        return (f'contact.release_force = {values["contact.release_force"]:g} N must be below '
                f'contact.detect_force = {values["contact.detect_force"]:g} N (hysteresis)')
    if not values['contact.detect_force'] < values['force_setpoint']:
        return (f'contact.detect_force = {values["contact.detect_force"]:g} N must be below '
                f'force_setpoint = {values["force_setpoint"]:g} N')
    return None


class ApproachServo:
    """
    Position servo along a reference motion (module docstring); a force law's interface.

    Parameters
    ----------
    model : ActuatorModel
        Identified m, c, k.
    bandwidth : float
        w / (2 pi) (Hz).

    """

    def __init__(self, model: ActuatorModel, bandwidth: float) -> None:
        self.model = model
        self.bandwidth = bandwidth
        self.position = 0.0  # x_r (m)
        self.speed = 0.0  # v_r (m/s)

    def reset(self) -> None:
        """Stateless apart from the reference, which the supervisor sets."""

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """Nothing to initialise: the reference starts where the supervisor puts it."""

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """Return the servo effort T (N) toward the reference (module docstring)."""
        model = self.model
        w = 2.0 * math.pi * self.bandwidth
        acceleration = (w * w * (self.position - measurement.position)
                        + 2.0 * w * (self.speed - measurement.velocity))
        return (model.stiffness * self.position + model.damping * self.speed
                + model.mass * acceleration - disturbance_estimate)


class ContactSupervisor:
    """
    The phase machine of the module docstring.

    Parameters
    ----------
    config : ContactConfig
        Thresholds, speed and servo bandwidth.
    model : ActuatorModel
        Identified m, c, k (for the servo).
    home : float, optional
        A position out of contact already seen (m), kept when the supervisor is rebuilt.
    catch_speed : callable, optional
        ``catch_speed(margin N, latency s)``: the force law's re-contact speed (m/s), or None
        without an object model (:meth:`~piezo_force_control.laws.chain.ForceController.
        catch_speed`).

    """

    def __init__(self, config: ContactConfig, model: ActuatorModel,
                 home: float | None = None, catch_speed: CatchSpeed | None = None) -> None:
        self.config = config
        self.servo = ApproachServo(model, config.servo_bandwidth)
        self.home = home  # the first position out of contact seen (m), kept by restart()
        self.catch_speed = catch_speed
        self.law_speed: float | None = None  # the law's speed found at the last loss (m/s)
        self.restart()
        self.contacts = 0
        self.losses = 0

    def configure(self, config: ContactConfig, model: ActuatorModel) -> None:
        """Take new thresholds, speed, bandwidth or model; the phase and home go on."""
        self.config = config
        self.servo.model, self.servo.bandwidth = model, config.servo_bandwidth
        if self.phase == APPROACH:
            self.servo.speed = self.approach_speed
        elif self.phase == RETRACT:
            self.servo.speed = -config.approach_speed

    def restart(self) -> None:
        """Decide the phase afresh at the next sample (start-up, after a fault)."""
        self.phase: str | None = None
        self._below = 0.0  # time (s) the force has stayed below release_force
        self._enter = False
        self._reapproach = False  # the approach follows a contact loss

    @property
    def approach_speed(self) -> float:
        """Return the speed (m/s) of the approach now: first approach or re-approach."""
        cfg = self.config
        if not self._reapproach:
            return cfg.approach_speed
        if cfg.reapproach_speed > 0.0:
            return cfg.reapproach_speed
        speed = self.law_speed
        if speed is None or not math.isfinite(speed):
            return cfg.approach_speed
        return max(cfg.approach_speed, speed)

    def _find_law_speed(self, setpoint: float, dt: float) -> None:
        """Ask the force law how fast it may meet the object it just lost."""
        cfg = self.config
        self.law_speed = None if self.catch_speed is None else self.catch_speed(
            setpoint - cfg.detect_force, (1 + cfg.transport_delay) * dt)

    @property
    def servo_active(self) -> bool:
        """Return True while the servo, not the force law, drives the stage."""
        return self.config.enabled and self.phase != CONTACT

    def retract(self) -> str:
        """Back away to ``home``; return what happens."""
        if not self.config.enabled:
            return 'contact supervision is off (contact.enabled false)'
        if self.home is None:
            return ('no position out of contact seen since the start (force below '
                    'contact.release_force): nowhere to retract to')
        self.phase = RETRACT
        self._below = 0.0
        self._enter = True  # the reference starts where the tip is at the next sample
        return 'retracting'

    def approach(self) -> str:
        """Start a new approach after a retract; return what happens."""
        if not self.config.enabled:
            return 'contact supervision is off (contact.enabled false)'
        if self.phase in (RETRACT, RETRACTED):
            self.phase = APPROACH
            self._reapproach = False
            self.servo.speed = self.config.approach_speed
            return 'approaching'
        return f'already in phase {self.phase}'

    def update(self, measurement: Measurement, setpoint: float, dt: float) -> bool:
        """
        Advance the phase with one sample; return True when the force law takes over now.

        ``setpoint`` is F_d (N) of this sample (it sizes the re-approach speed at a loss).

        The servo reference advances with the phase's speed; the caller steps the servo while
        :attr:`servo_active`, else the force law (handed over when this returns True).
        """
        cfg = self.config
        servo = self.servo
        force = measurement.force
        if self.home is None and force < cfg.release_force:
            self.home = measurement.position  # out of contact: where retract goes back to
        if not cfg.enabled:
            return False
        if self.phase is None:
            self.phase = CONTACT if force >= cfg.detect_force else APPROACH
            servo.position, servo.speed = measurement.position, cfg.approach_speed
            return False
        if self.phase == APPROACH:
            if force >= cfg.detect_force:
                self.phase = CONTACT
                self._reapproach = False
                self.contacts += 1
                self._below = 0.0
                return True
            servo.position += dt * servo.speed
        elif self.phase == CONTACT:
            self._below = self._below + dt if force < cfg.release_force else 0.0
            if self._below >= cfg.release_time:
                self.phase = APPROACH
                self.losses += 1
                self._reapproach = True
                self._find_law_speed(setpoint, dt)
                servo.position, servo.speed = measurement.position, self.approach_speed
        elif self.phase == RETRACT and self.home is not None:  # retract() needs a home
            if self._enter:
                servo.position, servo.speed = measurement.position, -cfg.approach_speed
                self._enter = False
            servo.position += dt * servo.speed
            if servo.position <= self.home:
                servo.position, servo.speed = self.home, 0.0
                self.phase = RETRACTED
        return False
