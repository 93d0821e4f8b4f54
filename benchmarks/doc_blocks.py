"""
The tables a benchmark writes into the docs with ``--out FILE`` (not a benchmark itself).

A page holds each such table between two markers that name the command that writes it::

    <!-- BEGIN name: python benchmarks/bench_x.py ARGS -->
    *Written by `python benchmarks/bench_x.py ARGS`.*

    | ... the table(s) ... |
    <!-- END name -->

Run from the repository root, ``python benchmarks/bench_x.py ARGS`` (ARGS holding
``--out FILE``) measures and rewrites every block of that benchmark that FILE holds, the BEGIN
line and the visible first line with it. Text after `` | `` on the BEGIN line is a note
(``copied by hand, not yet written by it``) that the next write drops. Each benchmark with
``--out`` names its blocks and their tables' header rows in ``HEADERS``;
``test/test_readme.py`` checks that every block of the docs names such a benchmark and has
its layout.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
import re
import sys

BLOCK = re.compile(r'<!-- BEGIN (?P<name>[a-z0-9_]+): (?P<command>[^\n]*?) -->\n'
                   r'(?P<body>.*?)<!-- END (?P=name) -->', re.S)
"""A generated block: its name, the command (and note) on the BEGIN line, its body."""


def command(script: str, argv: Sequence[str]) -> str:
    """Return the command line of a benchmark run: ``python benchmarks/NAME.py ARGS``."""
    return ' '.join(['python', f'benchmarks/{Path(script).name}', *argv])


def caption(line: str) -> str:
    """Return the visible first line of a block written by the command ``line``."""
    return f'*Written by `{line}`.*'


def headers(body: str) -> tuple[str, ...]:
    """Return the header row of each Markdown table in ``body`` (the row above ``| --- |``)."""
    lines = body.splitlines()
    return tuple(above for above, line in zip(lines, lines[1:])
                 if above.startswith('|') and line.startswith('| ---'))


def write(path: str, makers: Mapping[str, Callable[[], str]], line: str) -> list[str]:
    """
    Rewrite the blocks of ``makers`` that the page at ``path`` holds; return their names.

    ``makers`` maps a block name to a function that measures and returns the block's Markdown;
    ``line`` is the command that goes on each BEGIN line. Only the blocks the page holds are
    measured; a page with none of them is an error (exit), so a mistyped path writes nothing.
    """
    page = Path(path)
    text = page.read_text(encoding='utf-8')
    names = list(dict.fromkeys(m['name'] for m in BLOCK.finditer(text) if m['name'] in makers))
    if not names:
        sys.exit(f'{path} holds no block of {", ".join(makers)} (<!-- BEGIN name: ... -->)')
    bodies = {name: makers[name]().rstrip('\n') for name in names}

    def fill(match: re.Match) -> str:
        name = match['name']
        if name not in bodies:
            return match.group(0)
        return (f'<!-- BEGIN {name}: {line} -->\n{caption(line)}\n\n{bodies[name]}\n'
                f'<!-- END {name} -->')

    page.write_text(BLOCK.sub(fill, text), encoding='utf-8')
    print(f'wrote {", ".join(names)} into {path}', file=sys.stderr)
    return names
