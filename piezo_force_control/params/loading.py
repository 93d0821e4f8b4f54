"""Validation of a complete value set and loading of ROS 2 params YAML files."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
import copy
import functools
import os
from typing import Any

from piezo_force_control.params.checks import cross_check
from piezo_force_control.params.registry import defaults, specs
from piezo_force_control.params.spec import ParameterError, ParamValue
import yaml


def validate(node: str, values: Mapping[str, Any],
             changed: Iterable[str] = ()) -> dict[str, ParamValue]:
    """
    Check every value of a complete set and the cross-checks; return the checked set.

    A cross-check between two parameters names the one in ``changed`` (the one just set).
    """
    table = specs(node)
    unknown = set(values) - set(table)
    if unknown:
        name = sorted(unknown)[0]
        raise ParameterError(name, values[name], f'is not a parameter of {node}')
    checked = {name: table[name].check(value) for name, value in values.items()}
    cross_check(node, checked, frozenset(changed))
    return checked


def _flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def _is_wildcard(section: str) -> bool:
    return section in ('/**', '**')


def _identity(path: str | os.PathLike) -> tuple[str, int, int, int, int]:
    """Return a file's real path, inode, size, mtime and ctime (ns): a change reads it again."""
    real = os.path.realpath(path)
    status = os.stat(real)
    return real, status.st_ino, status.st_size, status.st_mtime_ns, status.st_ctime_ns


@functools.lru_cache(maxsize=256)
def _parsed(real: str, *stat: int) -> Any:
    """Return the YAML tree of a file (cached: a study loads the same files for every run)."""
    del stat  # the cache key only
    with open(real, encoding='utf-8') as stream:
        return yaml.safe_load(stream) or {}


def read_params_file(path: str | os.PathLike, node: str) -> list[tuple[str, dict[str, Any]]]:
    """
    Return ``[(section, flat parameters)]`` of the sections of a params file for ``node``.

    Sections ``/**``, ``node``, ``/node`` and ``/<namespace>/node`` apply, in file order,
    later ones winning, as the ROS 2 params-file rules do for a node in any namespace.
    """
    tree = copy.deepcopy(_parsed(*_identity(path)))
    if not isinstance(tree, Mapping):
        raise ValueError(f'{path}: a params file maps node names to ros__parameters')
    sections = []
    for section, body in tree.items():
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise ValueError(f'{path}: section {section!r} has no ros__parameters')
        name = str(section)
        if _is_wildcard(name) or name in (node, '/' + node) or name.endswith('/' + node):
            sections.append((name, _flatten(body['ros__parameters'] or {})))
    return sections


def load_params(node: str, files: Iterable[str | os.PathLike] = (),
                overrides: Mapping[str, Any] | None = None) -> dict[str, ParamValue]:
    """
    Return the validated parameter set of ``node``: defaults, then files, then overrides.

    An integer for a double parameter is taken as that double, as the nodes do it. A name in
    a ``/**`` section that ``node`` does not have is meant for another node and skipped; in a
    section for ``node`` itself it is an error (a typo that ROS would silently ignore).
    """
    values = defaults(node)
    table = specs(node)
    for path in files:
        for section, flat in read_params_file(path, node):
            for name, value in flat.items():
                if name in table:
                    values[name] = value
                elif not _is_wildcard(section):
                    raise ParameterError(name, value, f'in {path} section {section} is not a '
                                         f'parameter of {node}')
    values.update(overrides or {})
    return validate(node, values)
