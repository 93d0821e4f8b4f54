"""
The simulated plant's parameter table (node ``plant_sim``), registered with the control side.

The control side (``piezo_force_control.params``) declares its own nodes only; this module adds
the simulator's: the shared and amplifier rows, the :data:`PLANT` rows (true stage,
environment, disturbances, sensors, lockstep), the true stage's hysteresis and the
ground-truth copy of the controller's identified one. :func:`register` gives the table and
its cross-check to :func:`piezo_force_control.params.register_node`; it runs through the
extension entry point (``setup.py``) and on import of ``piezo_sim``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from piezo_force_control import params
from piezo_force_control.params.spec import p as _p, ParamSpec

NODE_PLANT = params.NODE_PLANT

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
    _p('startup_timeout', 0.0, 's', 'Exit with code 3 if the run has not started after this '
       'wall time (0: wait forever)', low=0.0, read_only=True),
    _p('startup_subscribers', 2, '', 'Subscribers force and joint_states need before the run '
       'starts (lockstep or real time; a command publisher too)', low=0, high=100,
       read_only=True),
    _p('end_of_run_subscribers', 0, '', 'Subscribers end_of_run needs too before the run '
       'starts (bringup sets its own listener and the controller); 0: none', low=0, high=100,
       read_only=True),
    _p('resend_timeout', 1.0, 's', 'Wall time without a command after which the plant sends '
       'the current step again (lockstep)', low=0.0, low_open=True),
    _p('wait_for_recorder', False, '', 'Lockstep waits for bag_recorder to keep up; real '
       'time waits for it to be ready (recorder/recorded_time) before the first tick',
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
    # Time-varying scenario elements (piezo_sim/plant/disturbances.py); empty: none.
    _p('disturbance.harmonic_amplitudes', [], 'N', 'Extra input harmonics: amplitudes A_i',
       low=0.0, group='disturbance.harmonics'),
    _p('disturbance.harmonic_frequencies', [], 'Hz', 'Extra input harmonics: frequencies f_i',
       low=0.0, group='disturbance.harmonics'),
    _p('disturbance.harmonic_phases', [], 'rad', 'Extra input harmonics: phases phi_i (empty: '
       'all 0)', group='disturbance.harmonics'),
    _p('disturbance.sweep', [], '', 'Linear frequency sweep added to the input: [amplitude N, '
       'f0 Hz, f1 Hz, start s, duration s] (empty: none)'),
    _p('disturbance.step_times', [], 's', 'Input disturbance steps: from each time on ...',
       group='disturbance.steps'),
    _p('disturbance.step_values', [], 'N', '... this value is added to the input',
       group='disturbance.steps'),
    _p('environment.motion_times', [], 's', 'Object motion: breakpoint times',
       group='environment.motion'),
    _p('environment.motion_offsets', [], 'm', 'Object motion: contact-position offsets at '
       'motion_times (linear between; > 0 moves the object away)', group='environment.motion'),
    _p('environment.stiffness_times', [], 's', 'Object stiffness changes: from each time on ...',
       group='environment.stiffness_changes'),
    _p('environment.stiffness_values', [], 'N/m', '... the object stiffness is this', low=0.0,
       low_open=True, group='environment.stiffness_changes'),
    _p('sensor.fault', 'none', '', 'Force-sensor fault inside sensor.fault_window: stuck at the '
       'last reading, or an extra offset', choices=('none', 'stuck', 'offset'),
       group='sensor.fault'),
    _p('sensor.fault_window', [], 's', 'Force-sensor fault interval [start, stop]', low=0.0,
       group='sensor.fault'),
    _p('sensor.fault_offset', 0.0, 'N', 'Extra reading of an offset fault'),
)


def plant_table() -> tuple[ParamSpec, ...]:
    """Return the ``plant_sim`` table: shared, amplifier, plant and both hysteresis sets."""
    return (params.shared() + params.AMPLIFIER + PLANT + params.hysteresis_specs('True stage')
            + params.hysteresis_specs('Ground truth only: the controller\'s identified',
                                      'reference_hysteresis', empty=True)
            + params.REALTIME)


_SCHEDULED = ('disturbance.harmonics', 'disturbance.sweep', 'disturbance.step_times',
              'environment.motion_times', 'environment.stiffness_times',
              'environment.stiffness_values', 'sensor.fault_window')


def check(values: Mapping[str, Any]) -> None:
    """
    Cross-check of the plant: a non-empty ground-truth hysteresis must be valid.

    And the time-varying elements (:mod:`piezo_sim.plant.disturbances`) must build: lists of one
    group of equal length, breakpoints that never decrease.
    """
    if values.get('reference_hysteresis.weights'):
        params.check_hysteresis(values, 'reference_hysteresis')
    from piezo_sim.plant import disturbances
    for build in (disturbances.input_disturbance, disturbances.environment_schedule,
                  disturbances.sensor_fault):
        try:
            build(values)
        except ValueError as error:
            name = next((n for n in _SCHEDULED if n in str(error)), 'disturbance.harmonics')
            name = 'disturbance.harmonic_amplitudes' if name == 'disturbance.harmonics' else name
            raise params.ParameterError(name, values[name], str(error))


def register() -> None:
    """Register the ``plant_sim`` table and its check with the control side."""
    params.register_node(NODE_PLANT, plant_table, check)
