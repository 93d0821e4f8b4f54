"""
The package's Fast DDS profile (``config/fastdds.xml``) for the processes it starts.

``rmw_fastrtps_cpp`` (Jazzy's default middleware, Fast DDS 2.14) loads the XML file named by
:data:`ENV` once per process, when the process creates its first DDS participant. Two Fast DDS
defaults cost each ``bringup`` run seconds of wall time, and the profile changes only them:

* After its first five announcements (0.5 s) a participant announces itself every 3 s. A
  participant that started before another process did (``bringup``'s monitor, created once
  the nodes are started) is found by that process only at its next announcement, up to 3 s
  later; the plant waited that long for the monitor before lockstep began. The profile's
  participants announce every 0.25 s.
* A reliable, volatile writer asks its readers to acknowledge with a heartbeat every 3 s, and
  ``Publisher.wait_for_all_acked`` waits for that heartbeat (Fast DDS 2.14.5 sends none when
  the wait begins). The plant, which waits at its exit until its last ``/diagnostics`` report
  reached ``bringup``, waited out its 1 s timeout. The profile gives the ``/diagnostics``
  writers a heartbeat every 50 ms (by the topic's full name: not under a namespace).
  ``end_of_run`` is transient local, and its wait ends at once without it.

``bringup``, ``demo`` and ``force_control.launch.py`` give it to the processes they start and
use it themselves unless :data:`ENV` is set already: a profile file of your own wins (copy
these settings into it for the same start and end). Another middleware ignores the variable.
"""

from __future__ import annotations

from collections.abc import Mapping
import os
from pathlib import Path

from piezo_force_control.resources import config_path

ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
"""The environment variable through which Fast DDS 2.14 finds a process's XML profiles."""


def path() -> Path:
    """Return the path of the package's profile, ``config/fastdds.xml``."""
    return config_path('fastdds.xml')


def environment(env: Mapping[str, str] | None = None) -> dict[str, str]:
    """Return ``env`` (default ``os.environ``) with :data:`ENV` set to :func:`path` if unset."""
    env = dict(os.environ if env is None else env)
    if not env.get(ENV):
        env[ENV] = str(path())
    return env


def use_here() -> None:
    """
    Set :data:`ENV` in this process's environment to :func:`path` unless it is set.

    It acts only before the process's first ROS context (its first participant): call it
    before ``rclpy.init``, and before starting threads that may create one.
    """
    if not os.environ.get(ENV):
        os.environ[ENV] = str(path())
