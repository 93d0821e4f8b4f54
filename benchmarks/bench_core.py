"""
Print the core library's figures against the core issue's targets (not a test).

    python benchmarks/bench_core.py

- 20 Hz disturbance: proposed RMS force error <= 0.1 % of F_d and >= 20x below the tuned PI;
- 20 % deviation: proposed steady-state error <= 0.01 % of F_d;
- all 12 paper runs (2 s at 10 kHz) in <= 10 s on one core;
- per-call cost of the pieces of one control period.
"""

import time

from piezo_force_control import params
from piezo_force_control.estimation.observer import DisturbanceObserver
from piezo_force_control.laws.chain import ForceController
from piezo_force_control.model import Measurement
from piezo_sim.offline.paper_scenarios import PAPER_MODES, run_all
from piezo_sim.offline.runner import ideal_sensors, load_system_params, SCENARIOS
from piezo_sim.plant.simulator import config_from_params, PiezoPlant


def _per_call(fn, n=20000):
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - start) / n * 1e6


def main() -> None:
    """Run and print."""
    start = time.perf_counter()
    # The paper's setting: its three controllers on ideal sensors (bench_sensors.py: real ones).
    records = run_all(SCENARIOS, PAPER_MODES, 2.0, (ideal_sensors(),))
    wall = time.perf_counter() - start
    by = {(r['scenario'], r['controller']): r for r in records}
    f_d = params.defaults(params.NODE_CONTROLLER)['force_setpoint']
    rms_20 = by['disturbance_20hz', 'proposed']['rms_force_error_N']
    rms_20_pi = by['disturbance_20hz', 'pi']['rms_force_error_N']
    steady = abs(by['deviation_20', 'proposed']['mean_force_error_N'])
    print(f'20 Hz: proposed RMS error {rms_20 * 1e6:.2f} uN = {rms_20 / f_d * 100:.4f} % of F_d '
          f'(target <= 0.1 %)')
    print(f'20 Hz: PI / proposed RMS error = {rms_20_pi / rms_20:.1f}x (target >= 20x)')
    print(f'20 % deviation: proposed steady-state error {steady:.3e} N = '
          f'{steady / f_d * 100:.2e} % of F_d (target <= 0.01 %)')
    print(f'12 runs of 2 s at 10 kHz: {wall:.2f} s wall (target <= 10 s on one core)')

    values = load_system_params('disturbance_20hz', 'proposed', [ideal_sensors()])
    plant = PiezoPlant(config_from_params(values[params.NODE_PLANT]))
    observer = DisturbanceObserver.from_params(values[params.NODE_OBSERVER])
    controller = ForceController.from_params(values[params.NODE_CONTROLLER])
    sample = Measurement(45e-6, 0.0, 0.05)
    print('per call (us): plant.step '
          f'{_per_call(lambda: plant.step(0.0)):.1f}, plant.sample {_per_call(plant.sample):.1f}, '
          f'observer.step {_per_call(lambda: observer.step(sample, 4.5, 1e-4)):.1f}, '
          f'controller.step (proposed, incl. H^-1) '
          f'{_per_call(lambda: controller.step(sample, 0.05, 0.0, 1e-4)):.1f}')


if __name__ == '__main__':
    main()
