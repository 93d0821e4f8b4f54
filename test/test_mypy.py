"""
Static type check of piezo_force_control with mypy, and the PEP 561 markers of the install.

The configuration (checked files, strictness, the third-party packages without type
information) is the ``[mypy]`` section of setup.cfg.
"""

import hashlib
from importlib.metadata import distributions
from pathlib import Path
import shutil
import subprocess
import sys
import sysconfig

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
CHECKED = 'piezo_force_control'  # setup.cfg's [mypy] files
CACHES = REPO_ROOT / 'build' / 'mypy_test'


def _cache_dir() -> Path:
    """
    Return the mypy cache for the current set of checked modules; remove the others.

    mypy's incremental cache misses a ``from package import module`` of a module deleted
    since it was written (the import passes), so a cache serves one set of module paths
    only: adding, moving or deleting a module starts a new one (a cold run, a few seconds).
    """
    root = REPO_ROOT / CHECKED
    paths = sorted(str(path.relative_to(root)) for pattern in ('*.py', '*.pyi')
                   for path in root.rglob(pattern))
    key = hashlib.sha256('\n'.join(paths).encode()).hexdigest()[:16]
    if CACHES.is_dir():
        for old in CACHES.iterdir():
            if old.name != key:
                shutil.rmtree(old, ignore_errors=True)
    return CACHES / key


@pytest.mark.linter
def test_mypy():
    result = subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', 'setup.cfg', '--cache-dir',
         str(_cache_dir()), '--no-color-output', '--no-error-summary'],
        cwd=REPO_ROOT, capture_output=True, text=True, check=False)
    report = (result.stdout + result.stderr).strip()
    errors = [line for line in report.splitlines() if ': error:' in line]
    assert result.returncode == 0, \
        f'mypy found {len(errors)} type errors (exit {result.returncode}):\n{report}'


@pytest.mark.parametrize('package', ['piezo_force_control', 'piezo_sim'])
def test_the_installed_copy_is_typed(package):
    # The copy in the environment's site-packages (scripts/env.sh installs it), not an
    # egg-info that a build may have left in the source tree.
    site = sysconfig.get_paths()['purelib']
    found = list(distributions(name='piezo_force_control', path=[site]))
    assert found, f'piezo_force_control is not installed in {site}'
    installed = {str(path) for path in found[0].files or ()}
    assert f'{package}/py.typed' in installed, \
        f'{package}/py.typed is not installed (setup.py package_data)'
