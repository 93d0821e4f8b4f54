"""Where the package's shared files (config/, launch/) are, installed or in a checkout."""

from __future__ import annotations

import os
from pathlib import Path
import sys

PACKAGE = 'piezo_force_control'


def share_dir() -> Path:
    """
    Return the package's share directory.

    A source checkout (``config/`` beside the Python package) wins, so that tests and
    development use the files being edited; then the ament index (``colcon build`` or
    ``AMENT_PREFIX_PATH``); then ``<sys.prefix>/share/piezo_force_control`` (``pip install .``).
    """
    checkout = Path(__file__).resolve().parent.parent
    if (checkout / 'config').is_dir() and (checkout / 'package.xml').is_file():
        return checkout
    if os.environ.get('AMENT_PREFIX_PATH'):
        try:
            from ament_index_python.packages import get_package_share_directory
            return Path(get_package_share_directory(PACKAGE))
        except (ImportError, LookupError, ValueError):
            pass
    installed = Path(sys.prefix) / 'share' / PACKAGE
    if installed.is_dir():
        return installed
    raise FileNotFoundError(f'cannot find the share directory of {PACKAGE}: no source checkout, '
                            'no ament index entry and nothing under sys.prefix/share')


def config_path(*parts: str) -> Path:
    """Return the path of a file under the package's ``config/``."""
    return share_dir().joinpath('config', *parts)
