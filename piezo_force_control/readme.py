"""
Keep the README's generated tables true: ``python -m piezo_force_control.readme README.md``.

The topic and parameter tables come from :mod:`piezo_force_control.topics` and
:mod:`piezo_force_control.params`, between ``<!-- BEGIN name -->`` and ``<!-- END name -->``
markers; ``test/test_readme.py`` fails when the README drifts from them.
"""

from __future__ import annotations

import re
import sys

from piezo_force_control import params, topics

BLOCKS = {'topics': topics.markdown_table, 'parameters': params.markdown_table}


def render(text: str) -> str:
    """Return ``text`` with every generated block replaced by its current content."""
    for name, make in BLOCKS.items():
        pattern = re.compile(rf'(<!-- BEGIN {name} -->\n)(?:.*?\n)?(<!-- END {name} -->)', re.S)
        if not pattern.search(text):
            raise ValueError(f'README has no <!-- BEGIN {name} --> ... <!-- END {name} --> block')
        text = pattern.sub(lambda m: m.group(1) + make() + '\n' + m.group(2), text)
    return text


def main(argv: list[str] | None = None) -> int:
    """Rewrite the README given as the only argument."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print('usage: python -m piezo_force_control.readme README.md', file=sys.stderr)
        return 2
    with open(argv[0], encoding='utf-8') as stream:
        text = render(stream.read())  # before opening for writing: an error keeps the file
    with open(argv[0], 'w', encoding='utf-8') as stream:
        stream.write(text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
