"""
``stage_emulator``: a simulated stage as a PI GCS controller (TCP) and Net F/T sensor (UDP).

Prints one line ``stage_emulator ready: gcs HOST:PORT rdt HOST:PORT`` when both listen (port
0 picks free ports), runs until SIGINT/SIGTERM (or ``--duration``), exit code 0. Scheduled
faults (``--fault``, repeatable; T in seconds after the start):
``drop@T`` (hang up every client), ``error@T:CODE`` (the next ERR? reports CODE),
``rdt-malformed@T:N``, ``rdt-out-of-order@T:N``, ``rdt-status@T:N`` (the next N packets) and
``rdt-pause@T:S`` (no packet for S seconds). With ``--faults-from command`` T counts from
the first ``SVA`` that changes the voltage (a closed loop's first command) instead of the
start; each fault prints ``stage_emulator fault SPEC at T_SYS`` (system time, s).
``--event-log PATH`` writes, at exit, every applied ``SVA`` and every non-zero ``ERR?`` reply
as CSV ``time_s,event,value`` (system time, s; ``SVA``: V; ``ERR``: the code).
``--variant mass=+0.3,object_stiffness=2`` simulates a stage that differs from the
representative one (:mod:`piezo_sim.emulator.variant`), on top of the ``--params`` files.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import replace
import signal
import sys
import threading
import time

from piezo_force_control import params
from piezo_sim.emulator.gcs_server import GcsDevice
from piezo_sim.emulator.stage import Emulator
from piezo_sim.emulator.variant import merged, StageVariant


def _fault(emulator: Emulator, spec: str) -> tuple[float, Callable[[], None]]:
    name, _, rest = spec.partition('@')
    when, _, argument = rest.partition(':')
    actions = {
        'drop': lambda: emulator.gcs.drop_connections(),
        'error': lambda: emulator.gcs.inject_error(int(argument or 10)),
        'rdt-malformed': lambda: emulator.rdt.malformed(int(argument or 1)),
        'rdt-out-of-order': lambda: emulator.rdt.out_of_order(int(argument or 1)),
        'rdt-status': lambda: emulator.rdt.bad_status(int(argument or 1)),
        'rdt-pause': lambda: emulator.rdt.pause(float(argument or 0.1)),
    }
    if name not in actions or not when:
        raise ValueError(f'--fault {spec!r}: expected NAME@T[:ARG] with NAME one of '
                         + ', '.join(actions))
    return float(when), actions[name]


def main(argv: list[str] | None = None) -> int:
    """Run the emulator until a signal; return the exit code."""
    parser = argparse.ArgumentParser(prog='stage_emulator', description=__doc__.split('\n')[1])
    parser.add_argument('--host', default='127.0.0.1')
    parser.add_argument('--port', type=int, default=50000, help='GCS TCP port (0: free)')
    parser.add_argument('--rdt-port', type=int, default=49152, help='RDT UDP port (0: free, '
                        '-1: none)')
    parser.add_argument('--rdt-rate', type=float, default=2000.0, help='RDT records/s')
    parser.add_argument('--params', action='append', default=[],
                        help='plant_sim params file of the simulated stage (repeatable)')
    parser.add_argument('--axis', default='1', help='GCS axis identifier')
    parser.add_argument('--unit', default='UM', help='position unit PUN? reports')
    parser.add_argument('--voltage-min', type=float, help='VMI? (V; default: the plant\'s)')
    parser.add_argument('--voltage-max', type=float, help='VMA? (V; default: the plant\'s)')
    parser.add_argument('--force-sensitivity', type=float, default=10.0,
                        help='analog input volts per newton')
    parser.add_argument('--fault', action='append', default=[], help='scheduled fault')
    parser.add_argument('--faults-from', choices=('start', 'command'), default='start',
                        help='what fault times count from (command: the first SVA that '
                        'changes the voltage)')
    parser.add_argument('--event-log', metavar='PATH', help='CSV of SVA and ERR? events')
    parser.add_argument('--duration', type=float, default=0.0, help='s (0: until a signal)')
    parser.add_argument('--variant', default='', metavar='KEY=VALUE,...',
                        help='how the stage differs from the representative one: mass, '
                        'damping, stiffness (fractions), hysteresis, object_stiffness '
                        '(factors), object_position (m)')
    parser.add_argument('--realtime-priority', type=int, default=None, metavar='P',
                        help='SCHED_FIFO priority 1-99 of the emulator (the stage) once it '
                        'listens (default: the params files\' plant_sim realtime_priority; 0: '
                        'the default policy); refused: a warning')
    parser.add_argument('--gc-freeze', action='store_true',
                        help='gc.freeze() once it listens (or the params files\' gc_freeze)')
    args = parser.parse_args(argv)
    try:
        values = params.load_params(params.NODE_PLANT, args.params)
        values = merged(values, StageVariant.parse(args.variant))
    except (OSError, ValueError) as error:
        print(f'stage_emulator: {error}', file=sys.stderr)
        return 2
    device = replace(GcsDevice(), axis=args.axis, unit=args.unit,
                     force_sensitivity=args.force_sensitivity,
                     voltage_min=(values['voltage_min'] if args.voltage_min is None
                                  else args.voltage_min),
                     voltage_max=(values['voltage_max'] if args.voltage_max is None
                                  else args.voltage_max))
    try:
        emulator = Emulator(values, device, args.host, args.port,
                            None if args.rdt_port < 0 else args.rdt_port, args.rdt_rate)
        faults = [_fault(emulator, spec) for spec in args.fault]
    except (OSError, ValueError) as error:
        print(f'stage_emulator: {error}', file=sys.stderr)
        return 2
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    timers = [threading.Timer(when, _announced(spec, action))
              for spec, (when, action) in zip(args.fault, faults)]
    with emulator:
        rdt = f' rdt {args.host}:{emulator.rdt.port}' if emulator.rdt else ''
        print(f'stage_emulator ready: gcs {args.host}:{emulator.gcs.port}{rdt}', flush=True)
        _realtime(values, args)
        end = time.monotonic() + args.duration if args.duration else float('inf')
        if args.faults_from == 'command':
            _wait_for_command(emulator, stop, end)
        for timer in timers:
            timer.daemon = True
            timer.start()
        while not stop.wait(0.1) and time.monotonic() < end:
            pass
        for timer in timers:
            timer.cancel()
    if args.event_log:
        _write_events(emulator, args.event_log)
    return 0


def _realtime(values: dict, args: argparse.Namespace) -> None:
    """Apply the real-time options (:mod:`piezo_force_control.scheduling`); print them."""
    from piezo_force_control import scheduling
    priority = values['realtime_priority'] if args.realtime_priority is None else (
        args.realtime_priority)
    if not 0 <= priority <= scheduling.PRIORITY_MAX:
        print(f'stage_emulator: --realtime-priority {priority} must be in 0..99: ignored',
              file=sys.stderr, flush=True)
        priority = 0
    options = scheduling.Options(priority, values['lock_memory'],
                                 values['gc_freeze'] or args.gc_freeze)
    if options.any:
        report = scheduling.apply(options)
        for warning in report.warnings:
            print(f'stage_emulator: {warning}', file=sys.stderr, flush=True)
        print(f'stage_emulator real time: {report.summary()}', flush=True)


def _announced(spec: str, action: Callable[[], None]) -> Callable[[], None]:
    def run() -> None:
        print(f'stage_emulator fault {spec} at {time.time():.6f}', flush=True)
        action()
    return run


def _wait_for_command(emulator: Emulator, stop: threading.Event, end: float) -> None:
    """Return once an SVA has changed the voltage of the first one (or at a stop)."""
    seen = 0
    while not stop.wait(0.001) and time.monotonic() < end:
        voltages = emulator.gcs.voltages
        if len(voltages) > 1 and any(value != voltages[0][1]
                                     for _, value in voltages[max(seen, 1):]):
            return
        seen = len(voltages)


def _write_events(emulator: Emulator, path: str) -> None:
    """Write the SVA and ERR? events as CSV in system time (s)."""
    offset = time.time() - time.monotonic()
    events = sorted([(t, 'SVA', v) for t, v in emulator.gcs.voltages]
                    + [(t, 'ERR', float(c)) for t, c in emulator.gcs.errors])
    with open(path, 'w', encoding='utf-8') as out:
        out.write('time_s,event,value\n')
        for when, event, value in events:
            out.write(f'{when + offset:.6f},{event},{value!r}\n')


if __name__ == '__main__':
    raise SystemExit(main())
