"""The robustness section of the main job's report (``demo``): run a study, return Markdown."""

from __future__ import annotations

from pathlib import Path

from piezo_sim.studies.robustness import cli


def section(out: Path, runs: int = 40, duration: float = 0.5, seed: int = 0,
            scheduler: str = 'processes', progress: bool = False) -> list[str]:
    """
    Run the default study into ``out/robustness/`` and return the report's Markdown lines.

    Writes ``robustness.json`` (records), ``robustness.png`` (box plots) and the worst cases
    (``robustness_worst/``) there, through the ``robustness`` command's own code path.
    """
    folder = out / 'robustness'
    folder.mkdir(parents=True, exist_ok=True)
    argv = ['--runs', str(runs), '--seed', str(seed), '--duration', repr(duration),
            '--json', str(folder / 'robustness.json'), '--scheduler', scheduler,
            '--plot', str(folder / 'robustness.png')]
    args = cli.build_parser().parse_args(argv + ([] if progress else ['--no-progress']))
    study, records, controllers = cli.run(args)
    worst = cli.finish(args, study, records, controllers)
    shares = cli.summary.best_shares(records, controllers)
    best = ', '.join(f'{name} on {share * 100:.1f} %' for name, share in
                     sorted(shares.items(), key=lambda item: -item[1]))
    ranges = '; '.join(f'{d.name} {d.distribution} [{d.low:g}, {d.high:g}]'
                       for d in study.dimensions)
    return [
        '## Robustness study (offline, Monte Carlo)', '',
        f'{runs} sampled stages x {len(controllers)} controllers, {duration:g} s each at '
        f'10 kHz, seed {seed}, every controller on the same cases. Sampled: {ranges}; fixed: '
        f'{study.fixed}. Unstable: a non-finite signal or a steady-window error above half '
        'of F_d. Full study: `demo --robustness-runs 1000 --robustness-duration 2` or '
        '`robustness --runs 1000 --scheduler processes --json PATH`.', '',
        cli.summary.markdown(records, controllers), '',
        f'Least RMS force error per sampled stage (stable runs only): {best}.', '',
        '![robustness](robustness/robustness.png)', '',
        f'Worst cases ({len(worst)} scenario files, re-run with `paper_scenarios --scenario '
        'nominal --params FILE`): `robustness/robustness_worst/`.', '',
    ]
