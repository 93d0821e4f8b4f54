"""
The parameter tables of the control side: shared, amplifier, hysteresis, observer, controller.

Rows are :func:`~.spec.p` calls (name, default, unit, description, range); a node's table is
a concatenation of these tuples (:mod:`.registry`). The control laws' own rows are declared in
their modules and reach the ``force_controller`` table through the law registry
(:mod:`piezo_force_control.laws.registry`, :func:`controller_specs`).
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from piezo_force_control.params.spec import p as _p, ParamSpec
from piezo_force_control.supervision.fallback import OFF as NO_FALLBACK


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
    # Transport delay and state estimation (piezo_force_control/estimation/state.py): shared, so
    # that the observer and the controller run the same estimator on the same inputs.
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


REALTIME: tuple[ParamSpec, ...] = (
    # Scheduling of the real-time loop processes (piezo_force_control/scheduling.py): plant_sim,
    # stage_bridge, disturbance_observer and force_controller; applied once after start-up.
    _p('realtime_priority', 0, '', 'SCHED_FIFO priority (1-99) of every thread of the node\'s '
       'process in real time (lockstep false; stage_bridge always), as ros2_control\'s '
       'controller manager; 0: the default policy. Refused by the OS (EPERM: not root, no '
       'CAP_SYS_NICE or RLIMIT_RTPRIO): a warning, the node runs on under the default policy',
       low=0, high=99, read_only=True),
    _p('lock_memory', False, '', 'Real time: mlockall with MCL_CURRENT, MCL_FUTURE and '
       'MCL_ONFAULT: touched pages stay in RAM; refused: a warning', read_only=True),
    _p('gc_freeze', False, '', 'Real time: gc.freeze() after start-up, so that a full garbage '
       'collection in the loop scans only the objects created since', read_only=True),
)


def hysteresis_specs(role: str, prefix: str = 'hysteresis',
                     empty: bool = False) -> tuple[ParamSpec, ...]:
    """Return the five parameters of a generalized PI model (representative defaults)."""
    from piezo_force_control.hysteresis import representative_model, to_params
    defaults = to_params(representative_model(), prefix)
    if empty:
        defaults.update({f'{prefix}.thresholds': [], f'{prefix}.weights': []})
    return (
        _p(f'{prefix}.thresholds', defaults[f'{prefix}.thresholds'], 'V',
           f'{role} play-operator thresholds r_i (r_0 = 0, increasing)', low=0.0,
           group=prefix),
        _p(f'{prefix}.weights', defaults[f'{prefix}.weights'], 'm/V',
           f'{role} play-operator weights p_i (p_0 > 0, p_i >= 0)', low=0.0, group=prefix),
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

OBSERVER: tuple[ParamSpec, ...] = (
    _p('observer_gain', 8000.0, '1/s', 'Disturbance-observer bandwidth L (eq. 33)',
       low=0.0, low_open=True),
    _p('observer_form', 'continuous', '', 'continuous: the paper\'s eq. 33 (forward Euler); '
       'zoh: its discrete form on the zero-order-hold model, aware of transport_delay',
       choices=('continuous', 'zoh')),
)

CONTROLLER: tuple[ParamSpec, ...] = (
    # The rows of force_controller that are no law's own (controller_specs adds those).
    _p('force_setpoint', 0.05, 'N', 'Desired force F_d until a force_setpoint message arrives'),
    # Safety layer (piezo_force_control/supervision/safety.py).
    _p('force_limit', 0.5, 'N', 'Measured force above which the controller latches a fault and '
       'commands safe_voltage until reset_fault; must exceed force_setpoint', low=0.0,
       low_open=True),
    _p('safe_voltage', -20.0, 'V', 'Voltage commanded while a fault is latched (default: full '
       'retract = voltage_min); inside [voltage_min, voltage_max]'),
    # The watchdog rule (watchdog.Watchdog): an input (force, position, velocity, estimate) is
    # stale when no value with a newer stamp has been received for longer than T, by receipt
    # time on the wall clock; T = watchdog_lockstep_timeout in lockstep, else
    # max(watchdog_periods / control_rate, watchdog_min_time).
    _p('watchdog_periods', 100, 'periods', 'Real time: a force, position, velocity or estimate '
       'with no new message (newer stamp, by receipt time) for both this many control periods '
       'and watchdog_min_time latches the fault: T = max(watchdog_periods / control_rate, '
       'watchdog_min_time) s; late messages that keep coming are not stale',
       low=1, high=1000000),
    _p('watchdog_min_time', 0.5, 's', 'Real time: wall-time floor of the watchdog timeout T '
       '(see watchdog_periods), above the process stalls the loop rides through; a stopped '
       'input is found between T and T plus one watchdog check interval (T / 2 within '
       '[1 ms, 0.1 s]) after its last message arrived, while the controller runs (0: '
       'periods only)',
       low=0.0, high=3600.0),
    _p('watchdog_lockstep_timeout', 2.0, 's', 'Lockstep: wall time without a new message (newer '
       'stamp, by receipt time) of an input after which the fault latches (sim time stops '
       'with the loop); keep it above the plant\'s resend_timeout', low=0.0, low_open=True,
       high=3600.0),
    _p('slew_rate', 0.0, 'V/s', 'Largest slope of the voltage command (0: no limit)', low=0.0),
    # Model check (piezo_force_control/supervision/fallback.py): a failed model hands over to
    # fallback.mode (controller_specs).
    _p('fallback.threshold', 0.25, 'N', 'Model check: RMS change of the disturbance estimate '
       'per period, over fallback.window periods, above which the model counts as failed',
       low=0.0, low_open=True),
    _p('fallback.window', 10, 'periods', 'Model check: periods of that RMS', low=2,
       high=100000),
    _p('plan_periods', 0, 'periods', 'Real time: each answer also carries the law\'s own '
       'commands for this many periods after it (topic command_plan), which a stage plays '
       'when an answer is late instead of holding the last command; only proposed_discrete '
       'plans (0: no plan)', low=0, high=1000),
    # Approach and contact supervision (piezo_force_control/supervision/contact.py).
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
    # Setpoint profile (piezo_force_control/loop/profiles.py).
    _p('profile.times', [], 's', 'Setpoint profile breakpoint times from the first controlled '
       'step (non-decreasing; equal neighbours make a step; empty: constant force_setpoint)',
       low=0.0, group='profile'),
    _p('profile.forces', [], 'N', 'Setpoint profile forces at profile.times (linear between, '
       'end values held)', low=0.0, group='profile'),
    _p('profile.sine_amplitude', 0.0, 'N', 'Sine added to the profile (alone: around '
       'force_setpoint)', low=0.0),
    _p('profile.sine_frequency', 0.0, 'Hz', 'Frequency of the profile sine', low=0.0),
    _p('profile.max_rate', 5.0, 'N/s', 'Fastest force ramp the stage follows: a profile '
       'ramping faster is rejected', low=0.0, low_open=True),
)


def controller_specs(modes: Sequence[str],
                     law_specs: Sequence[ParamSpec]) -> tuple[ParamSpec, ...]:
    """
    Return the ``force_controller`` rows: the law selectors, the laws' rows, :data:`CONTROLLER`.

    Parameters
    ----------
    modes : sequence of str
        The registered laws' names: the choices of ``mode`` and ``fallback.mode``.
    law_specs : sequence of ParamSpec
        The registered laws' own rows, each once.

    """
    modes = tuple(modes)
    return (
        _p('mode', 'proposed', '', 'Control law',
           choices=modes),
        # Model check (piezo_force_control/supervision/fallback.py): a failed model hands over to
        # a fallback.
        _p('fallback.mode', NO_FALLBACK, '', 'Law the loop hands over to (bumpless) when the '
           'model check fails, until mode or a fallback parameter is set again (none: no check)',
           choices=(NO_FALLBACK,) + modes),
        *law_specs,
    ) + CONTROLLER
