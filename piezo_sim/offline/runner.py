"""
Offline closed loop: the same step objects the ROS nodes use, wired in one process.

One control period k (the lockstep order of the ROS nodes, see ``plant_node``):

1. the plant samples its sensors at t_k (stamp t_k);
2. the controller's loop estimates (x_hat_k, v_hat_k) from the measured position (and force
   F_{k-1}, effort T_{k-1}: :mod:`piezo_force_control.estimation.state`), completes d_hat_k from
   the observer's terms (sent after step k-1) and returns T_k and v_k = H^-1(T_k / k);
3. the plant holds v_k over [t_{k+D}, t_{k+D+1}], D = ``transport_delay`` (0: at once, as in
   lockstep; before the first command arrives it holds its voltage); the observer's loop runs
   the same estimator on the same inputs, integrates its observer with sample k and T_k and
   returns the terms of d_hat_{k+1}.

Both loops are the nodes' own objects (``ControlLoop``, ``ObserverLoop``), fed the same
stamped values the nodes receive.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
import os
from typing import Any

import numpy as np

from piezo_force_control import params
from piezo_force_control.estimation.observer_zoh import Observer
from piezo_force_control.evaluation.trace import Trace
from piezo_force_control.laws.chain import ForceController
from piezo_force_control.loop.control_loop import ControlLoop
from piezo_force_control.loop.observer_loop import ObserverLoop
from piezo_force_control.loop.protocol import CommandGate
from piezo_force_control.resources import config_path
from piezo_sim.plant.config import config_from_params
from piezo_sim.plant.simulator import PiezoPlant

SCENARIOS = ('nominal', 'deviation_20', 'disturbance_1hz', 'disturbance_20hz')
"""The paper's four scenarios; each has ``config/scenarios/<id>.yaml``."""

TASK_SCENARIOS = ('setpoint_step', 'setpoint_ramp', 'load_hold_unload', 'setpoint_sine',
                  'contact_loss', 'stiffness_change', 'disturbance_multi', 'disturbance_sweep',
                  'disturbance_steps', 'sensor_stuck', 'sensor_offset', 'approach')
"""Force-task scenarios (profiles, moving or changing objects, richer disturbances, faults)."""

TASK_DURATION = 0.6
"""Sim time (s) of a task-scenario run: its events lie in the window [0.3, 0.6) s."""

TASK_CONTROLLERS = ('proposed', 'proposed_2dof', 'pi')
"""Controllers the report compares on the task scenarios."""

SEPARATION_SCENARIOS = ('contact_loss', 'separation_fast', 'separation_slow', 'separation_large',
                        'separation_out_of_reach', 'separation_harder', 'separation_softer')
"""Contact lost and regained (the object moves away and back; contact supervision on)."""

SEPARATION_CONTROLLERS = ('proposed', 'proposed_discrete', 'proposed_2dof', 'pi', 'adrc')
"""Controllers the report compares on the separation scenarios."""

ALL_SCENARIOS = SCENARIOS + TASK_SCENARIOS + SEPARATION_SCENARIOS[1:]
"""Every scenario file under ``config/scenarios/``."""

BASE_FILES = ('hysteresis_identified.yaml', 'pi_tuned.yaml', 'adrc_tuned.yaml',
              'two_dof_tuned.yaml')
"""Params files under ``config/`` that every run loads first (identification, tuned baselines)."""

IDEAL_SENSORS = ('sensors', 'ideal.yaml')
"""The paper's ideal sensors (exact position and velocity): ``config/sensors/ideal.yaml``."""


def ideal_sensors() -> str:
    """Return the path of the params file of the paper's ideal sensors."""
    return str(config_path(*IDEAL_SENSORS))


def params_files(scenario: str | None = None,
                 extra: Iterable[str | os.PathLike] = ()) -> list[str]:
    """Return the params files of a run, in load order: base files, scenario, ``extra``."""
    files = [str(config_path(name)) for name in BASE_FILES if config_path(name).is_file()]
    if scenario is not None:
        if scenario not in ALL_SCENARIOS:
            raise ValueError(f'scenario = {scenario!r} must be one of '
                             f'{", ".join(ALL_SCENARIOS)}')
        files.append(str(config_path('scenarios', f'{scenario}.yaml')))
    return files + [str(path) for path in extra]


@dataclass
class System:
    """The loop's parts, built from their nodes' parameter sets: the nodes' own step logic."""

    plant: PiezoPlant
    observer_loop: ObserverLoop
    control_loop: ControlLoop
    period: float
    delay: int = 0
    pending_voltages: deque = field(default_factory=deque)

    @classmethod
    def from_params(cls, values: Mapping[str, Mapping[str, Any]]) -> System:
        """Build from ``{node name: parameter set}`` of the three nodes."""
        controller_values = values[params.NODE_CONTROLLER]
        rate = controller_values['control_rate']
        plant_values = values[params.NODE_PLANT]
        shared = [spec.name for spec in params.shared()
                  if spec.name in ('control_rate', 'transport_delay')
                  or spec.name.startswith('estimator.')]
        for name in shared:
            for node in (params.NODE_PLANT, params.NODE_OBSERVER):
                if values[node][name] != controller_values[name]:
                    raise params.ParameterError(
                        name, values[node][name], f'{node} differs from force_controller '
                        f'({controller_values[name]!r}): the shared parameters must agree')
        if (controller_values['estimator.kind'] == 'measured'
                and not plant_values['sensor.velocity_measured']):
            raise params.ParameterError('estimator.kind', 'measured', 'needs a measured '
                                        'velocity, but sensor.velocity_measured is false')
        return cls(PiezoPlant(config_from_params(plant_values)),
                   ObserverLoop(values[params.NODE_OBSERVER]), ControlLoop(controller_values),
                   1.0 / rate, int(controller_values['transport_delay']))

    @property
    def observer(self) -> Observer:
        """Return the disturbance observer of the observer's loop (eq. 33 or its ZOH form)."""
        return self.observer_loop.observer

    @property
    def controller(self) -> ForceController:
        """Return the controller's loop's force controller: law and compensation."""
        return self.control_loop.controller

    @property
    def setpoint(self) -> float:
        """Desired force F_d (N)."""
        return self.control_loop.setpoint

    @setpoint.setter
    def setpoint(self, value: float) -> None:
        self.control_loop.setpoint = float(value)


def load_system_params(scenario: str | None = None, mode: str | None = None,
                       files: Sequence[str | os.PathLike] = (),
                       overrides: Mapping[str, Mapping[str, Any]] | None = None,
                       ) -> dict[str, dict[str, Any]]:
    """Return the validated parameter sets of the three nodes for a scenario and mode."""
    paths = params_files(scenario, files)
    overrides = {node: dict(values) for node, values in (overrides or {}).items()}
    if mode is not None:
        overrides.setdefault(params.NODE_CONTROLLER, {})['mode'] = mode
    return {node: params.load_params(node, paths, overrides.get(node))
            for node in (params.NODE_PLANT, params.NODE_OBSERVER, params.NODE_CONTROLLER)}


def rate_overrides(rate: float) -> dict[str, dict[str, Any]]:
    """
    Return parameter overrides that run the loop at ``rate`` (Hz) with gains scaled to it.

    The discrete observer and sliding loop are stable for ``L dt < 2`` and
    ``(eta1 + eta2 / eps) dt < 2``; the defaults use ``L dt = 0.8``, ``eta1 dt = 0.6`` and
    ``(eta2 / eps) dt = 0.2`` at 10 kHz, and this keeps those products at any rate. The ADRC
    bandwidths get the defaults' ``omega_c dt = 0.2`` and ``omega_o dt = 1`` (inside the
    ``omega_c dt < 1`` bound at any rate); ADRC gains tuned for a rate come from
    :func:`piezo_sim.studies.tuning_adrc.tune` at that rate, merged after these overrides.
    """
    controller = params.defaults(params.NODE_CONTROLLER)
    return {
        params.NODE_PLANT: {'control_rate': rate},
        params.NODE_OBSERVER: {'control_rate': rate, 'observer_gain': 0.8 * rate},
        params.NODE_CONTROLLER: {'control_rate': rate, 'sliding_gain': 0.6 * rate,
                                 'switching_gain': 0.2 * rate * controller['boundary_layer'],
                                 'adrc.controller_bandwidth': 0.2 * rate,
                                 'adrc.observer_bandwidth': 1.0 * rate},
    }


def delay_overrides(delay: int) -> dict[str, dict[str, Any]]:
    """Return overrides that set ``transport_delay`` (periods) in all three nodes."""
    return {node: {'transport_delay': int(delay)}
            for node in (params.NODE_PLANT, params.NODE_OBSERVER, params.NODE_CONTROLLER)}


def discrete_overrides(rate: float) -> dict[str, dict[str, Any]]:
    """
    Return the gains of ``proposed_discrete`` with ``observer_form zoh`` at ``rate`` (Hz).

    The ZOH observer's pole ``exp(-L dt)`` is stable for any L; ``L dt = 10`` makes it nearly
    deadbeat. The sliding rate ``eta1 dt = 0.9`` stays below the one-period-delay limit
    ``eta1 dt < 1`` (:func:`~piezo_force_control.laws.stability.discrete_sliding_limit`), the
    switching term is off, and the desired damping C_c = 100 N s/m (M_c = 0.01 kg unchanged)
    makes the impedance resist a residual disturbance ``Z_e / (Z_r + Z_e)`` about ten times
    more than C_c = 8 at 20 Hz, at the price of a slower approach (C_c / k_e = 50 ms).
    """
    return {
        params.NODE_OBSERVER: {'observer_form': 'zoh', 'observer_gain': 10.0 * rate},
        params.NODE_CONTROLLER: {'sliding_gain': 0.9 * rate, 'switching_gain': 0.0,
                                 'desired_damping': 100.0},
    }


def merge_overrides(*parts: Mapping[str, Mapping[str, Any]] | None) -> dict[str, dict[str, Any]]:
    """Return per-node overrides merged left to right."""
    merged: dict[str, dict[str, Any]] = {}
    for part in parts:
        for node, values in (part or {}).items():
            merged.setdefault(node, {}).update(values)
    return merged


def simulate(system: System, duration: float) -> Trace:
    """
    Run the closed loop for ``duration`` (s) and return every sample.

    Each step goes through the nodes' step logic in the lockstep order (module docstring):
    the plant's sample stamped t_k (what its sensors measure) to both loops, the controller's
    answer to the plant (through a :class:`~piezo_force_control.loop.protocol.CommandGate`, then
    ``transport_delay`` periods late) and to the observer, whose terms reach the controller
    before the next sample. The wall clock of the loops' watchdog is simulated time. The
    trace holds the true position and velocity (the ground truth ``sim/joint_states``), and
    in ``meta`` how often the controller's safety layer latched (``faults``) and the reason
    still latched (``fault``, empty if none). A run can be continued by calling this again.
    """
    plant, observer, controller = system.plant, system.observer_loop, system.control_loop
    period_ns = int(round(system.period * 1e9))
    gate = CommandGate()
    pending = system.pending_voltages
    steps = int(round(duration / system.period))
    rows = np.empty((steps, 10))
    for k in range(steps):
        sample = plant.sample()
        stamp = plant.steps * period_ns
        now = stamp * 1e-9
        position, velocity = sample.measured_position, sample.measured_velocity
        gate.expect(stamp)
        observer.on_force(stamp, sample.force)
        observer.on_state(stamp, position, velocity)
        answers = controller.on_force(stamp, sample.force, now)
        answers += controller.on_state(stamp, position, velocity, now)
        if len(answers) != 1 or not gate.offer(answers[0].stamp):
            raise RuntimeError(f'step {stamp} ns got {len(answers)} answers: {answers}')
        answer = answers[0]
        command = answer.command
        for terms_stamp, terms in observer.on_command(stamp, command.effort):
            controller.on_terms(terms_stamp, terms, now)
        rows[k] = (sample.time, controller.setpoint, sample.force, sample.contact_force,
                   sample.position, sample.velocity, sample.disturbance, answer.estimate,
                   command.effort, command.voltage)
        pending.append(command.voltage)
        plant.step(pending.popleft() if len(pending) > system.delay else plant.voltage)
    trace = Trace(*rows.T)
    safety = controller.safety
    trace.meta.update(faults=safety.faults, fault=safety.reason)  # the safety layer's trips
    return trace


def default_duration(scenario: str) -> float:
    """Return the sim time (s) of a run of ``scenario``: 2 s (paper) or :data:`TASK_DURATION`."""
    return TASK_DURATION if scenario in TASK_SCENARIOS + SEPARATION_SCENARIOS else 2.0


def run_scenario(scenario: str, mode: str, duration: float = 2.0,
                 files: Sequence[str | os.PathLike] = (),
                 overrides: Mapping[str, Mapping[str, Any]] | None = None) -> Trace:
    """Build the system of a paper scenario and controller mode, run it, return its trace."""
    system = System.from_params(load_system_params(scenario, mode, files, overrides))
    trace = simulate(system, duration)
    trace.meta.update(scenario=scenario, controller=mode, source='offline')
    return trace
