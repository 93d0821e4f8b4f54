"""
Offline closed loop: the same step objects the ROS nodes use, wired in one process.

One control period k (the lockstep order of the ROS nodes, see ``plant_node``):

1. the plant samples its sensors at t_k (stamp t_k);
2. the controller, with the observer's terms of d_hat_k (sent after step k-1), returns
   T_k and v_k = H^-1(T_k / k) from sensors_k;
3. the plant holds v_k over [t_k, t_k+1]; the observer integrates eq. 33 with sensors_k and
   T_k and returns the terms of d_hat_{k+1}.

Both loops are the nodes' own objects (``ControlLoop``, ``ObserverLoop``), fed the same
stamped values the nodes receive.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import os
from typing import Any

import numpy as np

from piezo_force_control import params
from piezo_force_control.control_loop import ControlLoop
from piezo_force_control.controllers import ForceController
from piezo_force_control.evaluation.trace import Trace
from piezo_force_control.observer import DisturbanceObserver
from piezo_force_control.observer_loop import ObserverLoop
from piezo_force_control.protocol import CommandGate
from piezo_force_control.resources import config_path
from piezo_sim.plant import config_from_params, PiezoPlant

SCENARIOS = ('nominal', 'deviation_20', 'disturbance_1hz', 'disturbance_20hz')
"""The paper's four scenarios; each has ``config/scenarios/<id>.yaml``."""

BASE_FILES = ('hysteresis_identified.yaml', 'pi_tuned.yaml', 'adrc_tuned.yaml')
"""Params files under ``config/`` that every run loads first (identification, PI, ADRC tuning)."""


def params_files(scenario: str | None = None,
                 extra: Iterable[str | os.PathLike] = ()) -> list[str]:
    """Return the params files of a run, in load order: base files, scenario, ``extra``."""
    files = [str(config_path(name)) for name in BASE_FILES if config_path(name).is_file()]
    if scenario is not None:
        if scenario not in SCENARIOS:
            raise ValueError(f'scenario = {scenario!r} must be one of {", ".join(SCENARIOS)}')
        files.append(str(config_path('scenarios', f'{scenario}.yaml')))
    return files + [str(path) for path in extra]


@dataclass
class System:
    """The loop's parts, built from their nodes' parameter sets: the nodes' own step logic."""

    plant: PiezoPlant
    observer_loop: ObserverLoop
    control_loop: ControlLoop
    period: float

    @classmethod
    def from_params(cls, values: Mapping[str, Mapping[str, Any]]) -> System:
        """Build from ``{node name: parameter set}`` of the three nodes."""
        controller_values = values[params.NODE_CONTROLLER]
        rate = controller_values['control_rate']
        for node in (params.NODE_PLANT, params.NODE_OBSERVER):
            if values[node]['control_rate'] != rate:
                raise ValueError(f'{node} control_rate = {values[node]["control_rate"]} Hz '
                                 f'differs from force_controller control_rate = {rate} Hz')
        return cls(PiezoPlant(config_from_params(values[params.NODE_PLANT])),
                   ObserverLoop(values[params.NODE_OBSERVER]), ControlLoop(controller_values),
                   1.0 / rate)

    @property
    def observer(self) -> DisturbanceObserver:
        """Return the observer's loop's disturbance observer of paper eq. 33."""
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
    :func:`piezo_sim.tuning_adrc.tune` at that rate, merged after these overrides.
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
    the plant's sample stamped t_k to both loops, the controller's answer to the plant
    (through a :class:`~piezo_force_control.protocol.CommandGate`) and to the observer, whose
    terms reach the controller before the next sample. The wall clock of the loops' watchdog
    is simulated time. A run can be continued by calling this again.
    """
    plant, observer, controller = system.plant, system.observer_loop, system.control_loop
    period_ns = int(round(system.period * 1e9))
    gate = CommandGate()
    steps = int(round(duration / system.period))
    rows = np.empty((steps, 10))
    for k in range(steps):
        sample = plant.sample()
        stamp = plant.steps * period_ns
        now = stamp * 1e-9
        gate.expect(stamp)
        observer.on_force(stamp, sample.force)
        observer.on_state(stamp, sample.position, sample.velocity)
        answers = controller.on_force(stamp, sample.force, now)
        answers += controller.on_state(stamp, sample.position, sample.velocity, now)
        if len(answers) != 1 or not gate.offer(answers[0].stamp):
            raise RuntimeError(f'step {stamp} ns got {len(answers)} answers: {answers}')
        answer = answers[0]
        command = answer.command
        for terms_stamp, terms in observer.on_command(stamp, command.effort):
            controller.on_terms(terms_stamp, terms, now)
        rows[k] = (sample.time, controller.setpoint, sample.force, sample.contact_force,
                   sample.position, sample.velocity, sample.disturbance, answer.estimate,
                   command.effort, command.voltage)
        plant.step(command.voltage)
    return Trace(*rows.T)


def run_scenario(scenario: str, mode: str, duration: float = 2.0,
                 files: Sequence[str | os.PathLike] = (),
                 overrides: Mapping[str, Mapping[str, Any]] | None = None) -> Trace:
    """Build the system of a paper scenario and controller mode, run it, return its trace."""
    system = System.from_params(load_system_params(scenario, mode, files, overrides))
    trace = simulate(system, duration)
    trace.meta.update(scenario=scenario, controller=mode, source='offline')
    return trace
