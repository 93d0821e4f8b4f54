"""
How fast every node stops on SIGINT and SIGTERM, under full CPU load (prints figures).

Starts ``plant_sim``, ``disturbance_observer``, ``force_controller`` and ``bag_recorder`` in
lockstep (endless run), waits until the loop runs, sends one signal to every node at once and
measures each node's time to exit; repeated ``--tries`` times, alternating SIGINT and SIGTERM,
with ``--burners`` CPU-burning processes beside it. The target: every node gone within 2 s,
every time, with exit code 0. Run: ``python benchmarks/bench_shutdown.py --tries 100``.
"""

import argparse
import multiprocessing
import os
import signal
import subprocess
import sys
import tempfile
import time

from piezo_force_control import params
from piezo_sim.bringup import processes
from piezo_sim.offline.runner import params_files


def _burn() -> None:
    while True:
        pass


def _running(log: str) -> bool:
    try:
        with open(log, encoding='utf-8') as text:
            return 'lockstep starts' in text.read()
    except FileNotFoundError:
        return False


def one_try(folder: str, signum: int) -> dict[str, tuple[float, int]]:
    """Start the loop, signal every node, return ``{node: (seconds to exit, exit code)}``."""
    files = params_files('nominal')
    nodes = {params.NODE_RECORDER: [f'bag_path:={folder}/bag'],
             params.NODE_OBSERVER: [], params.NODE_CONTROLLER: [],
             params.NODE_PLANT: ['wait_for_recorder:=true', 'startup_subscribers:=3']}
    procs = {}
    logs = {}
    for node, extra in nodes.items():
        logs[node] = os.path.join(folder, f'{node}.log')
        with open(logs[node], 'w', encoding='utf-8') as out:
            procs[node] = subprocess.Popen(
                processes.node_command(node, files, ['use_sim_time:=true'] + extra), stdout=out,
                stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 60.0
    while not _running(logs[params.NODE_PLANT]) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)  # the loop runs: messages in flight in every node
    sent = time.monotonic()
    for proc in procs.values():
        proc.send_signal(signum)
    result: dict[str, tuple[float, int]] = {}
    while len(result) < len(procs) and time.monotonic() < sent + 10.0:
        for node, proc in procs.items():
            if node not in result and proc.poll() is not None:
                result[node] = (time.monotonic() - sent, proc.returncode)
        time.sleep(0.005)
    for node, proc in procs.items():
        if node not in result:
            proc.kill()
            proc.wait()
            result[node] = (float('inf'), -9)
    return result


def main() -> int:
    """Run the stress test and print per-node worst times and failures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--tries', type=int, default=20)
    parser.add_argument('--burners', type=int, default=os.cpu_count() or 2)
    args = parser.parse_args()
    burners = [multiprocessing.Process(target=_burn, daemon=True) for _ in range(args.burners)]
    for burner in burners:
        burner.start()
    worst: dict[str, float] = {}
    failures = []
    try:
        for n in range(args.tries):
            signum = (signal.SIGINT, signal.SIGTERM)[n % 2]
            with tempfile.TemporaryDirectory() as folder:
                result = one_try(folder, signum)
            for node, (seconds, code) in result.items():
                worst[node] = max(worst.get(node, 0.0), seconds)
                if code != 0 or seconds > 2.0:
                    failures.append((n, signal.Signals(signum).name, node, seconds, code))
            print(f'try {n + 1}/{args.tries} {signal.Signals(signum).name}: ' + ', '.join(
                f'{node} {seconds:.2f} s ({code})' for node, (seconds, code) in result.items()),
                file=sys.stderr)
    finally:
        for burner in burners:
            burner.terminate()
    print(f'{args.tries} tries with {args.burners} CPU burners; worst time to exit: '
          + ', '.join(f'{node} {seconds:.2f} s' for node, seconds in worst.items()))
    print(f'failures (exit code != 0 or > 2 s): {len(failures)}')
    for failure in failures:
        print('  try {} {} {}: {:.2f} s, exit code {}'.format(*failure))
    return 1 if failures else 0


if __name__ == '__main__':
    raise SystemExit(main())
