"""
``commission --stage sim|emulator|pi_gcs --out FILE``: from an unknown stage to tuned gains.

One command, six steps, each printed as it goes:

1. excitation: ``bringup --excite`` in free space and ``--excite --contact``, bags in the work
   folder (through the nodes on the simulated stage: ``sim``, and ``emulator``, whose stage
   is the same simulated one with the same ``plant_sim`` parameters; a PI stage's bags are
   recorded beforehand and given with ``--bags``);
2. identification (``identify``'s :func:`~piezo_force_control.stage_id.stage.identify_stage`)
   and its check (:func:`piezo_sim.studies.commission.model.usable`: contact found, k_e > 0,
   the fits' quality);
3. tuning of every law for ``--rate`` and ``--transport-delay`` on the identified model
   (:mod:`piezo_sim.studies.commission.gains`);
4. validation of every law on the stage with a short real-time closed loop
   (:mod:`piezo_sim.studies.commission.validate`);
5. the params file ``--out`` (identified model, hysteresis, every law's gains, the real-time
   settings of the rate and delay) that ``bringup --params FILE --realtime [--stage ...]``
   and the launch file's ``params`` take;
6. the report ``--report`` (default: ``<out>_report/``): a page with the identification
   and validation figures.

A step that fails stops the command with the reason, exit code 1, and nothing is written
at ``--out`` or ``--report`` (the work folder, ``--work``, keeps the bags and logs). The
default law (``proposed_discrete``) and the model check's fallback (PI) must pass the
validation; ADRC or ``proposed_2dof`` failing their tuning or their validation is reported
and the law excluded (named in the file and the report). Bad arguments: exit code 2.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import shutil
import sys
import tempfile
import time
from typing import Any

from piezo_force_control import params
from piezo_force_control.stage_id.fit import IdentificationError
from piezo_force_control.stage_id.recording import load, RecordingError
from piezo_force_control.stage_id.stage import identify_stage, StageIdentification
from piezo_sim.bringup.launch_plan import STAGES
from piezo_sim.emulator.variant import StageVariant, VariantError
from piezo_sim.studies.commission.gains import (DEFAULT_MODE, FALLBACK_MODE, MODES, tune_all,
                                                TunedGains, write_file)
from piezo_sim.studies.commission.model import (CommissionError, contact_voltage_max,
                                                IdentifiedModel, latched, usable)
from piezo_sim.studies.commission.report import validation_table, write_report
from piezo_sim.studies.commission.validate import bringup_files, Run, validate
from piezo_sim.studies.realtime_config import DELAY, RATE

CONTACT_FORCE = 1e-3
"""Force (N) above which a sample is in contact (``identify``'s default)."""


def _say(text: str) -> None:
    print(text, flush=True)


def excite(work: Path, stage_files: Sequence[str]) -> list[Path]:
    """Step 1: the free-space and contact excitations on the simulated stage; the bags."""
    from piezo_sim.reports.ident_report import record_excitations
    bags, error = record_excitations(work / 'excitation', _say, stage_files)
    if error:
        raise CommissionError(error)
    return bags


def identify(bags: Sequence[Path]) -> StageIdentification:
    """Step 2: identify the stage from its bags (:func:`usable` is the caller's)."""
    try:
        recordings = [load(bag) for bag in bags]
        if not any(r.touches(CONTACT_FORCE) for r in recordings):
            raise CommissionError(
                f'no contact found: no bag shows a force above {CONTACT_FORCE * 1e3:g} mN, the '
                'contact excitation never touched the object (is it within the stroke?)')
        result = identify_stage(recordings, contact_force=CONTACT_FORCE)
    except (RecordingError, IdentificationError) as error:
        raise CommissionError(f'identification: {error}')
    return result


def identify_within_limit(bags: Sequence[Path], work: Path, stage_files: Sequence[str],
                          given: bool) -> StageIdentification:
    """
    Step 2 with its check; a contact excitation that latched its retract is run again.

    Both runs again up to a lower ``voltage_max`` (:func:`~.model.contact_voltage_max`), so
    that the contact run stays below ``excite.force_limit`` and the hysteresis is identified
    on the range the contact run covers (the blocked-force fit of k needs H there); the
    contact run then has only the decaying sine. Given bags (``--bags``) that latched stop.
    """
    from piezo_sim.offline.runner import params_files
    values: dict[str, Any] = dict(params.load_params(params.NODE_EXCITE,
                                                     params_files('nominal', stage_files)))
    limit = float(values['excite.force_limit'])
    result = identify(bags)
    if latched(result, limit) and not given:
        low = float(values['voltage_min'])
        top = contact_voltage_max(result, limit, low, float(values['voltage_max']))
        _say(f'      the contact excitation reached excite.force_limit {limit:g} N and '
             f'retracted: again up to {top:.4g} V')
        # the steps and the chirp centred in the smaller range, scaled to fit it; in contact
        # only the decaying sine (k, k_e need quasi-static samples; the steps would press
        # the object beyond the sized top)
        span = float(values['excite.step_amplitude']) + float(values['excite.chirp_amplitude'])
        scale = min(1.0, 0.5 * (top - low) / span) if span > 0 else 1.0
        free = [f'voltage_max:={top!r}', f'excite.dynamic_offset:={0.5 * (low + top)!r}',
                f'excite.step_amplitude:={scale * values["excite.step_amplitude"]!r}',
                f'excite.chirp_amplitude:={scale * values["excite.chirp_amplitude"]!r}']
        contact = [*free, 'excite.step_duration:=0.0', 'excite.chirp_duration:=0.0']
        from piezo_sim.reports.ident_report import record_excitations
        bags, error = record_excitations(work / 'excitation_limited', _say, stage_files,
                                         {'free': free, 'contact': contact})
        if error:
            raise CommissionError(error)
        result = identify(bags)
    if latched(result, limit):
        raise CommissionError(f'the contact excitation reached excite.force_limit {limit:g} N '
                              'and retracted: its blocked-force fit of k would be biased; '
                              'record it with a lower voltage_max')
    usable(result)
    return result


def decide(runs: Sequence[Run], gains: TunedGains, setpoint: float) -> None:
    """Exclude the optional laws that failed; raise if a required one did."""
    for run in runs:
        why = run.verdict(setpoint)
        if not why:
            continue
        if run.mode in (DEFAULT_MODE, FALLBACK_MODE):
            raise CommissionError(f'validation: {run.mode} on {run.scenario}: {why}')
        gains.excluded.setdefault(run.mode, f'validation on {run.scenario}: {why}')


def commission(args: argparse.Namespace, work: Path) -> int:
    """Run the steps into ``work``; write ``--out`` and ``--report`` only when all passed."""
    out = Path(args.out)
    report = Path(args.report) if args.report else out.with_name(out.stem + '_report')
    stage_files: list[str] = [str(Path(p).resolve()) for p in args.stage_params]
    if args.variant:
        path = work / 'stage_variant.yaml'
        args.variant.write(path)
        stage_files.append(str(path))
    start = time.monotonic()
    if args.bags:
        _say(f'[1/6] excitation: the given bags {", ".join(args.bags)}')
        bags = [Path(b) for b in args.bags]
    else:
        _say('[1/6] excitation (bringup --excite, free space and in contact)'
             + (' on the simulated stage the emulator runs' if args.stage == 'emulator' else ''))
        bags = excite(work, stage_files)
    _say('[2/6] identification')
    result = identify_within_limit(bags, work, stage_files, bool(args.bags))
    for line in result.summary().split('\n'):
        _say(f'      {line}')
    model = IdentifiedModel.from_identification(result)
    twin = work / 'twin.yaml'
    model.write_twin(twin)
    _say(f'[3/6] tuning every law for {args.rate:g} Hz and {args.transport_delay} period(s) '
         'of delay on the identified model')
    try:
        gains = tune_all(twin, args.rate, args.transport_delay, _say)
    except ValueError as error:  # the rate or delay outside what a node's table accepts
        raise CommissionError(f'tuning at {args.rate:g} Hz, {args.transport_delay} period(s) '
                              f'of delay: {error}')
    for line in gains.lines():
        _say(f'      {line}')
    candidate = work / 'candidate.yaml'
    write_file(candidate, model, gains, result.summary(), ['(not yet validated)'])
    files = [*stage_files, str(candidate)]
    controller: dict[str, Any] = dict(params.load_params(params.NODE_CONTROLLER,
                                                         bringup_files('nominal', files)))
    setpoint = float(controller['force_setpoint'])
    _say(f'[4/6] validation on stage {args.stage} ({args.validate_seconds:g} s closed loop '
         'per run)')
    runs = validate(args.stage, [m for m in MODES if m not in gains.excluded], files,
                    work / 'validation', args.validate_seconds, _say, args.host, args.port,
                    args.emulator_arg, args.attempts, setpoint)
    decide(runs, gains, setpoint)
    table = validation_table(runs, setpoint)
    _say(f'[5/6] params file {out}')
    out.parent.mkdir(parents=True, exist_ok=True)
    write_file(out, model, gains, result.summary(), table)
    _say(f'[6/6] report {report}')
    page = write_report(report, args.stage, result, gains, runs, setpoint, str(out))
    _say(f'commission: done in {time.monotonic() - start:.0f} s -> {out}, {page}')
    return 0


def _variant(text: str) -> StageVariant:
    try:
        return StageVariant.parse(text)
    except VariantError as error:
        raise argparse.ArgumentTypeError(str(error))


def parser() -> argparse.ArgumentParser:
    """Return the command line of ``commission``."""
    cli = argparse.ArgumentParser(prog='commission', description=__doc__.split('\n\n')[0])
    cli.add_argument('--stage', required=True, choices=STAGES,
                     help='sim: plant_sim; emulator: stage_emulator + stage_bridge; pi_gcs: '
                     'a PI controller at --host/--port')
    cli.add_argument('--out', required=True, metavar='FILE.yaml', help='params file to write')
    cli.add_argument('--report', metavar='DIR', help='report folder (default: <out>_report)')
    cli.add_argument('--work', metavar='DIR', help='folder of the bags and logs (default: a '
                     'temporary one, removed at the end)')
    cli.add_argument('--rate', type=float, default=RATE, help='control rate (Hz)')
    cli.add_argument('--transport-delay', type=int, default=DELAY, help='periods')
    cli.add_argument('--validate-seconds', type=float, default=5.0,
                     help='closed loop per validation run (s)')
    cli.add_argument('--attempts', type=int, default=2,
                     help='runs of a validation that does not pass before it fails')
    cli.add_argument('--variant', type=_variant, default=None, metavar='KEY=VALUE,...',
                     help='sim/emulator: how the stage differs from the representative one '
                     '(piezo_sim/emulator/variant.py), e.g. mass=0.3,object_stiffness=2')
    cli.add_argument('--stage-params', action='append', default=[], metavar='FILE',
                     help='sim/emulator: plant_sim params file of the simulated stage')
    cli.add_argument('--bags', nargs=2, metavar=('FREE', 'CONTACT'),
                     help='excitation bags recorded beforehand instead of step 1 (needed on '
                     'pi_gcs)')
    cli.add_argument('--host', help='--stage pi_gcs: address of the controller')
    cli.add_argument('--port', type=int, help='--stage pi_gcs: its TCP port')
    cli.add_argument('--emulator-arg', action='append', default=[], metavar='ARG',
                     help='--stage emulator: one stage_emulator argument (repeatable)')
    return cli


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point of ``commission``."""
    cli = parser()
    args = cli.parse_args(argv)
    if args.stage == 'pi_gcs' and (args.variant or args.stage_params):
        cli.error('--variant and --stage-params describe a simulated stage (sim, emulator)')
    if args.stage == 'pi_gcs' and not args.bags:
        cli.error('--stage pi_gcs needs --bags FREE CONTACT: bringup --excite runs on the '
                  'simulator only')
    if args.stage != 'pi_gcs' and (args.host or args.port):
        cli.error('--host and --port go with --stage pi_gcs')
    if args.stage != 'emulator' and args.emulator_arg:
        cli.error('--emulator-arg goes with --stage emulator')
    if not (args.rate > 0 and args.transport_delay >= 0 and args.validate_seconds > 0
            and args.attempts >= 1):
        cli.error('--rate and --validate-seconds must be > 0, --attempts >= 1, '
                  '--transport-delay >= 0')
    temporary = None
    if args.work:
        work = Path(args.work)
        if work.exists() and any(work.iterdir()):
            cli.error(f'--work {work} is not empty; choose a new folder')
    else:
        temporary = tempfile.mkdtemp(prefix='commission-')
        work = Path(temporary)
    work.mkdir(parents=True, exist_ok=True)
    try:
        return commission(args, work)
    except CommissionError as error:
        print(f'commission: {error}; nothing written', file=sys.stderr)
        return 1
    finally:
        if temporary is not None:
            shutil.rmtree(temporary, ignore_errors=True)


if __name__ == '__main__':
    raise SystemExit(main())
