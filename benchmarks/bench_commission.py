"""
Commissioning targets on stages the defaults were not tuned for (``bench_commission.py``).

    python benchmarks/bench_commission.py [--out docs/commissioning.md] [--stages N]

For each stage of :data:`STAGES` (the representative one with its mass and stiffness
30 % off and an object 0.3, 2 and 5 times as stiff): ``commission --stage emulator
--variant ...`` as a process, then, with the file it wrote, the real-time default law and
PI on the emulated stage under the paper's 20 Hz disturbance (``bringup --stage emulator
--params FILE``, judged as commissioning's validation judges). Prints per stage:

* the wall time of ``commission`` (target <= 300 s);
* the identification errors against the variant's true values (targets: m, c, k within
  2 %, k_e within 5 %), from the identification of the bags ``commission`` recorded (its
  second pair where the first contact run latched);
* the default law's 20 Hz RMS error against PI's (target: at most 0.5 times, no fault).

``--out FILE`` also writes ``commission_table`` into FILE (``doc_blocks``). Exit code 1
when a target is missed.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import doc_blocks
from piezo_force_control import params
from piezo_force_control.stage_id.recording import load
from piezo_force_control.stage_id.stage import identify_stage
from piezo_sim.emulator.variant import StageVariant
from piezo_sim.studies.commission.gains import DEFAULT_MODE, FALLBACK_MODE
from piezo_sim.studies.commission.validate import validate

STAGES = ('mass=0.3,stiffness=-0.3,object_stiffness=0.3',
          'mass=-0.3,stiffness=0.3,object_stiffness=2',
          'mass=0.3,stiffness=0.3,object_stiffness=5')
"""The stage variants (:mod:`piezo_sim.emulator.variant`) commissioned."""

TARGETS = {'wall_s': 300.0, 'model': 0.02, 'k_e': 0.05, 'ratio': 0.5}
"""Wall time (s), identification errors (fractions), default / PI 20 Hz RMS."""

HEADERS = {'commission_table': (
    '| stage | commission | wall time (s) | m error (%) | c error (%) | k error (%) | '
    'k_e error (%) | default 20 Hz RMS (mN) | PI 20 Hz RMS (mN) | default / PI | faults | '
    'targets met |',)}
"""The header row of the table this benchmark writes (``doc_blocks``)."""


def _pct(value: float) -> str:
    return f'{value * 100:+.3f}' if math.isfinite(value) else '-'


def measure(spec: str, folder: Path) -> dict:
    """Commission one stage into ``folder`` and measure it; return the row's figures."""
    variant = StageVariant.parse(spec)
    out, work = folder / 'stage.yaml', folder / 'work'
    start = time.monotonic()
    done = subprocess.run(['commission', '--stage', 'emulator', '--variant', spec, '--out',
                           str(out), '--work', str(work)], capture_output=True, text=True)
    row: dict = {'stage': spec, 'wall_s': time.monotonic() - start,
                 'code': done.returncode, 'why': done.stderr.strip().splitlines()[-1:]}
    true = variant.true_values()
    errors = dict.fromkeys(('mass', 'damping', 'stiffness', 'k_e'), math.nan)
    bags = work / 'excitation_limited' / 'bags'  # commission's second pair, where it ran one
    bags = bags if (bags / 'contact').exists() else work / 'excitation' / 'bags'
    if (bags / 'contact').exists():
        found = identify_stage([load(bags / 'free'), load(bags / 'contact')])
        for name in ('mass', 'damping', 'stiffness'):
            errors[name] = getattr(found, name) / true[name] - 1.0
        if found.contact_fit is not None:
            errors['k_e'] = (found.contact_fit.environment_stiffness
                             / true['environment_stiffness'] - 1.0)
    row['errors'] = errors
    row['rms'], row['faults'] = {}, 0
    if out.exists():
        variant_file = folder / 'variant.yaml'
        variant.write(variant_file)
        setpoint = params.load_params(params.NODE_CONTROLLER, [str(out)])['force_setpoint']
        for run in validate('emulator', (DEFAULT_MODE, FALLBACK_MODE),
                            [str(variant_file), str(out)], folder / 'check', 4.0,
                            lambda text: print(text, file=sys.stderr), attempts=1,
                            setpoint=setpoint, only=('disturbance_20hz',)):
            row['rms'][run.mode] = run.rms_N
            row['faults'] += len(run.faults) + bool(run.error)
    return row


def met(row: dict) -> bool:
    """Return True when every target of the row holds."""
    e = row['errors']
    default, pi = row['rms'].get(DEFAULT_MODE, math.nan), row['rms'].get(FALLBACK_MODE, math.nan)
    return (row['code'] == 0 and row['wall_s'] <= TARGETS['wall_s']
            and all(abs(e[n]) <= TARGETS['model'] for n in ('mass', 'damping', 'stiffness'))
            and abs(e['k_e']) <= TARGETS['k_e'] and row['faults'] == 0
            and default <= TARGETS['ratio'] * pi)


def table(rows: list[dict]) -> str:
    """Return ``commission_table``."""
    lines = [HEADERS['commission_table'][0], '| --- ' * 12 + '|']
    for row in rows:
        e, rms = row['errors'], row['rms']
        default = rms.get(DEFAULT_MODE, math.nan)
        pi = rms.get(FALLBACK_MODE, math.nan)
        verdict = ('passed' if row['code'] == 0 else
                   'stopped: ' + ' '.join(row['why']).replace('|', '/'))
        lines.append(
            f'| {row["stage"]} | {verdict} | {row["wall_s"]:.0f} | {_pct(e["mass"])} | '
            f'{_pct(e["damping"])} | {_pct(e["stiffness"])} | {_pct(e["k_e"])} | '
            f'{default * 1e3:.4g} | {pi * 1e3:.4g} | '
            f'{default / pi if pi else math.nan:.3g} | {row["faults"]} | '
            f'{"yes" if met(row) else "no"} |')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Commission every stage, print the table; exit code 1 if a target is missed."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--out', metavar='FILE',
                        help='also write the block of this benchmark that FILE holds')
    parser.add_argument('--stages', type=int, default=len(STAGES),
                        help='commission only the first N stages')
    parser.add_argument('--keep', metavar='DIR', help='keep the files, bags and logs there')
    args = parser.parse_args(argv)
    root = Path(args.keep or tempfile.mkdtemp(prefix='bench-commission-'))
    print(f'files, bags and logs in {root}', file=sys.stderr)
    rows = []
    for index, spec in enumerate(STAGES[:args.stages]):
        print(f'stage {spec} ...', file=sys.stderr, flush=True)
        rows.append(measure(spec, root / f'stage_{index}'))
    text = table(rows)
    print(text)
    if args.out:
        doc_blocks.write(args.out, {'commission_table': lambda: text},
                         doc_blocks.command(__file__, sys.argv[1:] if argv is None else argv))
    return 0 if all(met(row) for row in rows) else 1


if __name__ == '__main__':
    raise SystemExit(main())
