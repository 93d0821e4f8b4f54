"""
The one table of every ROS parameter, with validation and params-file loading.

Each node's parameters are declared from these tables (descriptor, range, unit); a parameter
set is validated here, including cross-checks between parameters; the offline runner loads
the same ROS params YAML files through :func:`load_params`; and docs/parameters.md is
generated from it (:func:`markdown_table`). ``generate_parameter_library`` would do this
job on a full ROS install; it is not installable from PyPI, so this package plays its role.

The control side declares its own nodes only. A node it does not know (the simulator's
``plant_sim``) is added by an extension with :func:`register_node`
(:mod:`piezo_force_control.extensions`), and is then loaded, validated and documented alike.

Modules: :mod:`.spec` (one parameter, its check, node names), :mod:`.tables` and
:mod:`.device_tables` (the rows; each control law's own rows are in its module and come
through :mod:`piezo_force_control.laws.registry`), :mod:`.registry` (which node has which table),
:mod:`.checks` (cross-checks), :mod:`.loading` (validation, YAML files), :mod:`.groups`
(grouped lists set one at a time), :mod:`.markdown`.
"""

from piezo_force_control.params import groups
from piezo_force_control.params.checks import check_hysteresis, cross_check
from piezo_force_control.params.device_tables import BRIDGE, EXCITE
from piezo_force_control.params.loading import load_params, read_params_file, validate
from piezo_force_control.params.markdown import markdown_table
from piezo_force_control.params.registry import (defaults, NODES, nodes, register_node, specs,
                                                 unregister_node)
from piezo_force_control.params.spec import (NODE_BRIDGE, NODE_CONTROLLER, NODE_EXCITE,
                                             NODE_OBSERVER, NODE_PLANT, NODE_RECORDER,
                                             ParameterError, ParamSpec, ParamValue)
from piezo_force_control.params.tables import AMPLIFIER, hysteresis_specs, REALTIME, shared

__all__ = [
    'AMPLIFIER', 'BRIDGE', 'EXCITE', 'NODES', 'NODE_BRIDGE', 'NODE_CONTROLLER',
    'NODE_EXCITE', 'NODE_OBSERVER', 'NODE_PLANT', 'NODE_RECORDER', 'REALTIME', 'shared',
    'ParamSpec', 'ParamValue', 'ParameterError', 'check_hysteresis', 'cross_check',
    'defaults', 'groups', 'hysteresis_specs', 'load_params', 'markdown_table', 'nodes',
    'read_params_file', 'register_node', 'specs', 'unregister_node', 'validate',
]
