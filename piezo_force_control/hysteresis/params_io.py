"""
The hysteresis parameters as flat ROS 2 parameters and as a ROS 2 params YAML file.

One writer (:func:`write_params_file`, used by :func:`save_yaml` and by the identification
tool) and one reader (:func:`load_yaml`); both go through :func:`to_params` /
:func:`from_params`, and the model's own validation checks every value.
"""

from __future__ import annotations

from collections.abc import Mapping
import os
from typing import Any

from piezo_force_control.hysteresis.envelope import TanhEnvelope
from piezo_force_control.hysteresis.forward import PrandtlIshlinskii

PARAM_PREFIX = 'hysteresis'
"""Prefix of the flat ROS 2 parameter names (``hysteresis.thresholds`` ...)."""


def to_params(model: PrandtlIshlinskii, prefix: str = PARAM_PREFIX) -> dict[str, Any]:
    """
    Convert a model to flat ROS 2 parameters.

    Parameters
    ----------
    model : PrandtlIshlinskii
        The model.
    prefix : str
        Parameter-name prefix (default ``'hysteresis'``).

    Returns
    -------
    dict
        ``{prefix + '.thresholds': [V], '.weights': [m/V], '.offset': m,
        '.envelope_rate': 1/V, '.envelope_center': V}`` with Python floats.

    """
    return {
        f'{prefix}.thresholds': [float(x) for x in model.thresholds],
        f'{prefix}.weights': [float(x) for x in model.weights],
        f'{prefix}.offset': float(model.offset),
        f'{prefix}.envelope_rate': float(model.envelope.rate),
        f'{prefix}.envelope_center': float(model.envelope.center),
    }


def from_params(params: Mapping[str, Any], prefix: str = PARAM_PREFIX) -> PrandtlIshlinskii:
    """
    Build a model from flat ROS 2 parameters (see :func:`to_params`).

    ``offset``, ``envelope_rate`` and ``envelope_center`` default to 0 when absent;
    ``thresholds`` and ``weights`` are required.

    Raises
    ------
    ValueError
        If a required key is missing or a value is invalid; the message names the
        parameter (``prefix.field``), as the model's validation names the field.

    """
    def get(key: str, default: Any = None) -> Any:
        name = f'{prefix}.{key}'
        if name in params:
            return params[name]
        if default is None:
            raise ValueError(f'missing parameter {name!r}')
        return default

    values = {key: get(key, default) for key, default in (
        ('thresholds', None), ('weights', None), ('offset', 0.0), ('envelope_rate', 0.0),
        ('envelope_center', 0.0))}
    try:
        return PrandtlIshlinskii(values['thresholds'], values['weights'], values['offset'],
                                 TanhEnvelope(values['envelope_rate'],
                                              values['envelope_center']))
    except ValueError as error:  # every message starts with the field's name
        raise ValueError(f'{prefix}.{error}') from None


def _block(model: PrandtlIshlinskii) -> dict[str, Any]:
    """Return the nested ``{thresholds: ..., ...}`` block of a model (a fresh dict)."""
    return {key.split('.', 1)[1]: value for key, value in to_params(model).items()}


def write_params_file(path: str | os.PathLike[str],
                      sections: Mapping[str, Mapping[str, Any]],
                      comment: str = '') -> None:
    """
    Write models into a ROS 2 parameter file, one block per node and prefix.

    Layout::

        # <comment, one '# ' line per line>
        <node>:
          ros__parameters:
            <prefix>:
              thresholds: [...]   # V
              weights: [...]      # m/V
              offset: ...         # m
              envelope_rate: ...  # 1/V
              envelope_center: ...  # V

    Every block is written out in full (no YAML anchors, which ROS cannot read).  Floats
    are written with ``repr`` precision, so :func:`load_yaml` returns equal models.

    Parameters
    ----------
    path : str or os.PathLike
        File to write.
    sections : mapping
        ``{node_name: {prefix: model}}``, e.g. ``{'/**': {'hysteresis': model}}``; an item
        that is not a model is a plain parameter under its dotted name
        (``{'model.mass': 0.02}`` -> ``model: {mass: 0.02}``).
    comment : str
        Text written as ``#`` comment lines before the parameters.

    """
    import yaml

    doc = {}
    for node, blocks in sections.items():
        tree: dict[str, Any] = {}
        for prefix, item in blocks.items():
            if isinstance(item, PrandtlIshlinskii):
                tree[prefix] = _block(item)
            else:  # a plain value under its dotted name, e.g. 'model.mass'
                *parents, leaf = prefix.split('.')
                branch = tree
                for part in parents:
                    branch = branch.setdefault(part, {})
                branch[leaf] = float(item) if isinstance(item, (int, float)) else item
        doc[node] = {'ros__parameters': tree}
    head = ''.join(f'# {line}\n' for line in comment.splitlines())
    body = yaml.safe_dump(doc, default_flow_style=None, sort_keys=False)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(head + body)


def save_yaml(model: PrandtlIshlinskii, path: str | os.PathLike[str],
              node_name: str = '/**') -> None:
    """Write one model as the ``hysteresis`` block of ``node_name`` (:func:`write_params_file`)."""
    write_params_file(path, {node_name: {PARAM_PREFIX: model}})


def _find_blocks(node: Any, found: list[Mapping[str, Any]]) -> None:
    if isinstance(node, Mapping):
        for key, value in node.items():
            if key == PARAM_PREFIX and isinstance(value, Mapping):
                found.append(value)
            else:
                _find_blocks(value, found)


def load_yaml(path: str | os.PathLike[str], node_name: str | None = None) -> PrandtlIshlinskii:
    """
    Read a model from a YAML file.

    Accepts a ROS 2 parameter file (``{node: {ros__parameters: {hysteresis:
    {...}}}}``), any nesting containing a ``hysteresis`` block, or flat
    ``hysteresis.*`` keys under ``ros__parameters`` / at top level.

    Parameters
    ----------
    path : str or os.PathLike
        File to read.
    node_name : str, optional
        Take the block of this node only; by default the single
        ``hysteresis`` block in the file (an error if there are several
        different ones).

    Raises
    ------
    ValueError
        If no (or an ambiguous) ``hysteresis`` block is found, or values are
        invalid.

    """
    import yaml

    with open(path, 'r', encoding='utf-8') as stream:
        doc = yaml.safe_load(stream)
    if node_name is not None:
        if not isinstance(doc, Mapping) or node_name not in doc:
            raise ValueError(f'node {node_name!r} not found in {os.fspath(path)!r}')
        doc = doc[node_name]
    found: list[Mapping[str, Any]] = []
    _find_blocks(doc, found)
    flat: list[Mapping[str, Any]] = []

    def find_flat(node: Any) -> None:
        if isinstance(node, Mapping):
            if f'{PARAM_PREFIX}.thresholds' in node:
                flat.append(node)
            for value in node.values():
                find_flat(value)

    find_flat(doc)
    models = [from_params({f'{PARAM_PREFIX}.{k}': v for k, v in b.items()}) for b in found]
    models += [from_params(b) for b in flat]
    if not models:
        raise ValueError(f'no {PARAM_PREFIX!r} parameter block found in {os.fspath(path)!r}')
    if any(m != models[0] for m in models[1:]):
        raise ValueError(
            f'several different {PARAM_PREFIX!r} blocks in {os.fspath(path)!r}; '
            'pass node_name')
    return models[0]
