"""The parameter table of docs/parameters.md, generated from the registered tables and laws."""

from __future__ import annotations

from piezo_force_control.params.registry import nodes


def markdown_table() -> str:
    """Return the tables of docs/parameters.md (every node's parameters, the laws) as Markdown."""
    lines = ['| node | parameter | default | unit | range | description |',
             '| --- | --- | --- | --- | --- | --- |']
    for node, table in nodes().items():
        for spec in table:
            default = spec.default
            if isinstance(default, list):
                default = f'[{len(default)} values]'
            low = '' if spec.low is None else (('(' if spec.low_open else '[') + f'{spec.low:g}')
            high = '' if spec.high is None else f'{spec.high:g}]'
            bounds = f'{low or "(-inf"}, {high or "inf)"}' if (low or high) else ''
            if spec.choices:
                bounds = ' \\| '.join(spec.choices)
            lines.append(f'| {node} | `{spec.name}` | {default!r} | {spec.unit} | {bounds} '
                         f'| {spec.description}{spec.note} |')
    return '\n'.join(lines + ['', _laws_table()])


def _laws_table() -> str:
    """Return the registered control laws (``mode`` values) and the parameters each reads."""
    from piezo_force_control.laws import registry as laws  # the laws import this package
    lines = ['The control laws, the values of `mode` and `fallback.mode` '
             '(`piezo_force_control/laws/registry.py`, [adding one](laws.md)):', '',
             '| mode | law | its parameters |', '| --- | --- | --- |']
    for law in laws.entries():
        names = ', '.join(f'`{spec.name}`' for spec in law.params)
        lines.append(f'| `{law.name}` | {law.summary} | {names} |')
    return '\n'.join(lines)
