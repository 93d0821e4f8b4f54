"""
The package builds and installs the way ROS 2 tools expect.

* ``colcon build`` (the venv's colcon, isolated install layout, temporary build/install/log
  bases) succeeds and installs the share files and the console scripts under
  ``lib/piezo_force_control/``, where ``ros2 run`` looks for them.
* A plain non-editable ``pip install .`` puts the console scripts on ``<prefix>/bin`` and the
  data files under ``<prefix>/share`` (setup.cfg's ``[install] install_scripts`` must not
  redirect them).
"""

import configparser
import glob
import importlib.metadata
import os
import subprocess
import sys
import sysconfig

import pytest

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = 'piezo_force_control'
BIN_DIR = os.path.dirname(sys.executable)
# Console scripts that must exist whatever else setup.py declares.
KNOWN_SCRIPTS = ('paper_scenarios', 'tune_pi')
TIMEOUT_S = 300


def _source_data_files():
    """Share-relative paths of the data files the source tree must install."""
    expected = ['package.xml']
    for pattern in ('config/*.yaml', 'config/scenarios/*.yaml', 'launch/*.launch.py'):
        expected += sorted(os.path.relpath(path, REPO_ROOT)
                           for path in glob.glob(os.path.join(REPO_ROOT, pattern))
                           if os.path.isfile(path))
    return expected


def _console_scripts(egg_info_dir):
    """Console-script names declared in an egg-info's entry_points.txt."""
    parser = configparser.ConfigParser()
    parser.read(os.path.join(egg_info_dir, 'entry_points.txt'))
    return sorted(parser['console_scripts']) if parser.has_section('console_scripts') else []


def _run(cmd, cwd, env):
    result = subprocess.run(cmd, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, timeout=TIMEOUT_S, check=False)
    assert result.returncode == 0, '%s failed (exit %d):\n%s' % (
        ' '.join(cmd), result.returncode, result.stdout[-6000:])
    return result.stdout


def _assert_share_tree(prefix):
    share = os.path.join(prefix, 'share', PACKAGE)
    marker = os.path.join(prefix, 'share', 'ament_index', 'resource_index', 'packages', PACKAGE)
    assert os.path.isfile(marker), 'no ament resource index marker ' + marker
    missing = [rel for rel in _source_data_files()
               if not os.path.isfile(os.path.join(share, rel))]
    assert not missing, 'not installed under %s: %s' % (share, missing)


def _assert_executables(directory, names):
    missing = [name for name in names
               if not os.access(os.path.join(directory, name), os.X_OK)]
    assert not missing, 'no executable in %s for: %s (has: %s)' % (
        directory, missing, sorted(os.listdir(directory)) if os.path.isdir(directory) else '-')


@pytest.mark.build
def test_colcon_build_installs_share_files_and_executables(tmp_path):
    colcon = os.path.join(BIN_DIR, 'colcon')
    assert os.access(colcon, os.X_OK), 'no colcon next to %s' % sys.executable
    env = dict(os.environ, COLCON_HOME=str(tmp_path / 'colcon_home'))
    install = tmp_path / 'install'
    output = _run([colcon, '--log-base', str(tmp_path / 'log'), 'build',
                   '--base-paths', REPO_ROOT,
                   '--build-base', str(tmp_path / 'build'),
                   '--install-base', str(install),
                   '--event-handlers', 'console_direct+'],
                  cwd=str(tmp_path), env=env)
    assert 'Finished <<< ' + PACKAGE in output, output[-6000:]

    prefix = install / PACKAGE
    _assert_share_tree(str(prefix))

    egg_infos = glob.glob(str(prefix / 'lib' / 'python*' / 'site-packages' / (PACKAGE + '-*')))
    assert len(egg_infos) == 1, egg_infos
    scripts = _console_scripts(egg_infos[0])
    assert set(KNOWN_SCRIPTS) <= set(scripts), scripts
    _assert_executables(str(prefix / 'lib' / PACKAGE), scripts)


@pytest.mark.build
def test_pip_install_puts_console_scripts_on_bin(tmp_path):
    # A fresh non-editable install into a scratch prefix, built outside the source tree.
    extra_cfg = tmp_path / 'setup-extra.cfg'
    extra_cfg.write_text('[build]\nbuild_base = {0}/build\n[egg_info]\negg_base = {0}\n'.format(
        tmp_path))
    env = dict(os.environ, DIST_EXTRA_CONFIG=str(extra_cfg), PIP_DISABLE_PIP_VERSION_CHECK='1')
    prefix = tmp_path / 'prefix'
    # --ignore-installed: without it pip uninstalls the copy in the running venv.
    _run([sys.executable, '-m', 'pip', 'install', '-q', '--no-deps', '--no-build-isolation',
          '--no-compile', '--ignore-installed', '--prefix', str(prefix), REPO_ROOT],
         cwd=str(tmp_path), env=env)
    _assert_executables(str(prefix / 'bin'), KNOWN_SCRIPTS)
    assert not os.path.isdir(prefix / 'lib' / PACKAGE), \
        'pip put console scripts under lib/%s instead of bin/' % PACKAGE
    _assert_share_tree(str(prefix))


@pytest.mark.build
def test_current_venv_has_console_scripts():
    # scripts/env.sh installs the package non-editable into the venv that runs the tests.
    purelib = sysconfig.get_paths()['purelib']
    if not any(dist.metadata['Name'] == PACKAGE
               for dist in importlib.metadata.distributions(path=[purelib])):
        pytest.skip('%s is not installed in %s (run the tests with scripts/test.sh)'
                    % (PACKAGE, purelib))
    _assert_executables(BIN_DIR, KNOWN_SCRIPTS)
    _assert_share_tree(sys.prefix)
