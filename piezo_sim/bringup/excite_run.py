"""
Offline excitation run: the simulated stage driven by the ``excite`` node's own loop object.

The lockstep order of ``plant_sim`` + ``excite``: the plant samples at t_k, the
:class:`~piezo_force_control.stage_id.excitation.ExciteLoop` answers with the command stamped t_k
(through a :class:`~piezo_force_control.loop.protocol.CommandGate`), the plant holds it over [t_k,
t_k+1]. The result is a :class:`~piezo_force_control.evaluation.trace.Trace` like a bag of the same
run gives, so ``evaluation.bag.write_trace`` turns it into the bag ``identify`` reads.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

import numpy as np
from piezo_force_control import params
from piezo_force_control.evaluation.trace import Trace
from piezo_force_control.loop.protocol import CommandGate
from piezo_force_control.stage_id.excitation import ExciteLoop
from piezo_sim.plant.config import config_from_params
from piezo_sim.plant.simulator import PiezoPlant


def excite_values(plant_values: Mapping[str, Any],
                  overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Return the ``excite`` parameter set that matches a plant's rate and amplifier range."""
    shared = {name: plant_values[name] for name in params.specs(params.NODE_EXCITE)
              if name in plant_values}
    return params.load_params(params.NODE_EXCITE, (), {**shared, **(overrides or {})})


def simulate_excitation(plant_values: Mapping[str, Any], values: Mapping[str, Any],
                        duration: float | None = None) -> Trace:
    """
    Run the stage of ``plant_values`` under the excitation of ``values`` and return the trace.

    ``duration`` (s) defaults to the excitation's own plus 50 ms at rest. The trace's effort,
    estimate and setpoint are 0 (nothing controls); the ground truth is in ``contact_force``.
    """
    plant = PiezoPlant(config_from_params(plant_values))
    loop = ExciteLoop(values)
    period = plant.config.period
    period_ns = int(round(period * 1e9))
    if duration is None:
        duration = loop.excitation.duration + 0.05
    steps = int(math.ceil(duration / period - 1e-9))
    rows = np.zeros((steps, 10))
    gate = CommandGate()
    for k in range(steps):
        sample = plant.sample()
        stamp = plant.steps * period_ns
        gate.expect(stamp)
        answers = loop.on_force(stamp, sample.force)
        answers += loop.on_state(stamp, sample.measured_position, sample.measured_velocity)
        if len(answers) != 1 or not gate.offer(answers[0].stamp):
            raise RuntimeError(f'step {stamp} ns got {len(answers)} answers: {answers}')
        voltage = answers[0].voltage
        rows[k] = (sample.time, 0.0, sample.force, sample.contact_force, sample.position,
                   sample.velocity, sample.disturbance, 0.0, 0.0, voltage)
        plant.step(voltage)
    trace = Trace(*rows.T)
    trace.meta.update(scenario='excite', controller='excite', source='offline')
    return trace
