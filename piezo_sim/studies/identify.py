"""
Identify the controller's hysteresis model from simulated stage data (``identify_hysteresis``).

The procedure a user runs on a rig, here on the simulated stage: with the tip away from any
object, drive the amplifier with a slow sine of decaying amplitude over the full voltage range,
record (voltage, displacement) pairs, and fit a generalized Prandtl-Ishlinskii model with
:func:`piezo_force_control.hysteresis.identify`. The result is written as a ROS params file
for ``force_controller`` (``config/hysteresis_identified.yaml``), which every run loads. The
identified model has fewer operators than the simulated stage, so a small residue remains for
the disturbance observer, as on real hardware.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.hysteresis import (FitReport, identify, PARAM_PREFIX,
                                            PrandtlIshlinskii, write_params_file)
from piezo_force_control.resources import config_path
from piezo_sim.plant.config import config_from_params, Environment, REFERENCE_PREFIX
from piezo_sim.plant.simulator import PiezoPlant


def excitation(duration: float, rate: float, voltage_min: float, voltage_max: float,
               frequency: float = 0.5) -> np.ndarray:
    """Return a decaying sine (V) from ``voltage_min``: full span first, then nested loops."""
    t = np.arange(int(round(duration * rate))) / rate
    mid = 0.5 * (voltage_min + voltage_max)
    half = 0.5 * (voltage_max - voltage_min)
    envelope = half * np.clip(1.0 - 0.8 * t / duration, 0.0, 1.0)
    return mid - envelope * np.cos(2.0 * math.pi * frequency * t)


def record(duration: float = 10.0, position_noise: float = 1e-9,
           seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Drive the default simulated stage out of contact; return (voltage V, displacement m)."""
    values = params.load_params(params.NODE_PLANT)
    config = config_from_params(values)
    config = replace(config, environment=Environment(contact_position=1.0))
    plant = PiezoPlant(config)
    rate = values['control_rate']
    voltage = excitation(duration, rate, config.voltage_min, config.voltage_max)
    position = np.empty_like(voltage)
    for k, v in enumerate(voltage):
        plant.step(float(v))
        position[k] = plant.position
    noise = np.random.default_rng(seed).standard_normal(position.size) * position_noise
    return voltage, position + noise


def run(n_operators: int = 8, duration: float = 10.0, decimate: int = 10,
        position_noise: float = 1e-9) -> tuple[PrandtlIshlinskii, FitReport]:
    """Record the stage and identify a model with ``n_operators`` play operators."""
    voltage, position = record(duration, position_noise)
    return identify(voltage[::decimate], position[::decimate], n_operators=n_operators)


def main(argv: list[str] | None = None) -> int:
    """Identify the hysteresis and write the params file."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--operators', type=int, default=8, help='play operators to fit')
    parser.add_argument('--noise', type=float, default=1e-9,
                        help='position-sensor noise, standard deviation (m)')
    parser.add_argument('--out', default=None,
                        help='params file (default: config/hysteresis_identified.yaml)')
    args = parser.parse_args(argv)
    model, report = run(args.operators, position_noise=args.noise)
    out = args.out or str(config_path('hysteresis_identified.yaml'))
    write_params(model, report, out)
    print(f'{model.n_operators} operators: RMS {report.rms_error_m * 1e9:.1f} nm '
          f'({report.rms_error_pct_of_stroke:.3f} % of stroke), max '
          f'{report.max_error_m * 1e9:.1f} nm ({report.max_error_pct_of_stroke:.3f} %) -> {out}')
    return 0


def write_params(model: PrandtlIshlinskii, report: FitReport, out: str) -> None:
    """Write the model for force_controller (and, as ground-truth reference, plant_sim)."""
    comment = ('Written by `identify_hysteresis` (piezo_sim/studies/identify.py) from a simulated '
               'decaying-sine\nsweep of the stage; do not edit by hand. Fit on the sweep: '
               f'RMS {report.rms_error_pct_of_stroke:.3f} %,\nmax '
               f'{report.max_error_pct_of_stroke:.3f} % of the {report.stroke_m * 1e6:.1f} '
               f'um stroke, {model.n_operators} operators.\n'
               'plant_sim gets the same model only to compute its ground-truth disturbance.')
    write_params_file(out, {params.NODE_CONTROLLER: {PARAM_PREFIX: model},
                            params.NODE_PLANT: {REFERENCE_PREFIX: model}}, comment)


if __name__ == '__main__':
    raise SystemExit(main())
