"""
Print the identification figures against the identification targets (not a test).

    python benchmarks/bench_ident.py

- ``identify`` on the bags of one free-space and one contact excitation (4.25 s each at
  10 kHz): compute time (target < 30 s), and the identified m, c, k against the plant's;
- the 20 Hz disturbance scenario, proposed controller, with the identified params file
  instead of the ground truth: RMS force error ratio (target <= 1.5x), both measured here.
"""

from pathlib import Path
import shutil
import tempfile
import time

from piezo_force_control import params
from piezo_force_control.evaluation.bag import write_trace
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_force_control.model import ActuatorModel
from piezo_force_control.stage_id.cli import main as identify
from piezo_sim.bringup.excite_run import excite_values, simulate_excitation
from piezo_sim.offline.runner import run_scenario


def main() -> None:
    """Record, identify, run the closed loop with both files, print."""
    folder = Path(tempfile.mkdtemp(prefix='bench-ident-'))
    try:
        free = params.load_params(params.NODE_PLANT, (), {'environment.contact_position': 1.0})
        contact = params.load_params(params.NODE_PLANT)
        for name, values in (('free', free), ('contact', contact)):
            write_trace(simulate_excitation(values, excite_values(values)), folder / name)
        out = folder / 'stage.yaml'
        start = time.perf_counter()
        code = identify([str(folder / 'free'), str(folder / 'contact'), '--out', str(out),
                         '--no-figures'])
        wall = time.perf_counter() - start
        print(f'identify (2 bags of 4.25 s at 10 kHz): {wall:.1f} s wall, exit {code} '
              '(target < 30 s)')
        true = ActuatorModel.from_params(contact)
        found = ActuatorModel.from_params(params.load_params(params.NODE_CONTROLLER, [out]))
        for name in ('mass', 'damping', 'stiffness'):
            a, b = getattr(found, name), getattr(true, name)
            print(f'model.{name}: identified {a:.6g}, true {b:.6g} ({(a / b - 1) * 100:+.3f} %)')
        ref = compute_metrics(run_scenario('disturbance_20hz', 'proposed'))
        ident = compute_metrics(run_scenario('disturbance_20hz', 'proposed', files=[out]))
        ratio = ident.rms_force_error_N / ref.rms_force_error_N
        print(f'20 Hz, proposed: RMS force error {ident.rms_force_error_N * 1e6:.2f} uN with '
              f'the identified file, {ref.rms_force_error_N * 1e6:.2f} uN with the true '
              f'parameters: {ratio:.2f}x (target <= 1.5x)')
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == '__main__':
    main()
