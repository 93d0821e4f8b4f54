"""
Offline closed loop: the same step objects the ROS nodes use, wired in one process.

One control period k (the lockstep order of the ROS nodes, see ``plant_node``):

1. the plant samples its sensors at t_k;
2. the observer, with its state from k-1 and the effort T_{k-1}, returns d_hat_k;
3. the controller returns T_k and v_k = H^-1(T_k / k) from sensors_k and d_hat_k;
4. the plant holds v_k over [t_k, t_k+1].
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import os
from typing import Any

import numpy as np

from piezo_force_control import params
from piezo_force_control.controllers import ForceController
from piezo_force_control.evaluation.trace import Trace
from piezo_force_control.model import Measurement
from piezo_force_control.observer import DisturbanceObserver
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
    """The three parts of the loop, built from their nodes' parameter sets."""

    plant: PiezoPlant
    observer: DisturbanceObserver
    controller: ForceController
    setpoint: float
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
                   DisturbanceObserver.from_params(values[params.NODE_OBSERVER]),
                   ForceController.from_params(controller_values),
                   float(controller_values['force_setpoint']), 1.0 / rate)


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
    """Run the closed loop for ``duration`` (s) and return every sample."""
    plant, observer, controller = system.plant, system.observer, system.controller
    period = system.period
    setpoint = system.setpoint
    steps = int(round(duration / period))
    rows = np.empty((steps, 10))
    effort = controller.last_effort or 0.0  # continue a run that was paused (mode switch)
    for k in range(steps):
        sample = plant.sample()
        measurement = Measurement(sample.position, sample.velocity, sample.force)
        estimate = observer.step(measurement, effort, period)
        command = controller.step(measurement, setpoint, estimate, period)
        effort = command.effort
        rows[k] = (sample.time, setpoint, sample.force, sample.contact_force, sample.position,
                   sample.velocity, sample.disturbance, estimate, effort, command.voltage)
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
