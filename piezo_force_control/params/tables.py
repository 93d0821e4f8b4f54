"""
The parameter tables of the control side: shared, amplifier, hysteresis, observer, controller.

Rows are :func:`~.spec.p` calls (name, default, unit, description, range); a node's table is
a concatenation of these tuples (:mod:`.registry`). A component's rows are declared next to
it, as ``PARAMS`` of its module (the estimator, the observer, the safety layer, the watchdog,
contact, the model check, the setpoint, its profile, the slew limit, the plan), and the
control laws' own rows in their modules, which reach the ``force_controller`` table through
the law registry (:mod:`piezo_force_control.laws.registry`, :func:`controller_specs`); what
is left here is what several components share (rate, model, delay, amplifier, hysteresis).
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

_SHARED: tuple[ParamSpec, ...] = (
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
)


def shared() -> tuple[ParamSpec, ...]:
    """Return the rows of every loop node: rate, lockstep, axis, model, delay, estimator."""
    from piezo_force_control.estimation import state
    return _SHARED + state.PARAMS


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


def observer() -> tuple[ParamSpec, ...]:
    """Return the observer's own rows (declared in :mod:`~piezo_force_control.estimation`)."""
    from piezo_force_control.estimation import observer_zoh
    return observer_zoh.PARAMS


def controller() -> tuple[ParamSpec, ...]:
    """
    Return the rows of ``force_controller`` that are no law's own, each declared by its owner.

    The owners import :mod:`.spec`, so they are imported here when the tables are built, not
    when this module is (:func:`controller_specs` adds the laws' rows).
    """
    from piezo_force_control.laws import slew
    from piezo_force_control.loop import profiles, setpoint, timing
    from piezo_force_control.supervision import contact, fallback, safety, watchdog
    return (setpoint.PARAMS + safety.PARAMS + watchdog.PARAMS + slew.PARAMS + fallback.PARAMS
            + timing.PARAMS + contact.PARAMS + profiles.PARAMS)


def controller_specs(modes: Sequence[str],
                     law_specs: Sequence[ParamSpec]) -> tuple[ParamSpec, ...]:
    """
    Return the ``force_controller`` rows: the law selectors, the laws' rows, :func:`controller`.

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
    ) + controller()
