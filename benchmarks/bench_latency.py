"""
Where the real-time loop's latency goes, per scheduling configuration, in one run (not a test).

    python benchmarks/bench_latency.py [--seconds 5] [--rounds 2] [--configs a,b,...]
    python benchmarks/bench_latency.py --stage emulator [--params config/stage_200hz.yaml]

Each configuration runs ``bringup --realtime`` (``config/realtime.yaml``: 1 kHz, D = 1, the
mode it sets; nominal scenario, no recorder) for ``--seconds`` of wall time; the
configurations are interleaved round by round (``--rounds``), so that the machine's load
falls on all of them alike and the figures compare as ratios. Per configuration, over all
its rounds, from the plant's end-of-run line
(``piezo_sim.plant.timing.TimingRecord.report``): the achieved rate, the answer latency
(command receipt minus the stamp of the sample it answers) p50 / p99 / max (max over rounds,
percentiles the median of the rounds'), the share of periods held by the delayed command
gate (misses) from the first applied command on (the start-up, before the controller
answers, is not the loop's) and the late answers; the CPU time of each node
(``PIEZO_CPU_REPORT``); the guard's demotions (``scheduling.realtime_guard``) and the faults
latched.

``--stage emulator`` runs ``bringup --stage emulator`` instead: the figures are the bridge's
``/diagnostics`` (rate, latency p50 / p99, missed deadlines in the ``late`` column; the last
report in a bag of the run), the bridge taking the place of the plant; PI (mode ``pi``); the
emulator (the stage) gets the plant's options (``scheduling.emulator_args_for``).

Configurations: ``default`` (no policy), ``gc_freeze``, ``fifo`` (every loop node at
SCHED_FIFO 10), ``fifo_ranked`` (the critical path first: plant / bridge 12, controller 11,
observer 10), ``fifo_plant`` (the plant or bridge alone at 10), ``fifo_gc`` (``fifo_ranked``
and ``gc_freeze``), ``fifo_gc_lock`` (and ``lock_memory``), ``compose`` (observer in the
controller's process), ``compose_fifo_gc``.
"""

import argparse
import os
from pathlib import Path
import re
import statistics
import tempfile

from piezo_force_control import params
from piezo_sim.bringup import cli as bringup, scheduling

PLANT, OBS, CTRL, BRIDGE = (params.NODE_PLANT, params.NODE_OBSERVER, params.NODE_CONTROLLER,
                            params.NODE_BRIDGE)
LOOP = (PLANT, OBS, CTRL, BRIDGE)


def _each(assignment, nodes=LOOP):
    return {node: [assignment] for node in nodes}


def _merge(*parts):
    merged = {}
    for part in parts:
        for node, assignments in part.items():
            merged.setdefault(node, []).extend(assignments)
    return merged


RANKED = {PLANT: ['realtime_priority:=12'], BRIDGE: ['realtime_priority:=12'],
          CTRL: ['realtime_priority:=11'], OBS: ['realtime_priority:=10']}
GC = _each('gc_freeze:=true')
CONFIGS = {
    'default': ({}, False),
    'gc_freeze': (GC, False),
    'fifo': (_each('realtime_priority:=10'), False),
    'fifo_ranked': (RANKED, False),
    'fifo_plant': (_each('realtime_priority:=10', (PLANT, BRIDGE)), False),
    'fifo_gc': (_merge(RANKED, GC), False),
    'fifo_gc_lock': (_merge(RANKED, GC, _each('lock_memory:=true')), False),
    'compose': ({}, True),
    'compose_fifo_gc': (_merge(RANKED, GC), True),
}
"""name: (per-node ``-p`` assignments, compose)."""

_REPORT = re.compile(
    r'real-time: (?P<rate>[\d.]+) Hz achieved.*?command latency p50 (?P<p50>\d+) us, '
    r'p99 (?P<p99>\d+) us, max (?P<max>\d+) us.*?transport_delay \d+: (?P<applied>\d+) '
    r'commands applied, (?P<held>\d+) periods held.*?, (?P<late>\d+) late'
    r'(?:; since the first applied command: (?P<closed_held>\d+) of (?P<closed>\d+) periods)?')
_CPU = re.compile(r'\[cpu\] ([\w, ]+): ([\d.]+) s')


def _priority(overrides):
    found = [int(a.split(':=')[1]) for assignments in overrides.values() for a in assignments
             if a.startswith('realtime_priority:=')]
    return max(found, default=0)


def run_sim(name, seconds, folder):
    """Run one configuration once through plant_sim; return its figures (dict)."""
    overrides, compose = CONFIGS[name]
    logs = folder / name
    with scheduling.realtime_guard(_priority(overrides), str(logs)):
        result = bringup.run('nominal', None, seconds, log_dir=str(logs), realtime=True,
                             overrides=overrides, compose=compose,
                             run_timeout=seconds + 120.0)
    figures = {'ok': result.ok, 'faults': list(result.faults), 'error': result.error}
    plant = (logs / f'{PLANT}.log').read_text(errors='replace')
    match = _REPORT.search(plant)
    if match:
        figures.update({k: float(v) for k, v in match.groupdict().items() if v is not None})
    figures['cpu'] = {}
    for log in logs.glob('*.log'):
        for names, seconds_cpu in _CPU.findall(log.read_text(errors='replace')):
            figures['cpu'][names] = float(seconds_cpu)
    guard = logs / 'realtime_guard.log'
    figures['demoted'] = re.findall(r'\((\w+)\) used', guard.read_text()) if guard.exists() else []
    refused = [line for log in logs.glob('*.log') for line in log.read_text(
        errors='replace').splitlines() if 'refused' in line]
    figures['refused'] = refused
    return figures


def run_emulator(name, seconds, files, folder):
    """Run one configuration once through the emulator; return the bridge's figures."""
    from piezo_sim.reports.stage_figures import loop_figures
    overrides, _ = CONFIGS[name]
    logs = folder / name
    bag = folder / f'{name}_bag'
    with scheduling.realtime_guard(_priority(overrides), str(logs)):
        result = bringup.run('nominal', 'pi', seconds, files, bag=str(bag), log_dir=str(logs),
                             stage='emulator', overrides=overrides, expect_fault=True,
                             run_timeout=seconds + 120.0,
                             emulator_args=scheduling.emulator_args_for(overrides.get(PLANT, [])))
    figures = {'ok': result.ok, 'faults': list(result.faults), 'error': result.error}
    if bag.exists():
        found = loop_figures(bag, 1.0)
        for key, out in (('rate', 'rate'), ('latency_p50_ms', 'p50'),
                         ('latency_p99_ms', 'p99'), ('missed_deadlines', 'late')):
            try:
                figures[out] = float(found.get(key))
            except (TypeError, ValueError):
                pass
        for key in ('p50', 'p99'):  # ms in the diagnostics, us here
            if key in figures:
                figures[key] *= 1e3
    guard = logs / 'realtime_guard.log'
    figures['demoted'] = re.findall(r'\((\w+)\) used', guard.read_text()) if guard.exists() else []
    figures['cpu'] = {}
    for log in logs.glob('*.log'):
        for names, seconds_cpu in _CPU.findall(log.read_text(errors='replace')):
            figures['cpu'][names] = float(seconds_cpu)
    return figures


def _median(runs, key):
    values = [r[key] for r in runs if key in r]
    return statistics.median(values) if values else float('nan')


def main():
    """Run the configurations round by round and print one table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--seconds', type=float, default=5.0, help='wall time per run (s)')
    parser.add_argument('--rounds', type=int, default=2)
    parser.add_argument('--configs', default='default,gc_freeze,fifo_ranked,fifo_gc,compose')
    parser.add_argument('--stage', default='sim', choices=('sim', 'emulator'))
    parser.add_argument('--params', action='append', default=[], metavar='FILE',
                        help='--stage emulator: params file after realtime.yaml')
    args = parser.parse_args()
    names = args.configs.split(',')
    unknown = [n for n in names if n not in CONFIGS]
    if unknown:
        parser.error(f'unknown configuration(s) {unknown}; known: {", ".join(CONFIGS)}')
    if args.stage == 'emulator':
        names = [n for n in names if not CONFIGS[n][1]]  # compose: the simulator only
    os.environ['PIEZO_CPU_REPORT'] = '1'
    runs = {name: [] for name in names}
    with tempfile.TemporaryDirectory(prefix='bench-latency-') as tmp:
        for round_ in range(args.rounds):
            for name in names:
                folder = Path(tmp, f'round{round_}')
                figures = (run_sim(name, args.seconds, folder) if args.stage == 'sim' else
                           run_emulator(name, args.seconds, args.params, folder))
                runs[name].append(figures)
                print(f'round {round_ + 1} {name}: {figures}', flush=True)
    load = os.getloadavg()
    print(f'\n{args.stage}, 1 kHz, {args.seconds:g} s x {args.rounds} rounds per configuration; '
          f'load average now {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}')
    print('| configuration | achieved (Hz) | latency p50 / p99 / max (us) | periods held after '
          'the loop closed (per round) | late answers | CPU s per node | guard demoted | '
          'faults |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- |')
    for name in names:
        rs = runs[name]
        most = max((r['max'] for r in rs if 'max' in r), default=float('nan'))
        cpu = {}
        for r in rs:
            for node, value in r['cpu'].items():
                cpu.setdefault(node, []).append(value)
        cpu_text = ', '.join(f'{n.replace("disturbance_", "").replace("force_", "")} '
                             f'{statistics.median(v):.1f}' for n, v in sorted(cpu.items()))
        faults = sum(len(r['faults']) for r in rs) + sum(bool(r['error']) for r in rs)
        demoted = sum(len(r['demoted']) for r in rs)
        held = [f'{r["closed_held"] / r["closed"]:.1%}' for r in rs if r.get('closed')]
        if not held:  # the emulator: the bridge's count, no closed-loop share
            held = [f'{r["held"]:.0f}' for r in rs if 'held' in r]
        late = [r['late'] for r in rs if 'late' in r]
        print(f'| {name} | {_median(rs, "rate"):.0f} | {_median(rs, "p50"):.0f} / '
              f'{_median(rs, "p99"):.0f} / {most:.0f} | '
              f'{", ".join(held) or "-"} | {" + ".join(f"{x:.0f}" for x in late)} '
              f'| {cpu_text} | {demoted} | {faults} |')


if __name__ == '__main__':
    main()
