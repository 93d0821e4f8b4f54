"""
Keep the generated reference pages true: ``python -m piezo_force_control.readme``.

The topic and parameter tables come from :mod:`piezo_force_control.messages.topics` and
:mod:`piezo_force_control.params`, between ``<!-- BEGIN name -->`` and ``<!-- END name -->``
markers in ``docs/topics.md`` and ``docs/parameters.md``; ``test/test_readme.py`` fails when
a page drifts from them.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
import re
import sys

from piezo_force_control import params
from piezo_force_control.messages import topics

BLOCKS = {'topics': topics.markdown_table, 'parameters': params.markdown_table}
PAGES = {'docs/topics.md': ('topics',), 'docs/parameters.md': ('parameters',)}
"""Each generated page (path from the repository root) and the blocks it must hold."""


def render(text: str, names: Iterable[str] = tuple(BLOCKS)) -> str:
    """Return ``text`` with the generated blocks ``names`` replaced by their current content."""
    for name in names:
        make = BLOCKS[name]
        pattern = re.compile(rf'(<!-- BEGIN {name} -->\n)(?:.*?\n)?(<!-- END {name} -->)', re.S)
        if not pattern.search(text):
            raise ValueError(f'no <!-- BEGIN {name} --> ... <!-- END {name} --> block')
        text = pattern.sub(lambda m: m.group(1) + make() + '\n' + m.group(2), text)
    return text


def main(argv: list[str] | None = None) -> int:
    """Rewrite the generated pages under the repository given (default: the current dir)."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) > 1:
        print('usage: python -m piezo_force_control.readme [REPOSITORY]', file=sys.stderr)
        return 2
    root = Path(argv[0] if argv else '.')
    for page, names in PAGES.items():
        path = root / page
        text = render(path.read_text(encoding='utf-8'), names)  # an error keeps the file
        path.write_text(text, encoding='utf-8')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
