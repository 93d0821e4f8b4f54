"""
The layer rule of docs/architecture.md, read from the code's own imports (``ast``, no ROS).

Every ``import`` and ``from ... import`` of every module counts, also those inside functions
(a lazy import is still a dependency).
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ('piezo_force_control', 'piezo_sim')
CONTROL = 'piezo_force_control'

CORE = {
    'model': set(),
    'hysteresis': set(),
    'zoh': {'model'},
    'estimation': {'model', 'zoh', 'hysteresis'},
    'laws': {'model', 'zoh', 'hysteresis'},
    'supervision': {'model', 'zoh', 'hysteresis', 'estimation', 'laws'},
    'loop': {'model', 'zoh', 'hysteresis', 'estimation', 'laws', 'supervision'},
}
"""Each part of the ROS-free core (a subpackage or a module of the control side) and the
other parts it may import: only those below it in the picture of docs/architecture.md."""

DECLARATION = 'piezo_force_control.params.spec'
"""The one module of ``params/`` the core may import: the declaration of one parameter
(``ParamSpec``, ``ParameterError``, the checks' naming helpers), which imports nothing of the
package; a control law declares its own rows and check with it (docs/laws.md)."""

ROS_ADAPTERS = ('piezo_force_control/nodes/', 'piezo_force_control/recording/executor.py',
                'piezo_sim/plant/node.py', 'piezo_sim/bringup/monitor.py')
"""The only files (or folders) that may import rclpy or a ROS message package."""

NODE_USERS = ('piezo_force_control/nodes/', 'piezo_sim/plant/node.py',
              'piezo_sim/bringup/monitor.py')
"""The only files that may import ``piezo_force_control.nodes`` (its rclpy helpers)."""

MAX_MODULES = 12
"""Most modules (``.py`` files other than ``__init__.py``) one package folder may hold."""


def _name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix('').parts)
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def _imports(path: Path) -> set[str]:
    """Return the dotted names a module imports (``from a import b`` gives ``a.b``)."""
    name = _name(path)
    package = name if path.name == '__init__.py' else name.rpartition('.')[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parent = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join(parent + ([node.module] if node.module else []))
            found.update(f'{base}.{alias.name}' for alias in node.names)
    return found


MODULES = {path: _imports(path) for package in PACKAGES
           for path in sorted((ROOT / package).rglob('*.py'))}
"""Every module of both packages and what it imports."""


def _part(dotted: str) -> str | None:
    """Return the part of the control side a dotted name lies in (``laws``, ``model``...)."""
    parts = dotted.split('.')
    return parts[1] if parts[0] == CONTROL and len(parts) > 1 else None


def _module_of(dotted: str) -> str:
    """Return the module a dotted import name lies in (``a.b.C`` -> ``a.b`` for a class C)."""
    parts = dotted.split('.')
    while len(parts) > 1 and not any(
            (ROOT.joinpath(*parts).with_suffix('.py').is_file(),
             (ROOT.joinpath(*parts) / '__init__.py').is_file())):
        parts.pop()
    return '.'.join(parts)


def _is_ros(dotted: str) -> bool:
    top = dotted.split('.')[0]
    return (top in ('rclpy', 'rosidl_runtime_py', 'launch', 'launch_ros')
            or top.endswith(('_msgs', '_srvs', '_interfaces')))


def _within(path: Path, allowed) -> bool:
    relative = path.relative_to(ROOT).as_posix()
    return any(relative == entry or (entry.endswith('/') and relative.startswith(entry))
               for entry in allowed)


def _core_breaches() -> set[tuple[str, str]]:
    breaches = set()
    for path, imported in MODULES.items():
        part = _part(_name(path))
        if _name(path).startswith(CONTROL + '.') and part in CORE:
            for dotted in imported:
                target = _part(dotted)
                if dotted.split('.')[0] in PACKAGES and target != part and (
                        target not in CORE[part]) and _module_of(dotted) != DECLARATION:
                    breaches.add((_name(path), _module_of(dotted)))
    return breaches


def test_the_scan_sees_the_package():
    # A wrong root or an empty walk would pass every rule below.
    names = {_name(path) for path in MODULES}
    assert {'piezo_force_control.laws.chain', 'piezo_force_control.nodes.process.spin',
            'piezo_sim.plant.node'} <= names
    spin = ROOT / 'piezo_force_control' / 'nodes' / 'process' / 'spin.py'
    assert 'rclpy.node.Node' in MODULES[spin]


def test_the_declaration_the_core_may_import_imports_nothing_of_the_package():
    path = ROOT.joinpath(*DECLARATION.split('.')).with_suffix('.py')
    assert [dotted for dotted in MODULES[path] if dotted.split('.')[0] in PACKAGES] == []


def test_only_the_adapters_import_ros():
    offenders = sorted(f'{path.relative_to(ROOT)}: {dotted}'
                       for path, imported in MODULES.items() if not _within(path, ROS_ADAPTERS)
                       for dotted in imported if _is_ros(dotted))
    assert offenders == []


def test_the_core_imports_only_the_layers_below_it():
    assert sorted(_core_breaches()) == []


def test_the_control_side_never_imports_the_simulator():
    # piezo_sim plugs in through entry points (setup.py), never by import.
    offenders = sorted(f'{_name(path)}: {dotted}' for path, imported in MODULES.items()
                       if _name(path).startswith(CONTROL)
                       for dotted in imported if dotted.split('.')[0] == 'piezo_sim')
    assert offenders == []


def test_only_node_code_imports_the_nodes():
    offenders = sorted(f'{path.relative_to(ROOT)}: {dotted}'
                       for path, imported in MODULES.items() if not _within(path, NODE_USERS)
                       for dotted in imported if _part(dotted) == 'nodes')
    assert offenders == []


def _crowded() -> dict[str, int]:
    counts = {folder.relative_to(ROOT).as_posix(): sum(
        1 for path in folder.glob('*.py') if path.name != '__init__.py')
        for folder in {path.parent for path in MODULES}}
    return {folder: count for folder, count in counts.items() if count > MAX_MODULES}


def test_no_package_folder_holds_more_than_twelve_modules():
    assert _crowded() == {}
