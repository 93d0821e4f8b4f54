"""
Two-degree-of-freedom robust impedance force control (mode ``proposed_2dof``).

The paper's law (eqs. 17-20, 34-35) makes the stage follow ``M_c x'' + C_c x' = F_d - F_e``.
Its transient after a setpoint change or a re-contact is that impedance acting on the unknown
object, and the paper's (M_c, C_c) make it slow. This law keeps the paper's robust structure
(the same observer and sliding term, :class:`~piezo_force_control.controllers.
RobustImpedanceController`) and changes only the desired dynamics T':

1. a setpoint prefilter, a critically damped second-order filter of bandwidth w_f, turns F_d
   into a smooth reference force ``r`` with derivatives ``r'``, ``r''``:
   ``r'' = w_f^2 (F_d - r) - 2 w_f r'``;
2. the reference motion that produces ``r`` on an object of stiffness k_e_hat is
   ``x_r' = r' / k_e_hat``, ``x_r'' = r'' / k_e_hat``; the desired impedance acts around it,
   ``M_c (x'' - x_r'') + C_c (x' - x_r') = r - F_e`` (the paper's eq. 19 with a feedforward),
   so that on the nominal object the force error obeys the homogeneous impedance equation:
   F_e follows r with no lag and no overshoot;
3. (M_c, C_c) are chosen from k_e_hat for a closed-loop natural frequency w_n and damping
   ratio zeta on the object: ``M_c = k_e_hat / w_n^2``, ``C_c = 2 zeta sqrt(M_c k_e_hat)``
   (from the characteristic polynomial ``M_c s^2 + C_c s + k_e``, eq. 23).

T' then enters eq. 34 unchanged: ``T = T' - d_hat - eta1 S - eta2 sat(S / eps)``.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

from piezo_force_control.controllers import RobustImpedanceController
from piezo_force_control.model import ActuatorModel, Measurement


def _positive(name: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} = {value!r} must be finite and > 0')
    return float(value)


def impedance_for(stiffness: float, natural_frequency: float,
                  damping_ratio: float) -> tuple[float, float]:
    """
    Return (M_c in kg, C_c in N s/m) placing ``M_c s^2 + C_c s + k_e`` at w_n and zeta.

    Parameters
    ----------
    stiffness : float
        Object stiffness k_e (N/m).
    natural_frequency : float
        w_n (rad/s).
    damping_ratio : float
        zeta (-).

    """
    mass = stiffness / natural_frequency ** 2
    return mass, 2.0 * damping_ratio * math.sqrt(mass * stiffness)


class ReferenceImpedanceLaw:
    """
    Prefiltered setpoint and the desired impedance around its reference motion (steps 1-3).

    Parameters
    ----------
    model : ActuatorModel
        Identified m (kg), c (N s/m), k (N/m).
    environment_stiffness : float
        k_e_hat (N/m), > 0: the expected object stiffness.
    bandwidth : float
        Closed-loop natural frequency w_n / (2 pi) (Hz), > 0.
    damping_ratio : float
        zeta, > 0.
    prefilter_bandwidth : float
        w_f / (2 pi) (Hz), > 0.

    """

    GAINS = ('environment_stiffness', 'bandwidth', 'damping_ratio', 'prefilter_bandwidth')
    """Attributes that :meth:`ForceController.apply_params` may change at run time."""

    def __init__(self, model: ActuatorModel, environment_stiffness: float, bandwidth: float,
                 damping_ratio: float, prefilter_bandwidth: float) -> None:
        self.model = model
        self.environment_stiffness = _positive('proposed_2dof.environment_stiffness',
                                               environment_stiffness)
        self.bandwidth = _positive('proposed_2dof.bandwidth', bandwidth)
        self.damping_ratio = _positive('proposed_2dof.damping_ratio', damping_ratio)
        self.prefilter_bandwidth = _positive('proposed_2dof.prefilter_bandwidth',
                                             prefilter_bandwidth)
        self.reset()

    def reset(self) -> None:
        """Forget the prefilter; the next :meth:`advance` starts it at the measured force."""
        self.reference: float | None = None  # r (N)
        self.rate = 0.0  # r' (N/s)
        self.acceleration = 0.0  # r'' (N/s^2)

    def start_from(self, force: float) -> None:
        """Start the prefilter at rest at ``force`` (N): a hand-over without a jump."""
        self.reference, self.rate, self.acceleration = force, 0.0, 0.0

    def advance(self, setpoint: float, measured_force: float, dt: float) -> None:
        """Advance the prefilter by ``dt`` (s) toward ``setpoint`` (N) (semi-implicit Euler)."""
        if self.reference is None:
            self.start_from(measured_force)
            return
        w = 2.0 * math.pi * self.prefilter_bandwidth
        self.acceleration = w * w * (setpoint - self.reference) - 2.0 * w * self.rate
        self.rate += dt * self.acceleration
        self.reference += dt * self.rate

    def desired_effort(self, measurement: Measurement, setpoint: float) -> float:
        """Return T' (N): eq. 17 with the reference-motion impedance of step 2."""
        model = self.model
        stiffness = self.environment_stiffness
        mass, damping = impedance_for(stiffness, 2.0 * math.pi * self.bandwidth,
                                      self.damping_ratio)
        reference = setpoint if self.reference is None else self.reference
        u = (self.acceleration / stiffness
             + (reference - measurement.force
                - damping * (measurement.velocity - self.rate / stiffness)) / mass)  # eq. 19
        return (model.damping * measurement.velocity + model.stiffness * measurement.position
                + measurement.force + model.mass * u)  # eq. 17


class TwoDofController:
    """
    The paper's robust term (eq. 34) around :class:`ReferenceImpedanceLaw` (module docstring).

    Parameters
    ----------
    reference : ReferenceImpedanceLaw
        Prefilter and desired impedance.
    sliding_gain, switching_gain, boundary_layer : float
        eta1 (1/s), eta2 (N), eps (N s), as for the paper's law.

    """

    GAINS = ()
    """The gains live in the two parts (see :meth:`gain_parts`)."""

    def __init__(self, reference: ReferenceImpedanceLaw, sliding_gain: float,
                 switching_gain: float, boundary_layer: float) -> None:
        self.reference = reference
        self.robust = RobustImpedanceController(reference, sliding_gain, switching_gain,
                                                boundary_layer)  # type: ignore[arg-type]

    @classmethod
    def from_params(cls, model: ActuatorModel, values: Mapping[str, Any]) -> TwoDofController:
        """Build from the ``force_controller`` parameter set."""
        reference = ReferenceImpedanceLaw(
            model, values['proposed_2dof.environment_stiffness'],
            values['proposed_2dof.bandwidth'], values['proposed_2dof.damping_ratio'],
            values['proposed_2dof.prefilter_bandwidth'])
        return cls(reference, values['sliding_gain'], values['switching_gain'],
                   values['boundary_layer'])

    def gain_parts(self) -> tuple[tuple[Any, tuple[str, ...]], ...]:
        """Return (object, names of its run-time gains) of both parts."""
        return ((self.reference, ReferenceImpedanceLaw.GAINS),
                (self.robust, RobustImpedanceController.GAINS))

    def reset(self) -> None:
        """Forget all state (prefilter and sliding surface)."""
        self.reference.reset()
        self.robust.reset()

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """Hand over: the prefilter starts at the measured force, S at 0."""
        self.reference.start_from(measurement.force)
        self.robust.reset()

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """Return the robust effort T (N): prefilter, then eq. 34 with this T'."""
        self.reference.advance(setpoint, measurement.force, dt)
        return self.robust.step(measurement, setpoint, disturbance_estimate, previous_effort,
                                dt)
