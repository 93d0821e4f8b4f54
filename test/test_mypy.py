"""
Static type check of piezo_force_control with mypy, and the PEP 561 markers of the install.

The configuration (checked files, strictness, the third-party packages without type
information) is the ``[mypy]`` section of setup.cfg; its cache lives under build/.
"""

from importlib.metadata import distributions
import os
import subprocess
import sys
import sysconfig

import pytest

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.linter
def test_mypy():
    result = subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', 'setup.cfg', '--no-color-output',
         '--no-error-summary'],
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
