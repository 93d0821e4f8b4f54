"""
``identify BAG... --out FILE.yaml``: identify a stage from its recordings, write a params file.

A free-space excitation bag (``bringup --excite --bag PATH``) gives the hysteresis model and
the dynamics; a contact bag (``bringup --excite --contact --bag PATH``, or any run in contact)
the stiffness k and the environment k_e, c_e with suggested M_c, C_c. Prints a summary and
writes PNG figures next to the params file. Bad input: a message, nothing written, exit 1.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from piezo_force_control.stage_id.fit import IdentificationError
from piezo_force_control.stage_id.recording import load, RecordingError
from piezo_force_control.stage_id.stage import identify_stage, write


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point of ``identify``."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('bags', nargs='+', metavar='BAG', help='recorded bag folders')
    parser.add_argument('--out', required=True, metavar='FILE.yaml', help='params file to write')
    parser.add_argument('--stiffness', type=float, default=None,
                        help='stage stiffness k (N/m) from a data sheet, without a contact bag')
    parser.add_argument('--settling-time', type=float, default=0.015,
                        help='desired force settling time (s) for the M_c, C_c suggestion')
    parser.add_argument('--contact-force', type=float, default=1e-3,
                        help='force (N) above which a sample is in contact')
    parser.add_argument('--namespace', default='', help='namespace the system ran in')
    parser.add_argument('--figures', default=None, metavar='DIR',
                        help='folder of the PNG figures (default: next to --out)')
    parser.add_argument('--no-figures', action='store_true', help='write no figures')
    args = parser.parse_args(argv)
    try:
        recordings = [load(bag, args.namespace) for bag in args.bags]
        result = identify_stage(recordings, args.stiffness, args.contact_force,
                                args.settling_time)
        write(result, args.out)
    except (RecordingError, IdentificationError) as error:
        print(f'identify: {error}; nothing written', file=sys.stderr)
        return 1
    print(result.summary())
    print(f'-> {args.out}')
    if not args.no_figures:
        from piezo_force_control.stage_id.figures import write_figures
        folder = args.figures or str(Path(args.out).with_suffix('')) + '_figures'
        for path in write_figures(result, folder):
            print(f'-> {path}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
