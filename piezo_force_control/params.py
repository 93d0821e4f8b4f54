"""
The one table of every ROS parameter, with validation and params-file loading.

Each node's parameters are declared from this table (descriptor, range, unit); a parameter set
is validated here, including cross-checks between parameters; the offline runner loads the
same ROS params YAML files through :func:`load_params`; and the README's parameter table is
generated from it (:func:`markdown_table`). ``generate_parameter_library`` would do this job on
a full ROS install; it is not installable from PyPI, so this module plays its role.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
import math
import os
from typing import Any, Union

from piezo_force_control.modes import MODES
import yaml

ParamValue = Union[bool, int, float, str, list]

NODE_PLANT = 'plant_sim'
NODE_OBSERVER = 'disturbance_observer'
NODE_CONTROLLER = 'force_controller'
NODE_RECORDER = 'bag_recorder'
NODE_BRIDGE = 'stage_bridge'
NODE_EXCITE = 'excite'


class ParameterError(ValueError):
    """A parameter value was rejected; the message names the parameter, value and limit."""

    def __init__(self, name: str, value: Any, reason: str) -> None:
        super().__init__(f'{name} = {value!r} rejected: {reason}')
        self.name = name
        self.value = value
        self.reason = reason


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter: type (from the default), unit, physical range and description.

    ``low``/``high`` are inclusive unless ``low_open`` (then the value must be > low).
    ``read_only`` marks structural values (rates, topic layout) fixed after start-up.
    """

    name: str
    default: ParamValue
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    read_only: bool = False
    choices: tuple[str, ...] = ()

    @property
    def kind(self) -> type:
        """Python type of the value (arrays are ``list``)."""
        return type(self.default)

    @property
    def element(self) -> type:
        """Element type of an array parameter (``float`` when its default is empty)."""
        return type(self.default[0]) if isinstance(self.default, list) and self.default else float

    def check(self, value: Any) -> ParamValue:
        """Return ``value`` if it fits this parameter, else raise :class:`ParameterError`."""
        kind = self.kind
        if kind is float:
            if isinstance(value, int) and not isinstance(value, bool):
                value = float(value)  # `ros2 param set node gain 3` sends an integer
            if not isinstance(value, float):
                raise ParameterError(self.name, value, f'expects a double ({self.unit or "-"})')
            self._check_range(value)
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(self.name, value, 'expects an integer')
            self._check_range(value)
        elif kind is bool:
            if not isinstance(value, bool):
                raise ParameterError(self.name, value, 'expects true or false')
        elif kind is str:
            if not isinstance(value, str):
                raise ParameterError(self.name, value, 'expects a string')
            if self.choices and value not in self.choices:
                raise ParameterError(self.name, value,
                                     f'must be one of {", ".join(self.choices)}')
        elif self.element is str:
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise ParameterError(self.name, value, 'expects a list of strings')
            value = list(value)
        else:
            if not isinstance(value, (list, tuple)) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise ParameterError(self.name, value, 'expects a list of doubles')
            value = [float(v) for v in value]
            for v in value:
                self._check_range(v)
        return value

    def _check_range(self, value: float) -> None:
        if not math.isfinite(value):
            raise ParameterError(self.name, value, 'must be finite')
        if self.low is not None:
            if self.low_open and not value > self.low:
                raise ParameterError(self.name, value,
                                     f'must be > {self.low} {self.unit}'.rstrip())
            if not self.low_open and value < self.low:
                raise ParameterError(self.name, value,
                                     f'must be >= {self.low} {self.unit}'.rstrip())
        if self.high is not None and value > self.high:
            raise ParameterError(self.name, value, f'must be <= {self.high} {self.unit}'.rstrip())


def _p(name: str, default: ParamValue, unit: str, description: str, **kw: Any) -> ParamSpec:
    return ParamSpec(name, default, unit, description, **kw)


# Representative P-615 NanoCube-class stage: k = 1e5 N/m, 356 Hz unloaded, damping ratio 0.05.
# These are representative values, not identified ones: identify your own stage.
_MASS = 0.02
_STIFFNESS = 1.0e5
_DAMPING = 2.0 * 0.05 * math.sqrt(_MASS * _STIFFNESS)

SHARED: tuple[ParamSpec, ...] = (
    _p('control_rate', 10000.0, 'Hz', 'Control (and lockstep simulation) rate', low=1.0,
       high=100000.0, read_only=True),
    _p('lockstep', True, '', 'Lockstep simulation: the plant advances one period only when the '
       'command for it has arrived and publishes /clock; false: real time, nodes act on what '
       'arrives', read_only=True),
    _p('axis', 'z', '', 'Axis of the `force` WrenchStamped that carries the contact force',
       choices=('x', 'y', 'z'), read_only=True),
    _p('model.mass', _MASS, 'kg', 'Identified effective moving mass m', low=0.0, low_open=True),
    _p('model.damping', _DAMPING, 'N s/m', 'Identified viscous damping c', low=0.0),
    _p('model.stiffness', _STIFFNESS, 'N/m', 'Identified stiffness k (also T/k -> H^-1)',
       low=0.0, low_open=True),
    # Transport delay and state estimation (piezo_force_control/estimation.py): shared, so that
    # the observer and the controller run the same estimator on the same inputs.
    _p('transport_delay', 0, 'periods', 'Control periods between the sample a command is '
       'computed from and the period it is applied over (0: lockstep, 1: real time); the '
       'estimator, observer_form zoh and mode proposed_discrete account for it, the offline '
       'runner applies it, and so does the real-time plant_sim (>= 1: the answer to the '
       'sample this many periods old, the last one held when it is late; 0: the newest)',
       low=0, high=10, read_only=True),
    _p('estimator.kind', 'kalman', '', 'Position/velocity estimate fed to the observer and the '
       'laws: kalman (steady-state Kalman filter on the ZOH m-c-k model with a disturbance '
       'state), difference (backward difference + first-order low-pass), measured (the '
       'sensor\'s own velocity; needs sensor.velocity_measured)',
       choices=('kalman', 'difference', 'measured'), read_only=True),
    _p('estimator.position_noise', 0.5e-9, 'm', 'Kalman: position-sensor noise assumed '
       '(standard deviation, incl. quantisation)', low=1e-15, high=1e-3, read_only=True),
    _p('estimator.force_noise', 1e-5, 'N', 'Kalman: force-sensor noise assumed (standard '
       'deviation), enters as input noise', low=0.0, high=10.0, read_only=True),
    _p('estimator.disturbance_rate', 1.0, 'N/s^0.5', 'Kalman: random-walk intensity of the '
       'lumped disturbance state (larger: faster disturbance tracking, noisier velocity)',
       low=1e-6, high=1e6, read_only=True),
    _p('estimator.bandwidth', 2000.0, 'Hz', 'Difference: cut-off of the first-order low-pass '
       'on the backward-difference velocity', low=1.0, high=1e6, read_only=True),
)


def _hysteresis_specs(role: str, prefix: str = 'hysteresis',
                      empty: bool = False) -> tuple[ParamSpec, ...]:
    """Return the five parameters of a generalized PI model (representative defaults)."""
    from piezo_force_control.hysteresis import representative_model, to_params
    defaults = to_params(representative_model(), prefix)
    if empty:
        defaults.update({f'{prefix}.thresholds': [], f'{prefix}.weights': []})
    return (
        _p(f'{prefix}.thresholds', defaults[f'{prefix}.thresholds'], 'V',
           f'{role} play-operator thresholds r_i (r_0 = 0, increasing)', low=0.0),
        _p(f'{prefix}.weights', defaults[f'{prefix}.weights'], 'm/V',
           f'{role} play-operator weights p_i (p_0 > 0, p_i >= 0)', low=0.0),
        _p(f'{prefix}.offset', defaults[f'{prefix}.offset'], 'm', f'{role} output offset q'),
        _p(f'{prefix}.envelope_rate', defaults[f'{prefix}.envelope_rate'], '1/V',
           f'{role} envelope gamma(v) = c + tanh(a (v - c)) / a: rate a (0 = classical PI)'),
        _p(f'{prefix}.envelope_center', defaults[f'{prefix}.envelope_center'], 'V',
           f'{role} envelope centre c'),
    )


AMPLIFIER: tuple[ParamSpec, ...] = (
    _p('voltage_min', -20.0, 'V', 'Lowest amplifier output'),
    _p('voltage_max', 120.0, 'V', 'Highest amplifier output'),
)

PLANT: tuple[ParamSpec, ...] = (
    _p('substeps', 10, '', 'Integration sub-steps per control period', low=1, high=1000,
       read_only=True),
    _p('seed', 0, '', 'Seed of the sensor-noise generator', low=0, read_only=True),
    _p('frame_id', 'piezo_tip', '', 'frame_id of the headers of force and joint_states',
       read_only=True),
    _p('joint_name', 'piezo_z', '', 'Joint name in joint_states', read_only=True),
    _p('initial_voltage', -20.0, 'V', 'Voltage held before the start', read_only=True),
    _p('clock_decimation', 10, '', 'Lockstep publishes /clock every this many steps (and at '
       'the end); 1: every step', low=1, high=100000, read_only=True),
    _p('end_time', 0.0, 's', 'Sim time at which the lockstep run stops (0: never)', low=0.0),
    _p('exit_at_end', False, '', 'Leave the process (exit code 0) when end_time is reached',
       read_only=True),
    _p('startup_timeout', 0.0, 's', 'Exit with code 3 if lockstep has not started after this '
       'wall time (0: wait forever)', low=0.0, read_only=True),
    _p('startup_subscribers', 2, '', 'Subscribers force and joint_states need before lockstep '
       'starts', low=0, high=100, read_only=True),
    _p('resend_timeout', 1.0, 's', 'Wall time without a command after which the plant sends '
       'the current step again (lockstep)', low=0.0, low_open=True),
    _p('wait_for_recorder', False, '', 'Lockstep waits for bag_recorder to keep up',
       read_only=True),
    _p('recorder_window', 40, '', 'Steps the recorder may lag behind (wait_for_recorder)',
       low=1, high=100000),
    _p('deviation.mass', 0.0, '', 'True mass = model.mass * (1 + this)', low=-0.9),
    _p('deviation.damping', 0.0, '', 'True damping = model.damping * (1 + this)', low=-1.0),
    _p('deviation.stiffness', 0.0, '', 'True stiffness = model.stiffness * (1 + this)', low=-0.9),
    _p('environment.stiffness', 2000.0, 'N/m', 'Object stiffness k_e', low=0.0, low_open=True),
    _p('environment.damping', 1.0, 'N s/m', 'Object damping c_e', low=0.0),
    _p('environment.mass', 0.0, 'kg', 'Object mass m_e moving with the tip in contact', low=0.0),
    _p('environment.contact_position', 20e-6, 'm', 'Displacement at which the tip touches'),
    _p('disturbance.amplitude', 0.0, 'N', 'Harmonic input disturbance amplitude', low=0.0),
    _p('disturbance.relative_amplitude', 0.0, '',
       'Extra amplitude as a fraction of the steady control input that holds '
       'disturbance.reference_force', low=0.0),
    _p('disturbance.reference_force', 0.05, 'N',
       'Force whose steady control input sizes disturbance.relative_amplitude', low=0.0),
    _p('disturbance.frequency', 0.0, 'Hz', 'Harmonic input disturbance frequency', low=0.0),
    _p('disturbance.phase', 0.0, 'rad', 'Harmonic input disturbance phase'),
    _p('sensor.force_noise', 1e-5, 'N', 'Force-sensor white noise (standard deviation)',
       low=0.0, high=10.0),
    _p('sensor.force_bias', 0.0, 'N', 'Force-sensor offset', low=-10.0, high=10.0),
    _p('sensor.force_bandwidth', 0.0, 'Hz', 'Force-sensor first-order bandwidth (0: none)',
       low=0.0, high=1e6),
    _p('sensor.position_noise', 0.5e-9, 'm', 'Position-sensor white noise (standard '
       'deviation)', low=0.0, high=1e-3),
    _p('sensor.position_resolution', 0.4e-9, 'm', 'Position-sensor quantisation step (0: '
       'none)', low=0.0, high=1e-3),
    _p('sensor.delay', 0, 'periods', 'Measurement delay: a sample shows the sensors of this '
       'many control periods earlier', low=0, high=100),
    _p('sensor.velocity_measured', False, '', 'The stage measures velocity (exactly); false: '
       'the measured velocity is NaN (not measured)'),
    # Time-varying scenario elements (piezo_sim/disturbances.py); empty: none.
    _p('disturbance.harmonic_amplitudes', [], 'N', 'Extra input harmonics: amplitudes A_i',
       low=0.0),
    _p('disturbance.harmonic_frequencies', [], 'Hz', 'Extra input harmonics: frequencies f_i',
       low=0.0),
    _p('disturbance.harmonic_phases', [], 'rad', 'Extra input harmonics: phases phi_i (empty: '
       'all 0)'),
    _p('disturbance.sweep', [], '', 'Linear frequency sweep added to the input: [amplitude N, '
       'f0 Hz, f1 Hz, start s, duration s] (empty: none)'),
    _p('disturbance.step_times', [], 's', 'Input disturbance steps: from each time on ...'),
    _p('disturbance.step_values', [], 'N', '... this value is added to the input'),
    _p('environment.motion_times', [], 's', 'Object motion: breakpoint times'),
    _p('environment.motion_offsets', [], 'm', 'Object motion: contact-position offsets at '
       'motion_times (linear between; > 0 moves the object away)'),
    _p('environment.stiffness_times', [], 's', 'Object stiffness changes: from each time on ...'),
    _p('environment.stiffness_values', [], 'N/m', '... the object stiffness is this', low=0.0,
       low_open=True),
    _p('sensor.fault', 'none', '', 'Force-sensor fault inside sensor.fault_window: stuck at the '
       'last reading, or an extra offset', choices=('none', 'stuck', 'offset')),
    _p('sensor.fault_window', [], 's', 'Force-sensor fault interval [start, stop]', low=0.0),
    _p('sensor.fault_offset', 0.0, 'N', 'Extra reading of an offset fault'),
)

OBSERVER: tuple[ParamSpec, ...] = (
    _p('observer_gain', 8000.0, '1/s', 'Disturbance-observer bandwidth L (eq. 33)',
       low=0.0, low_open=True),
    _p('observer_form', 'continuous', '', 'continuous: the paper\'s eq. 33 (forward Euler); '
       'zoh: its discrete form on the zero-order-hold model, aware of transport_delay',
       choices=('continuous', 'zoh')),
)

CONTROLLER: tuple[ParamSpec, ...] = (
    _p('mode', 'proposed', '', 'Control law',
       choices=MODES),
    _p('force_setpoint', 0.05, 'N', 'Desired force F_d until a force_setpoint message arrives'),
    _p('desired_mass', 0.01, 'kg', 'Desired impedance mass M_c (eq. 19)', low=0.0,
       low_open=True),
    _p('desired_damping', 8.0, 'N s/m', 'Desired impedance damping C_c (eq. 19)', low=0.0,
       low_open=True),
    _p('sliding_gain', 6000.0, '1/s', 'Sliding-surface gain eta1 (eq. 34)', low=0.0),
    _p('switching_gain', 0.02, 'N', 'Switching gain eta2 (eq. 34)', low=0.0),
    _p('boundary_layer', 1e-5, 'N s', 'Boundary layer eps of sat(S/eps) (Remark 2)',
       low=0.0, low_open=True),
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
    _p('pi.proportional_gain', 1.0, '', 'PI baseline: effort per force error Kp', low=0.0),
    _p('pi.integral_gain', 5000.0, '1/s', 'PI baseline: integral gain Ki', low=0.0),
    _p('pi.antiwindup_gain', 1000.0, '1/s', 'PI baseline: back-calculation gain Kb', low=0.0),
    # LADRC baseline (piezo_force_control/adrc.py); tuned values in config/adrc_tuned.yaml.
    _p('adrc.controller_bandwidth', 2000.0, 'rad/s', 'ADRC baseline: force-loop bandwidth '
       'omega_c; below adrc.observer_bandwidth and 1 / control period', low=0.0, low_open=True),
    _p('adrc.observer_bandwidth', 10000.0, 'rad/s', 'ADRC baseline: extended-state-observer '
       'bandwidth omega_o (discrete poles exp(-omega_o / control_rate))', low=0.0,
       low_open=True, high=1.0e6),
    _p('adrc.input_gain', 1.0e5, '1/s^2', 'ADRC baseline: input gain b0 of F_e\'\' = b0 T + f, '
       'about k_e / (m + m_e)', low=0.0, low_open=True),
    # Safety layer (piezo_force_control/safety.py).
    _p('force_limit', 0.5, 'N', 'Measured force above which the controller latches a fault and '
       'commands safe_voltage until reset_fault; must exceed force_setpoint', low=0.0,
       low_open=True),
    _p('safe_voltage', -20.0, 'V', 'Voltage commanded while a fault is latched (default: full '
       'retract = voltage_min); inside [voltage_min, voltage_max]'),
    _p('watchdog_periods', 100, '', 'Real time: a force, position, velocity or estimate '
       'older than this many control periods (by its stamp) latches the fault',
       low=1, high=1000000),
    _p('watchdog_lockstep_timeout', 2.0, 's', 'Lockstep: wall time without a fresh input after '
       'which the fault latches (sim time stops with the loop); keep it above the plant\'s '
       'resend_timeout', low=0.0, low_open=True, high=3600.0),
    _p('slew_rate', 0.0, 'V/s', 'Largest slope of the voltage command (0: no limit)', low=0.0),
    # Approach and contact supervision (piezo_force_control/contact.py).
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
    _p('contact.servo_bandwidth', 300.0, 'Hz', 'Bandwidth of the approach/retract position '
       'servo', low=0.0, low_open=True),
    # Setpoint profile (piezo_force_control/profiles.py).
    _p('profile.times', [], 's', 'Setpoint profile breakpoint times from the first controlled '
       'step (non-decreasing; equal neighbours make a step; empty: constant force_setpoint)',
       low=0.0),
    _p('profile.forces', [], 'N', 'Setpoint profile forces at profile.times (linear between, '
       'end values held)', low=0.0),
    _p('profile.sine_amplitude', 0.0, 'N', 'Sine added to the profile (alone: around '
       'force_setpoint)', low=0.0),
    _p('profile.sine_frequency', 0.0, 'Hz', 'Frequency of the profile sine', low=0.0),
    _p('profile.max_rate', 5.0, 'N/s', 'Fastest force ramp the stage follows: a profile '
       'ramping faster is rejected', low=0.0, low_open=True),
)


BRIDGE: tuple[ParamSpec, ...] = (
    # stage_bridge (piezo_force_control/hardware/, nodes/bridge_node.py): a real or emulated
    # stage in real time.
    _p('driver', 'pi_gcs', '', 'Stage driver: pi_gcs (PI GCS controller over TCP), sim (the '
       'simulated plant in real time, in process); pi_gcs+netft: force from a Net F/T RDT '
       'stream',
       choices=('pi_gcs', 'sim', 'pi_gcs+netft'), read_only=True),
    _p('control_rate', 1000.0, 'Hz', 'Wall-clock loop rate: one sample read, published and one '
       'voltage written per period', low=1.0, high=20000.0, read_only=True),
    _p('axis', 'z', '', 'Axis of the `force` WrenchStamped that carries the contact force',
       choices=('x', 'y', 'z'), read_only=True),
    _p('frame_id', 'piezo_tip', '', 'frame_id of the force and joint_states headers',
       read_only=True),
    _p('joint_name', 'piezo_axis', '', 'Name of the stage axis in joint_states',
       read_only=True),
    _p('voltage_min', -20.0, 'V', 'Lowest voltage the bridge applies; must lie inside the '
       "device's output range", read_only=True),
    _p('voltage_max', 120.0, 'V', 'Highest voltage the bridge applies; must lie inside the '
       "device's output range", read_only=True),
    _p('safe_voltage', -20.0, 'V', 'Voltage on start, on shutdown, on a device error and when '
       'no fresh command arrives (default: full retract); inside [voltage_min, voltage_max]',
       read_only=True),
    _p('command_timeout', 0.05, 's', 'Watchdog: a command older than this (receipt time) is '
       'replaced by safe_voltage', low=0.0, low_open=True, high=10.0, read_only=True),
    _p('transport_delay', 0, 'periods', 'Command gate: 0 applies the newest command as soon as '
       'it is in (the delay jitters with its latency); D >= 1 applies, at each period, the '
       'command answering the sample read D periods before, exactly, and holds the last one '
       'when it has not come (counted as missed); set it to the controller\'s transport_delay',
       low=0, high=10, read_only=True),
    _p('duration', 0.0, 's', 'Leave with exit code 0 after this wall time (0: run until a '
       'signal)', low=0.0, read_only=True),
    _p('startup_subscribers', 0, '', 'Hold the safe voltage and publish nothing until force '
       'and joint_states have this many subscribers each (0: start at once); duration counts '
       'from then', low=0, high=100, read_only=True),
    _p('reconnect_attempts', 0, '', 'Reconnections tried after a lost connection before the '
       'node exits with code 4 (0: exit at once)', low=0, high=1000, read_only=True),
    _p('reconnect_period', 0.5, 's', 'Wait before each reconnection attempt', low=0.0,
       high=60.0, read_only=True),
    _p('host', '127.0.0.1', '', 'pi_gcs: address of the controller', read_only=True),
    _p('port', 50000, '', 'pi_gcs: TCP port of the controller (PI: 50000)', low=1, high=65535,
       read_only=True),
    _p('connect_timeout', 2.0, 's', 'pi_gcs: longest wait for the TCP connection', low=0.0,
       low_open=True, high=60.0, read_only=True),
    _p('reply_timeout', 0.2, 's', 'pi_gcs: longest wait for an answer (then the connection '
       'counts as lost)', low=0.0, low_open=True, high=60.0, read_only=True),
    _p('stage_axis', '1', '', 'pi_gcs: GCS axis identifier; must be one of SAI?',
       read_only=True),
    _p('output_channel', 1, '', 'pi_gcs: piezo output channel of the axis (VMI?/VMA?)',
       low=1, high=64, read_only=True),
    _p('position_unit', 'um', '', 'pi_gcs: position unit the controller must report (PUN?)',
       choices=('um', 'nm', 'mm', 'm'), read_only=True),
    _p('force_channel', 1, '', 'pi_gcs: analog input line of the force sensor (TAV?)', low=1,
       high=64, read_only=True),
    _p('force_gain', 0.1, 'N/V', 'pi_gcs: force = force_gain * TAV? + force_offset',
       read_only=True),
    _p('force_offset', 0.0, 'N', 'pi_gcs: force at 0 V on the analog input', read_only=True),
    _p('netft.host', '127.0.0.1', '', '+netft: address of the Net F/T sensor', read_only=True),
    _p('netft.port', 49152, '', '+netft: RDT UDP port (ATI: 49152)', low=1, high=65535,
       read_only=True),
    _p('netft.axis', 'z', '', '+netft: sensor force component that is the contact force',
       choices=('x', 'y', 'z'), read_only=True),
    _p('netft.counts_per_force', 1000000.0, 'counts/N', '+netft: calibration of the RDT '
       'counts (netftapi2.xml cfgcpf)', low=0.0, low_open=True, read_only=True),
    _p('netft.bias', 0.0, 'N', '+netft: force subtracted from the sensor value',
       read_only=True),
    _p('netft.max_age', 0.01, 's', '+netft: a force older than this is stale and the sample is '
       'not published', low=0.0, low_open=True, high=10.0, read_only=True),
    _p('sim.params_file', '', '', 'sim: plant_sim params file of the simulated stage (empty: '
       "plant_sim's defaults at 10 kHz)", read_only=True),
)


EXCITE: tuple[ParamSpec, ...] = (
    _p('excite.sine_duration', 3.0, 's', 'Excitation: decaying sine (hysteresis loops) duration',
       low=0.0, high=3600.0),
    _p('excite.sine_frequency', 1.0, 'Hz', 'Excitation: decaying sine frequency (keep it far '
       'below the resonance: quasi-static)', low=0.0, low_open=True, high=100.0),
    _p('excite.sine_final_fraction', 0.1, '', 'Excitation: sine amplitude at its end as a '
       'fraction of the half span (linear decay)', low=0.0, high=1.0),
    _p('excite.step_duration', 0.2, 's', 'Excitation: duration of the steps', low=0.0,
       high=3600.0),
    _p('excite.step_hold', 0.025, 's', 'Excitation: hold time of each step level', low=0.0,
       low_open=True),
    _p('excite.step_amplitude', 10.0, 'V', 'Excitation: step half height around '
       'excite.dynamic_offset', low=0.0),
    _p('excite.dynamic_offset', 50.0, 'V', 'Excitation: voltage the steps and the chirp are '
       'centred on'),
    _p('excite.chirp_duration', 1.0, 's', 'Excitation: logarithmic chirp (dynamics) duration',
       low=0.0, high=3600.0),
    _p('excite.chirp_start', 20.0, 'Hz', 'Excitation: chirp start frequency', low=0.0,
       low_open=True),
    _p('excite.chirp_stop', 2000.0, 'Hz', 'Excitation: chirp stop frequency (above the '
       'resonance, below control_rate / 2)', low=0.0, low_open=True),
    _p('excite.chirp_amplitude', 5.0, 'V', 'Excitation: chirp amplitude', low=0.0),
    _p('excite.command_subscribers', 1, '', 'Excitation: subscribers `command` needs (the plant, '
       '+1 for a recorder) before the first sample is answered; earlier samples are dropped, '
       'so a recording starts with the excitation', low=0, high=100, read_only=True),
    _p('excite.force_limit', 1.0, 'N', 'Excitation: measured force above which the excitation '
       'latches voltage_min (full retract) for the rest of the run', low=0.0, low_open=True),
)


def _recorder_specs() -> tuple[ParamSpec, ...]:
    from piezo_force_control import topics
    return (
        _p('bag_path', '', '', 'Output bag folder (required; must not exist yet)', read_only=True),
        _p('storage', 'mcap', '', 'rosbag2 storage plugin', choices=('mcap', 'sqlite3'),
           read_only=True),
        _p('topics', [t.name for t in topics.ALL], '', 'Topics to record: names of '
           "piezo_force_control.topics (relative ones resolved in the node's namespace) or "
           "'name:package/msg/Type'", read_only=True),
        _p('qos_depth', 1000, 'messages', 'History depth of the subscriptions; keep it above '
           "the plant's recorder_window + progress_every", low=1, high=100000, read_only=True),
        _p('progress_every', 10, 'steps', 'Publish recorder/recorded_time every this many '
           'recorded steps', low=1, high=100000, read_only=True),
        _p('progress_period', 0.1, 's', 'Heartbeat period of recorder/recorded_time (wall '
           'time)', low=0.001, high=10.0, read_only=True),
        _p('flush_period', 0.5, 's', 'Wall time between two flushes to disk, what a SIGKILL '
           'loses at most (0: flush only at close)', low=0.0, high=3600.0, read_only=True),
        _p('batch_delay', 0.0, 's', 'Wait after a wake-up before taking the queued messages, '
           'so that one wake-up takes a whole step (0: take at once)', low=0.0, high=0.1,
           read_only=True),
        _p('stamp', 'step', '', 'Bag timestamps: step (sim time of the lockstep step of the '
           'message, from the force header stamps) or receipt (node clock when taken)',
           choices=('step', 'receipt'), read_only=True),
        _p('scenario', '', '', 'Scenario name written into the bag metadata (custom_data)',
           read_only=True),
        _p('controller', '', '', 'Controller name written into the bag metadata (custom_data)',
           read_only=True),
        _p('wait_for_controller', False, '', 'Report ready (recorded_time) only once '
           "force_controller's mode and setpoint are in the bag metadata (at most 10 s), so "
           'that a short lockstep run cannot end before', read_only=True),
    )


NODES: dict[str, tuple[ParamSpec, ...]] = {}


def _build_nodes() -> None:
    NODES[NODE_PLANT] = (SHARED + AMPLIFIER + PLANT + _hysteresis_specs('True stage')
                         + _hysteresis_specs('Ground truth only: the controller\'s identified',
                                             'reference_hysteresis', empty=True))
    NODES[NODE_OBSERVER] = SHARED + OBSERVER
    NODES[NODE_RECORDER] = _recorder_specs()
    NODES[NODE_CONTROLLER] = (SHARED + AMPLIFIER + CONTROLLER
                              + _hysteresis_specs('Identified (compensation)'))
    NODES[NODE_BRIDGE] = BRIDGE
    NODES[NODE_EXCITE] = (tuple(s for s in SHARED if not s.name.startswith('model.'))
                          + AMPLIFIER + EXCITE)


def specs(node: str) -> dict[str, ParamSpec]:
    """Return the parameter table of ``node`` by name."""
    if not NODES:
        _build_nodes()
    try:
        return {spec.name: spec for spec in NODES[node]}
    except KeyError:
        raise KeyError(f'no parameter table for node {node!r}; known: {", ".join(NODES)}')


def defaults(node: str) -> dict[str, ParamValue]:
    """Return ``{name: default}`` for ``node``."""
    return {name: spec.default for name, spec in specs(node).items()}


def cross_check(node: str, values: Mapping[str, Any]) -> None:
    """Raise :class:`ParameterError` if a complete value set is inconsistent."""
    rate = values.get('control_rate')
    if 'voltage_min' in values and not values['voltage_min'] < values['voltage_max']:
        raise ParameterError('voltage_min', values['voltage_min'],
                             f'must be below voltage_max = {values["voltage_max"]} V')
    if node == NODE_OBSERVER and values.get('observer_form', 'continuous') == 'continuous':
        limit = 2.0 * rate
        if not values['observer_gain'] < limit:
            raise ParameterError('observer_gain', values['observer_gain'],
                                 f'the discrete observer diverges for L >= 2 * control_rate '
                                 f'= {limit:g} 1/s')
    if node == NODE_EXCITE:
        from piezo_force_control.excitation import Excitation
        nyquist = 0.5 * rate
        if not values['excite.chirp_stop'] < nyquist:
            raise ParameterError('excite.chirp_stop', values['excite.chirp_stop'],
                                 f'must stay below control_rate / 2 = {nyquist:g} Hz')
        try:
            Excitation.from_params(values)
        except ValueError as error:
            raise ParameterError('excite.dynamic_offset', values['excite.dynamic_offset'],
                                 str(error))
    if node == NODE_CONTROLLER:
        if not values['force_limit'] > values['force_setpoint']:
            raise ParameterError('force_limit', values['force_limit'],
                                 f'must exceed force_setpoint = {values["force_setpoint"]:g} N')
        low, high = values['voltage_min'], values['voltage_max']
        if not low <= values['safe_voltage'] <= high:
            raise ParameterError('safe_voltage', values['safe_voltage'],
                                 f'must lie inside the amplifier range [voltage_min, '
                                 f'voltage_max] = [{low:g}, {high:g}] V')
        from piezo_force_control.profiles import check as check_profile
        reason = check_profile(values)
        if reason is not None:
            raise ParameterError('profile.forces', values['profile.forces'], reason)
        from piezo_force_control.contact import check as check_contact
        reason = check_contact(values)
        if reason is not None:
            raise ParameterError('contact.detect_force', values['contact.detect_force'], reason)
        linear_rate = values['sliding_gain'] + values['switching_gain'] / values['boundary_layer']
        limit = 2.0 * rate
        if values['mode'] == 'proposed_discrete':
            from piezo_force_control.discrete_law import discrete_sliding_limit
            delay = values.get('transport_delay', 0)
            limit = discrete_sliding_limit(1.0 / rate, delay)
            if not linear_rate < limit:
                raise ParameterError('sliding_gain', values['sliding_gain'],
                                     f'sliding_gain + switching_gain / boundary_layer = '
                                     f'{linear_rate:g} 1/s must stay below {limit:g} 1/s '
                                     f'(discrete form, transport_delay {delay}) or the '
                                     'sliding loop diverges')
        if not linear_rate < limit:
            raise ParameterError('sliding_gain', values['sliding_gain'],
                                 f'sliding_gain + switching_gain / boundary_layer = '
                                 f'{linear_rate:g} 1/s must stay below 2 * control_rate = '
                                 f'{limit:g} 1/s or the sliding loop diverges')
        _check_adrc(values, rate)
    if node == NODE_BRIDGE:
        low, high = values['voltage_min'], values['voltage_max']
        if not low <= values['safe_voltage'] <= high:
            raise ParameterError('safe_voltage', values['safe_voltage'],
                                 f'must lie inside [voltage_min, voltage_max] = '
                                 f'[{low:g}, {high:g}] V')
        held = values['transport_delay'] / rate
        if not values['command_timeout'] > held:
            raise ParameterError('command_timeout', values['command_timeout'],
                                 f'must exceed transport_delay / control_rate = {held:g} s, '
                                 'or every delayed command is stale when applied')
        if values['force_gain'] == 0.0 or not math.isfinite(values['force_gain']):
            raise ParameterError('force_gain', values['force_gain'], 'must be finite, not 0')
    from piezo_force_control.hysteresis import from_params
    for prefix in ('hysteresis', 'reference_hysteresis'):
        weights = values.get(prefix + '.weights')
        if weights is None or (prefix != 'hysteresis' and not weights):
            continue
        try:
            from_params(values, prefix)
        except ValueError as error:
            raise ParameterError(prefix + '.weights', weights, str(error))


def _check_adrc(values: Mapping[str, Any], rate: float) -> None:
    """Bandwidth separation and the discrete loop's bound ``omega_c / control_rate < 1``."""
    from piezo_force_control.adrc import controller_stability_limit
    wc = values['adrc.controller_bandwidth']
    wo = values['adrc.observer_bandwidth']
    limit = controller_stability_limit(1.0 / rate)
    if not wc < wo:
        raise ParameterError('adrc.controller_bandwidth', wc,
                             f'must stay below adrc.observer_bandwidth = {wo:g} rad/s')
    if not wc < limit:
        raise ParameterError('adrc.controller_bandwidth', wc,
                             f'the discrete ADRC loop diverges for omega_c * period >= 1, '
                             f'omega_c >= {limit:g} rad/s at control_rate = {rate:g} Hz')


def validate(node: str, values: Mapping[str, Any]) -> dict[str, ParamValue]:
    """Check every value of a complete set and the cross-checks; return the checked set."""
    table = specs(node)
    unknown = set(values) - set(table)
    if unknown:
        name = sorted(unknown)[0]
        raise ParameterError(name, values[name], f'is not a parameter of {node}')
    checked = {name: table[name].check(value) for name, value in values.items()}
    cross_check(node, checked)
    return checked


def _flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def _is_wildcard(section: str) -> bool:
    return section in ('/**', '**')


def read_params_file(path: str | os.PathLike, node: str) -> list[tuple[str, dict[str, Any]]]:
    """
    Return ``[(section, flat parameters)]`` of the sections of a params file for ``node``.

    Sections ``/**``, ``node``, ``/node`` and ``/<namespace>/node`` apply, in file order,
    later ones winning, as the ROS 2 params-file rules do for a node in any namespace.
    """
    with open(path, encoding='utf-8') as stream:
        tree = yaml.safe_load(stream) or {}
    if not isinstance(tree, Mapping):
        raise ValueError(f'{path}: a params file maps node names to ros__parameters')
    sections = []
    for section, body in tree.items():
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise ValueError(f'{path}: section {section!r} has no ros__parameters')
        name = str(section)
        if _is_wildcard(name) or name in (node, '/' + node) or name.endswith('/' + node):
            sections.append((name, _flatten(body['ros__parameters'] or {})))
    return sections


def load_params(node: str, files: Iterable[str | os.PathLike] = (),
                overrides: Mapping[str, Any] | None = None) -> dict[str, ParamValue]:
    """
    Return the validated parameter set of ``node``: defaults, then files, then overrides.

    An integer for a double parameter is taken as that double, as the nodes do it. A name in
    a ``/**`` section that ``node`` does not have is meant for another node and skipped; in a
    section for ``node`` itself it is an error (a typo that ROS would silently ignore).
    """
    values = defaults(node)
    table = specs(node)
    for path in files:
        for section, flat in read_params_file(path, node):
            for name, value in flat.items():
                if name in table:
                    values[name] = value
                elif not _is_wildcard(section):
                    raise ParameterError(name, value, f'in {path} section {section} is not a '
                                         f'parameter of {node}')
    values.update(overrides or {})
    return validate(node, values)


def markdown_table() -> str:
    """Return the README's parameter table (every node) as Markdown."""
    if not NODES:
        _build_nodes()
    lines = ['| node | parameter | default | unit | range | description |',
             '| --- | --- | --- | --- | --- | --- |']
    for node, table in NODES.items():
        for spec in table:
            default = spec.default
            if isinstance(default, list):
                default = f'[{len(default)} values]'
            low = '' if spec.low is None else (('(' if spec.low_open else '[') + f'{spec.low:g}')
            high = '' if spec.high is None else f'{spec.high:g}]'
            bounds = f'{low or "(-inf"}, {high or "inf)"}' if (low or high) else ''
            if spec.choices:
                bounds = ' \\| '.join(spec.choices)
            flag = ' (read-only)' if spec.read_only else ''
            lines.append(f'| {node} | `{spec.name}` | {default!r} | {spec.unit} | {bounds} '
                         f'| {spec.description}{flag} |')
    return '\n'.join(lines)
