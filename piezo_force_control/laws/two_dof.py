"""
Two-degree-of-freedom robust impedance force control (mode ``proposed_2dof``).

The paper's law (eqs. 17-20, 34-35) makes the stage follow ``M_c x'' + C_c x' = F_d - F_e``.
Its transient after a setpoint change or a re-contact is that impedance acting on the unknown
object, and the paper's (M_c, C_c) make it slow. This law keeps the paper's robust structure
(the same observer and sliding term, :class:`~piezo_force_control.laws.impedance.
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

4. k_e_hat starts at the ``proposed_2dof.environment_stiffness`` prior and, with
   ``proposed_2dof.estimator_time`` > 0, follows the object online (:class:`StiffnessEstimator`:
   exponentially weighted least squares of the force on the position and velocity while in
   contact and moving), so M_c, C_c and the reference motion track a stiffening or softening
   object.
5. the catch: after a hand-over (a contact met again), while the tip still moves toward the
   object at a speed v that the loop at w_n cannot stop within the indentation left to the
   setpoint, ``w_need = v k_e_hat / (F_d - F_e)`` above :data:`CATCH_START` w_n, the natural
   frequency of step 3 is ``min(w_need, proposed_2dof.catch_ratio w_n)``; it is w_n again from
   the first sample the tip is slow enough or moves back. An object met again stiffer than
   the last one is then stopped before the force overshoots; on an object like the last one,
   met at :meth:`ReferenceImpedanceLaw.catch_speed`, the loop at w_n stops the tip by itself.

Its parameter rows are :data:`PARAMS` (the robust term's are :data:`.sliding.PARAMS`).
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

from piezo_force_control.laws.impedance import RobustImpedanceController
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.params.spec import p as _p, ParamSpec

PARAMS: tuple[ParamSpec, ...] = (
    _p('proposed_2dof.environment_stiffness', 2000.0, 'N/m', 'proposed_2dof: expected object '
       'stiffness k_e_hat that sizes M_c, C_c and the reference motion', low=0.0, low_open=True),
    _p('proposed_2dof.bandwidth', 150.0, 'Hz', 'proposed_2dof: closed-loop natural frequency '
       'w_n / 2 pi on the object (M_c = k_e_hat / w_n^2)', low=0.0, low_open=True),
    _p('proposed_2dof.damping_ratio', 1.0, '', 'proposed_2dof: closed-loop damping ratio zeta '
       '(C_c = 2 zeta sqrt(M_c k_e_hat))', low=0.0, low_open=True),
    _p('proposed_2dof.prefilter_bandwidth', 300.0, 'Hz', 'proposed_2dof: bandwidth of the '
       'critically damped setpoint prefilter', low=0.0, low_open=True),
    _p('proposed_2dof.estimator_time', 0.005, 's', 'proposed_2dof: forgetting time constant '
       'of the online k_e estimate (0: k_e_hat stays proposed_2dof.environment_stiffness)',
       low=0.0),
    _p('proposed_2dof.catch_ratio', 3.0, '', 'proposed_2dof: largest natural frequency of the '
       'catch after a hand-over, relative to proposed_2dof.bandwidth (1: no catch)', low=1.0),
)
"""The gains of :class:`ReferenceImpedanceLaw`; tuned in config/two_dof_tuned.yaml."""


CATCH_START = 1.5
"""The catch starts when the natural frequency needed to stop the tip exceeds this times w_n."""


def _positive(name: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} = {value!r} must be finite and > 0')
    return float(value)


def _keep(value: float | None, current: float) -> float:
    return current if value is None else value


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


class StiffnessEstimator:
    """
    Online object stiffness k_e_hat (N/m) from ``F = k_e x + c_e x' + b`` over the samples.

    Exponentially weighted least squares of the force on the position and the velocity, with
    an intercept ``b = -k_e x_c`` (the contact position is unknown too, and an object pushed
    away or back moves it), the weight of a sample decaying with time constant
    ``time_constant`` (s). The object's damping c_e is estimated alongside so that it does not
    bias k_e_hat during fast transients. Levels, not sample increments, are regressed: a
    measured position's noise (of the order of a nanometre) is small against the
    micrometres the tip travels while the force changes, but as large as one sample's
    increment, which would bias an increment regression toward zero stiffness. Only samples
    in contact (F above ``min_force``) count; a sample out of contact forgets the data, since the
    next contact may be on a moved object, and takes back what the last one to two
    ``time_constant`` taught: a contact that ends by the object moving away shows a force
    falling with the tip still, which the still-object model reads as a stiff object (the
    estimate is a checkpoint taken every ``time_constant``, so the one kept predates the
    separation's last ``time_constant``). The estimate moves only while
    the weighted spreads of the positions and of the forces exceed ``min_spread`` (m) and
    ``min_force_spread`` (N): a tip held still (noise alone) keeps the last estimate, and so
    does a force held constant while the object moves (the tip's motion then says nothing
    about k_e). The result is kept inside ``[prior / range_factor, prior * range_factor]``.

    Parameters
    ----------
    prior : float
        Initial k_e_hat (N/m), > 0.
    time_constant : float
        Forgetting time constant (s), > 0.
    min_spread : float
        Smallest weighted standard deviation of the positions (m) that informs the estimate.
    min_force_spread : float
        Smallest weighted standard deviation of the forces (N) that informs the estimate.
    min_force : float
        Smallest force (N) that counts as contact.
    range_factor : float
        Bound on the estimate relative to the prior.

    """

    def __init__(self, prior: float, time_constant: float, min_spread: float = 20e-9,
                 min_force_spread: float = 1e-3, min_force: float = 1e-3,
                 range_factor: float = 10.0) -> None:
        self.prior = _positive('proposed_2dof.environment_stiffness', prior)
        self.time_constant = _positive('proposed_2dof.estimator_time', time_constant)
        self.min_spread = min_spread
        self.min_force_spread = min_force_spread
        self.min_force = min_force
        self.range_factor = range_factor
        self.reset()

    def reset(self) -> None:
        """Forget the data; the estimate returns to the prior."""
        self.stiffness = self.prior
        self.forget()

    def forget(self) -> None:
        """Forget the data, keep the estimate (:meth:`update` rolls it back first)."""
        self._checkpoints = [self.stiffness, self.stiffness]  # older, newer
        self._since_checkpoint = 0.0  # time (s) in contact since the newer checkpoint
        self._origin: float | None = None  # x of the first contact sample (m), for conditioning
        # Weighted sums of 1, x, v, F, x^2, x v, v^2, x F, v F, F^2 (x from the origin).
        self._sums = [0.0] * 10

    def update(self, measurement: Measurement, dt: float) -> float:
        """Take one sample after ``dt`` (s); return k_e_hat (N/m)."""
        x, v, force = measurement.position, measurement.velocity, measurement.force
        if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(force)):
            return self.stiffness
        if force < self.min_force:
            if self._origin is not None:
                self.stiffness = self._checkpoints[0]  # what the separation taught is undone
                self.forget()  # out of contact: the next contact may be on a moved object
            return self.stiffness
        if self._origin is None:
            self._origin = x
        self._since_checkpoint += dt
        if self._since_checkpoint >= self.time_constant:
            self._checkpoints = [self._checkpoints[1], self.stiffness]
            self._since_checkpoint = 0.0
        x -= self._origin
        keep = math.exp(-dt / self.time_constant)
        sums = self._sums
        for i, term in enumerate((1.0, x, v, force, x * x, x * v, v * v, x * force, v * force,
                                  force * force)):
            sums[i] = keep * sums[i] + term
        w, sx, sv, sf, sxx, sxv, svv, sxf, svf, _ = sums
        mx, mv, mf = sx / w, sv / w, sf / w
        cxx, cxv, cvv = sxx / w - mx * mx, sxv / w - mx * mv, svv / w - mv * mv
        cxf, cvf = sxf / w - mx * mf, svf / w - mv * mf
        cff = sums[9] / w - mf * mf
        determinant = cxx * cvv - cxv * cxv
        if not (cxx > self.min_spread ** 2 and cff > self.min_force_spread ** 2
                and determinant > 1e-6 * cxx * cvv):
            return self.stiffness  # not informative (yet): keep the estimate
        estimate = (cvv * cxf - cxv * cvf) / determinant  # normal equations, Cramer's rule
        low, high = self.prior / self.range_factor, self.prior * self.range_factor
        self.stiffness = low if estimate < low else (high if estimate > high else estimate)
        return self.stiffness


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
    estimator_time : float
        Forgetting time constant (s) of the online k_e estimate; 0: k_e_hat stays the prior.
    catch_ratio : float
        Largest natural frequency of the catch (step 5) relative to w_n, >= 1 (1: none).

    """

    def __init__(self, model: ActuatorModel, environment_stiffness: float, bandwidth: float,
                 damping_ratio: float, prefilter_bandwidth: float,
                 estimator_time: float, catch_ratio: float) -> None:
        self.model = model
        self.environment_stiffness = self.bandwidth = math.nan
        self.damping_ratio = self.prefilter_bandwidth = self.catch_ratio = math.nan
        self.estimator: StiffnessEstimator | None = None
        self.retune(environment_stiffness=environment_stiffness, bandwidth=bandwidth,
                    damping_ratio=damping_ratio, prefilter_bandwidth=prefilter_bandwidth,
                    estimator_time=estimator_time, catch_ratio=catch_ratio)
        self.reset()

    @property
    def estimator_time(self) -> float:
        """Return the k_e estimate's forgetting time (s); 0 without an estimate."""
        return 0.0 if self.estimator is None else self.estimator.time_constant

    @property
    def gains(self) -> dict[str, Any]:
        """Return the ``proposed_2dof.*`` gains by their :meth:`retune` names."""
        return {'environment_stiffness': self.environment_stiffness,
                'bandwidth': self.bandwidth, 'damping_ratio': self.damping_ratio,
                'prefilter_bandwidth': self.prefilter_bandwidth,
                'estimator_time': self.estimator_time, 'catch_ratio': self.catch_ratio}

    def retune(self, *, environment_stiffness: float | None = None,
               bandwidth: float | None = None, damping_ratio: float | None = None,
               prefilter_bandwidth: float | None = None,
               estimator_time: float | None = None, catch_ratio: float | None = None) -> None:
        """
        Set k_e_hat (N/m), w_n / 2 pi and w_f / 2 pi (Hz), zeta, estimator time (s), catch.

        None keeps a value; all are validated before any is applied. The k_e estimate and
        the prefilter state are kept unless the prior or the estimator time changes, which
        restarts the estimate at the prior.
        """
        prior = _positive('proposed_2dof.environment_stiffness',
                          _keep(environment_stiffness, self.environment_stiffness))
        checked = (_positive('proposed_2dof.bandwidth', _keep(bandwidth, self.bandwidth)),
                   _positive('proposed_2dof.damping_ratio',
                             _keep(damping_ratio, self.damping_ratio)),
                   _positive('proposed_2dof.prefilter_bandwidth',
                             _keep(prefilter_bandwidth, self.prefilter_bandwidth)))
        time = _keep(estimator_time, self.estimator_time)
        if not (math.isfinite(time) and time >= 0.0):
            raise ValueError(f'proposed_2dof.estimator_time = {time!r} must be finite and >= 0')
        ratio = _keep(catch_ratio, self.catch_ratio)
        if not (math.isfinite(ratio) and ratio >= 1.0):
            raise ValueError(f'proposed_2dof.catch_ratio = {ratio!r} must be finite and >= 1')
        estimator = self.estimator
        if prior != self.environment_stiffness or time != self.estimator_time:
            estimator = StiffnessEstimator(prior, time) if time > 0.0 else None
        self.environment_stiffness = prior
        self.bandwidth, self.damping_ratio, self.prefilter_bandwidth = checked
        self.catch_ratio = ratio
        self.estimator = estimator

    def set_model(self, model: ActuatorModel) -> None:
        """Use a new identified model (m, c, k) from the next step on."""
        self.model = model

    def reset(self) -> None:
        """Forget the prefilter; the next :meth:`advance` starts it at the measured force."""
        self.reference: float | None = None  # r (N)
        self.rate = 0.0  # r' (N/s)
        self.acceleration = 0.0  # r'' (N/s^2)
        self.catching = False  # step 5 may raise the natural frequency
        self.natural_frequency = 2.0 * math.pi * self.bandwidth  # of this step (rad/s)
        if self.estimator is not None:
            self.estimator.reset()

    def start_from(self, force: float) -> None:
        """Start the prefilter at rest at ``force`` (N): a hand-over without a jump; catch."""
        self.reference, self.rate, self.acceleration = force, 0.0, 0.0
        self.catching = True

    def _catch(self, setpoint: float, measurement: Measurement) -> float:
        """Return this step's natural frequency (rad/s): w_n, or the catch's (step 5)."""
        w = 2.0 * math.pi * self.bandwidth
        if not self.catching:
            return w
        speed, left = measurement.velocity, setpoint - measurement.force
        need = speed * self.stiffness / left if left > 0.0 else math.inf
        if not speed > 0.0 or need <= CATCH_START * w or self.catch_ratio <= 1.0:
            self.catching = False  # slow enough (or moving back, or no catch): w_n from now
            return w
        return min(need, self.catch_ratio * w)

    @property
    def stiffness(self) -> float:
        """Return k_e_hat (N/m): the online estimate, or the prior."""
        return (self.environment_stiffness if self.estimator is None
                else self.estimator.stiffness)

    def catch_speed(self, margin: float, latency: float) -> float:
        """
        Return the speed (m/s) at which an impact ``margin`` (N) below F_d does not overshoot.

        On the object the closed loop is ``M_c s^2 + C_c s + k_e_hat`` (eq. 23). Met at speed
        v with x_f = ``margin`` / k_e_hat of indentation left to the setpoint, its response
        from rest at the contact to x_f does not overshoot while ``v <= p x_f``, p the fast
        pole ``w_n (zeta + sqrt(zeta^2 - 1))`` (the slow mode's coefficient keeps its sign;
        for zeta < 1 the decay rate ``zeta w_n`` is used). The tip goes on at v for the
        ``latency`` (s) before the law acts, so ``v (latency + 1 / p) = x_f``.
        """
        w = 2.0 * math.pi * self.bandwidth
        zeta = self.damping_ratio
        pole = w * (zeta + math.sqrt(zeta * zeta - 1.0)) if zeta >= 1.0 else w * zeta
        return max(0.0, margin) / self.stiffness / (max(0.0, latency) + 1.0 / pole)

    def advance(self, setpoint: float, measurement: Measurement, dt: float) -> None:
        """Advance the k_e estimate and the prefilter toward ``setpoint`` (N) by ``dt`` (s)."""
        measured_force = measurement.force
        if self.estimator is not None:
            self.estimator.update(measurement, dt)
        self.natural_frequency = self._catch(setpoint, measurement)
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
        stiffness = self.stiffness
        mass, damping = impedance_for(stiffness, self.natural_frequency, self.damping_ratio)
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

    def __init__(self, reference: ReferenceImpedanceLaw, sliding_gain: float,
                 switching_gain: float, boundary_layer: float) -> None:
        self.reference = reference
        self.robust = RobustImpedanceController(reference, sliding_gain, switching_gain,
                                                boundary_layer)

    @classmethod
    def from_params(cls, model: ActuatorModel, values: Mapping[str, Any]) -> TwoDofController:
        """Build from the ``force_controller`` parameter set."""
        reference = ReferenceImpedanceLaw(
            model, values['proposed_2dof.environment_stiffness'],
            values['proposed_2dof.bandwidth'], values['proposed_2dof.damping_ratio'],
            values['proposed_2dof.prefilter_bandwidth'], values['proposed_2dof.estimator_time'],
            values['proposed_2dof.catch_ratio'])
        return cls(reference, values['sliding_gain'], values['switching_gain'],
                   values['boundary_layer'])

    @property
    def gains(self) -> dict[str, Any]:
        """Return the gains of both parts (:meth:`ReferenceImpedanceLaw.retune`, eq. 34)."""
        return self.robust.gains

    def retune(self, **gains: float | None) -> None:
        """
        Set eta1, eta2, eps of eq. 34 and the :meth:`ReferenceImpedanceLaw.retune` gains.

        Both parts are checked before either changes
        (:meth:`~.impedance.RobustImpedanceController.retune`).
        """
        self.robust.retune(**gains)

    def set_model(self, model: ActuatorModel) -> None:
        """Use a new identified model; S stays continuous (RobustImpedanceController)."""
        self.robust.set_model(model)

    def reset(self) -> None:
        """Forget all state (prefilter and sliding surface)."""
        self.reference.reset()
        self.robust.reset()

    def start_from(self, effort: float, measurement: Measurement, setpoint: float) -> None:
        """Hand over: the prefilter starts at the measured force, S so that T = ``effort``."""
        self.reference.start_from(measurement.force)
        self.robust.start_from(effort, measurement, setpoint)

    def catch_speed(self, margin: float, latency: float) -> float:
        """Return :meth:`ReferenceImpedanceLaw.catch_speed` (m/s) on k_e_hat."""
        return self.reference.catch_speed(margin, latency)

    def step(self, measurement: Measurement, setpoint: float, disturbance_estimate: float,
             previous_effort: float, dt: float) -> float:
        """Return the robust effort T (N): prefilter, then eq. 34 with this T'."""
        self.reference.advance(setpoint, measurement, dt)
        return self.robust.step(measurement, setpoint, disturbance_estimate, previous_effort,
                                dt)
