"""The generated reference pages and the README's commands match the code."""

from pathlib import Path
import re

from piezo_force_control import readme
import pytest

ROOT = Path(__file__).resolve().parent.parent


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
