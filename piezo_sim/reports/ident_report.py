"""
The main job's identification section: the simulated stage identified from its own bags.

Two excitation runs through ``plant_sim`` + ``excite`` + ``bag_recorder`` (free space and in
contact, shortened durations :data:`SHORT`), ``identify`` on the bags, its figures, and the
20 Hz scenario (proposed controller, offline) with the identified file against the true
parameters.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import functools
from pathlib import Path
from typing import Protocol

from piezo_force_control import params
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_force_control.model import ActuatorModel
from piezo_force_control.stage_id.excitation import Excitation
from piezo_force_control.stage_id.figures import write_figures
from piezo_force_control.stage_id.recording import load
from piezo_force_control.stage_id.stage import identify_stage, write
from piezo_sim.bringup import cli as bringup
from piezo_sim.bringup.lanes import run_in_lanes
from piezo_sim.bringup.run_result import Result
from piezo_sim.offline.runner import run_scenario

SHORT = {'excite.sine_duration': 1.0, 'excite.sine_frequency': 2.0,
         'excite.step_duration': 0.1, 'excite.chirp_duration': 0.3}
"""Excitation of the main job and of ``commission``: 1.45 s instead of the default 4.25 s (two
sine periods for the hysteresis, a 0.3 s chirp for the dynamics; docs/identification.md
compares it with longer ones)."""


PARAMETERS = ('mass', 'damping', 'stiffness')
"""The identified parameters compared with the plant's (kg, N s/m, N/m)."""


class _Parameters(Protocol):
    mass: float
    damping: float
    stiffness: float


@dataclass(frozen=True)
class Check:
    """An identified stage against the simulated plant's true parameters."""

    true: dict[str, float]
    """``plant_sim``'s value of each of :data:`PARAMETERS` (its defaults)."""
    errors_percent: dict[str, float]
    """``(identified / true - 1) * 100`` of each of :data:`PARAMETERS`."""
    rms_identified_N: float
    """RMS force error (N) of the 20 Hz scenario, proposed law, offline, identified file."""
    rms_true_N: float
    """The same with the true parameters (the package's own files)."""

    @property
    def ratio(self) -> float:
        """``rms_identified_N / rms_true_N`` (target <= 1.5)."""
        return self.rms_identified_N / self.rms_true_N


@functools.lru_cache(maxsize=1)
def _rms_true() -> float:
    return compute_metrics(run_scenario('disturbance_20hz', 'proposed')).rms_force_error_N


def check(identified: _Parameters, stage_file: Path) -> Check:
    """
    Compare ``identified`` (``stage_file``, written by ``identify``) with ``plant_sim``'s truth.

    The true parameters are ``plant_sim``'s defaults; the 20 Hz scenario runs offline with
    ``stage_file`` and without it.
    """
    plant = ActuatorModel.from_params(params.load_params(params.NODE_PLANT))
    true = {name: getattr(plant, name) for name in PARAMETERS}
    errors = {name: (getattr(identified, name) / true[name] - 1) * 100 for name in PARAMETERS}
    rms = compute_metrics(run_scenario('disturbance_20hz', 'proposed',
                                       files=[stage_file])).rms_force_error_N
    return Check(true, errors, rms, _rms_true())


def excitation_duration() -> float:
    """Return the sim time (s) of one run of the :data:`SHORT` excitation (50 ms at rest after)."""
    values = params.load_params(params.NODE_EXCITE, (), SHORT)
    return Excitation.from_params(values).duration + 0.05


def record_excitations(folder: Path, say: Callable[[str], None] = print,
                       extra_files: Sequence[str] = (),
                       extra: Mapping[str, Sequence[str]] | None = None, lanes: int = 2
                       ) -> tuple[list[Path], str]:
    """
    Run the free-space and the contact excitation through the nodes; return bags and error.

    ``bringup --excite`` and ``bringup --excite --contact`` of the :data:`SHORT` excitation on
    the simulated stage (``extra_files``: params files of another stage than the
    representative one), bags in ``folder/bags/{free,contact}``, logs in ``folder/logs/``,
    ``lanes`` runs at a time (:mod:`piezo_sim.bringup.lanes`: lockstep, so the bags are the
    same), each with the recorder in ``excite``'s process (``bringup --excite --compose``).
    ``extra``: more ``excite`` assignments (``name:=value``) of the run ``free`` or
    ``contact``. The error is empty when both runs went; else it names the run that failed
    and why.
    """
    duration = excitation_duration()
    assignments = [f'{name}:={value!r}' for name, value in SHORT.items()]
    runs = (('free', False), ('contact', True))

    def job(name: str, contact: bool, domain: int | None) -> Result:
        result = bringup.run('nominal', None, duration, extra_files=extra_files,
                             bag=str(folder / 'bags' / name),
                             log_dir=str(folder / 'logs' / name), excite=True, contact=contact,
                             compose=True,
                             overrides={params.NODE_EXCITE: [*assignments,
                                                             *(extra or {}).get(name, ())]},
                             domain_id=domain)
        say(f'      excite {name:8s} {result.wall_time:6.1f} s wall  '
            + ('ok' if result.ok else f'FAILED: {result.error or result.returncodes}'))
        return result

    results = run_in_lanes([functools.partial(job, *run) for run in runs], lanes)
    bags: list[Path] = []
    for (name, _), result in zip(runs, results):
        if not result.ok:
            return bags, f'the {name} excitation run failed: {result.error or result.returncodes}'
        bags.append(folder / 'bags' / name)
    return bags, ''


def section(out: Path, say: Callable[[str], None] = print) -> tuple[list[str], bool]:
    """Record, identify, compare; return the report's Markdown lines and whether all went."""
    folder = out / 'identification'
    duration = excitation_duration()
    bags, error = record_excitations(folder, say)
    if error:
        return ['## Identification', '', f'{error[0].upper()}{error[1:]}.', ''], False
    result = identify_stage([load(bag) for bag in bags])
    write(result, folder / 'stage.yaml')
    figures = write_figures(result, folder)
    found = check(result, folder / 'stage.yaml')
    rows = [f'| {name} | {getattr(result, name):.6g} | {found.true[name]:.6g} | '
            f'{found.errors_percent[name]:+.3f} |' for name in PARAMETERS]
    lines = ['## Identification (the simulated stage from its own bags)', '',
             f'`bringup --excite` (free space) and `bringup --excite --contact`, {duration:g} s '
             'of excitation each through the nodes (`identification/bags/`), then `identify` '
             '(`identification/stage.yaml`):', '', '```', result.summary(), '```', '',
             '| parameter | identified | true (plant_sim) | error (%) |', '| --- | --- | --- '
             '| --- |', *rows, '',
             f'20 Hz scenario, proposed controller (offline): RMS force error '
             f'{found.rms_identified_N * 1e6:.2f} uN with the identified file, '
             f'{found.rms_true_N * 1e6:.2f} uN with the true parameters: {found.ratio:.2f}x '
             '(target <= 1.5x).', '']
    lines += [f'![{p.stem}]({p.relative_to(out).as_posix()})' for p in figures] + ['']
    return lines, True
