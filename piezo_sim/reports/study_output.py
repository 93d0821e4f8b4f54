"""
What the offline studies (``rate_sweep``, ``sensitivity``) share: output options and figures.

Each study prints a Markdown table and, on request, writes its records as JSON (``--json``)
and a PNG figure (``--figure``); the figure is a matplotlib one on the non-interactive Agg
backend, drawn by the study and saved here.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
import json
from typing import Any


def add_output_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--json PATH`` and ``--figure PNG`` to a study's command line."""
    parser.add_argument('--json', metavar='PATH', help='write the records as JSON')
    parser.add_argument('--figure', metavar='PNG', help='write the figure')


def write_outputs(args: argparse.Namespace, records: Sequence[dict[str, Any]],
                  plot: Callable[[Sequence[dict[str, Any]], str], None]) -> None:
    """Write the records as JSON and the figure where the options ask for them."""
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(records, stream, indent=2)
    if args.figure:
        plot(records, args.figure)


def new_figure(*grid: int, **subplots: Any) -> tuple[Any, Any]:
    """Return ``(figure, axes)`` of ``plt.subplots(*grid, **subplots)`` on the Agg backend."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt.subplots(*grid, **subplots)


def save_figure(fig: Any, path: str, dpi: int) -> None:
    """Lay out, write the PNG at ``dpi`` and close the figure."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
