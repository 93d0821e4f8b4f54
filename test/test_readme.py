"""The generated reference pages and the README's commands match the code."""

import importlib
from pathlib import Path
import re
import sys

from piezo_force_control import readme
import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCHMARKS = ROOT / 'benchmarks'
DOCS = ['README.md', *sorted(path.relative_to(ROOT).as_posix()
                             for path in (ROOT / 'docs').glob('*.md'))]
"""Every page that may hold a measured table (paths from the repository root)."""


def _benchmark(name: str):
    """Import a benchmark script as a module (benchmarks/ on the path, as when it runs)."""
    if str(BENCHMARKS) not in sys.path:
        sys.path.insert(0, str(BENCHMARKS))
    return importlib.import_module(name)


def _blocks():
    doc_blocks = _benchmark('doc_blocks')
    return [(page, match['name'], match['command'], match['body']) for page in DOCS
            for match in doc_blocks.BLOCK.finditer((ROOT / page).read_text(encoding='utf-8'))]


@pytest.mark.parametrize('page', sorted(readme.PAGES))
def test_generated_tables_are_current(page):
    text = (ROOT / page).read_text(encoding='utf-8')
    assert readme.render(text, readme.PAGES[page]) == text, (
        f'{page} is stale: run `python -m piezo_force_control.readme`')


def test_a_page_without_its_block_is_an_error():
    with pytest.raises(ValueError, match='BEGIN topics'):
        readme.render('no block here', ('topics',))


def test_ci_runs_the_readme_test_command():
    text = (ROOT / 'README.md').read_text(encoding='utf-8')
    assert 'bash scripts/test.sh' in text and 'bash scripts/demo.sh' in text
    assert 'bash scripts/test.sh' in (ROOT / '.ci' / 'run').read_text(encoding='utf-8')


def test_the_readme_is_short_and_its_links_resolve():
    text = (ROOT / 'README.md').read_text(encoding='utf-8')
    assert len(text.splitlines()) <= 200
    for page in [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]:
        for target in re.findall(r'\]\(([^)#]+)(?:#[^)]*)?\)', page.read_text(encoding='utf-8')):
            if not target.startswith(('http://', 'https://')):
                assert (page.parent / target).exists(), f'{page.name}: broken link {target}'


@pytest.mark.parametrize('page, name, command, body', _blocks(),
                         ids=lambda value: value if '\n' not in value else '')
def test_a_measured_table_names_the_benchmark_that_writes_it(page, name, command, body):
    # The BEGIN line's command (before a note) runs a benchmark that writes this block into
    # this page, and the block's tables have the layout that benchmark writes (its HEADERS).
    words = command.split(' | ')[0].split()
    assert words[0] == 'python' and words[1].startswith('benchmarks/'), command
    assert (ROOT / words[1]).is_file(), f'{page}: no {words[1]}'
    assert page in [value for option, value in zip(words, words[1:]) if option == '--out'], (
        f'{page}: {command} does not write this page')
    first = body.splitlines()[0]
    doc_blocks = _benchmark('doc_blocks')
    if ' | ' in command:  # a noted block: say so where the page is read, not only in a comment
        assert first.startswith('*Copied by hand') and command.split(' | ')[0] in first, first
    else:
        assert first == doc_blocks.caption(command), f'{page}: {first!r}'
    writer = _benchmark(Path(words[1]).stem)
    assert name in writer.HEADERS, f'{words[1]} writes no block {name}'
    assert doc_blocks.headers(body) == writer.HEADERS[name], (
        f'{page}: the {name} table is not in the layout {words[1]} writes: run `{command}`')


def test_a_write_replaces_its_blocks_only(tmp_path):
    doc_blocks = _benchmark('doc_blocks')
    page = tmp_path / 'page.md'
    other = '<!-- BEGIN other: python benchmarks/x.py --out page.md -->\nkept\n<!-- END other -->'
    page.write_text('intro\n<!-- BEGIN t: old command | copied by hand -->\n| a |\n| --- |\n'
                    f'| 1 |\n<!-- END t -->\n{other}\nend\n', encoding='utf-8')
    line = 'python benchmarks/x.py --out page.md'
    assert doc_blocks.write(str(page), {'t': lambda: '| a |\n| --- |\n| 2 |\n'}, line) == ['t']
    assert page.read_text(encoding='utf-8') == (
        f'intro\n<!-- BEGIN t: {line} -->\n{doc_blocks.caption(line)}\n\n| a |\n| --- |\n'
        f'| 2 |\n<!-- END t -->\n{other}\nend\n')
    with pytest.raises(SystemExit):
        doc_blocks.write(str(page), {'missing': lambda: ''}, line)


def test_every_block_a_benchmark_writes_is_on_a_page():
    written = {(Path(command.split()[1]).stem, name) for _, name, command, _ in _blocks()}
    for script in sorted(BENCHMARKS.glob('bench_*.py')):
        for name in getattr(_benchmark(script.stem), 'HEADERS', {}):
            assert (script.stem, name) in written, f'{script.name}: block {name} is on no page'


def test_a_table_copied_by_hand_names_a_command_that_exists():
    scripts = set(re.findall(r"'([a-z_0-9]+) = [a-z_.]+:[a-z_]+'",
                             (ROOT / 'setup.py').read_text(encoding='utf-8')))
    commands = [(page, command) for page in DOCS
                for marker in re.findall(r'<!-- copied by hand from: (.*?) -->',
                                         (ROOT / page).read_text(encoding='utf-8'))
                for command in re.findall(r'`([^`]+)`', marker)]
    assert commands, 'no marker found: the pattern no longer matches the pages'
    for page, command in commands:
        words = command.split()
        if words[0] == 'python':
            assert (ROOT / words[1]).is_file(), f'{page}: no {words[1]}'
        else:
            assert words[0] in scripts, f'{page}: no console script {words[0]}'
