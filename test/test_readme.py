"""The README's generated tables and commands match the code."""

from pathlib import Path

from piezo_force_control import readme

ROOT = Path(__file__).resolve().parent.parent


def test_generated_tables_are_current():
    text = (ROOT / 'README.md').read_text(encoding='utf-8')
    assert readme.render(text) == text, (
        'README tables are stale: run `python -m piezo_force_control.readme README.md`')


def test_ci_runs_the_readme_test_command():
    text = (ROOT / 'README.md').read_text(encoding='utf-8')
    assert 'bash scripts/test.sh' in text and 'bash scripts/demo.sh' in text
    assert 'bash scripts/test.sh' in (ROOT / '.ci' / 'run').read_text(encoding='utf-8')
