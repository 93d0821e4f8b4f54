"""
Cross-checks between the parameters of one node's complete value set.

The stability limits come from :mod:`piezo_force_control.laws.stability` (the one place of each);
a node registered by an extension adds its own check (:func:`.registry.register_node`), and
each control law brings its own (:mod:`piezo_force_control.laws.registry`), which
:func:`cross_check` runs for ``force_controller``. The helpers every check uses to name the
parameter just set are :func:`.spec.blame` and :func:`.spec.below`.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

from piezo_force_control.laws.stability import observer_stability_limit
from piezo_force_control.params import registry
from piezo_force_control.params.spec import (below, blame, NODE_BRIDGE, NODE_CONTROLLER,
                                             NODE_EXCITE, NODE_OBSERVER, ParameterError)


def cross_check(node: str, values: Mapping[str, Any],
                changed: frozenset[str] = frozenset()) -> None:
    """
    Raise :class:`ParameterError` if a complete value set is inconsistent.

    Where two parameters disagree, the error names the one in ``changed`` (the one just set).
    """
    rate: float = values.get('control_rate', math.nan)  # Hz; only nodes that have it use it
    if 'voltage_min' in values:
        below(values, changed, 'voltage_min', 'voltage_max', 'V')
    if node == NODE_OBSERVER and values.get('observer_form', 'continuous') == 'continuous':
        limit = observer_stability_limit(1.0 / rate)
        if not values['observer_gain'] < limit:
            name = blame(changed, 'observer_gain', 'observer_form')
            raise ParameterError(name, values[name],
                                 f'the discrete observer diverges for L dt >= 2, L >= 2 * '
                                 f'control_rate = {limit:g} 1/s at {rate:g} Hz')
    if node == NODE_EXCITE:
        from piezo_force_control.stage_id.excitation import Excitation
        nyquist = 0.5 * rate
        if not values['excite.chirp_stop'] < nyquist:
            raise ParameterError('excite.chirp_stop', values['excite.chirp_stop'],
                                 f'must stay below control_rate / 2 = {nyquist:g} Hz')
        try:
            Excitation.from_params(values)
        except ValueError as error:
            raise ParameterError('excite.dynamic_offset', values['excite.dynamic_offset'],
                                 str(error))
    if node == NODE_CONTROLLER:
        below(values, changed, 'force_setpoint', 'force_limit', 'N')
        low, high = values['voltage_min'], values['voltage_max']
        if not low <= values['safe_voltage'] <= high:
            name = blame(changed, 'safe_voltage', 'voltage_min', 'voltage_max')
            raise ParameterError(name, values[name],
                                 f'safe_voltage must lie inside the amplifier range '
                                 f'[voltage_min, voltage_max] = [{low:g}, {high:g}] V', 'V')
        from piezo_force_control.loop.profiles import check as check_profile
        reason = check_profile(values)
        if reason is not None:
            name = blame(changed, 'profile.forces', 'profile.times', 'profile.sine_amplitude',
                         'profile.sine_frequency', 'profile.max_rate', 'force_limit')
            raise ParameterError(name, values[name], reason)
        from piezo_force_control.supervision.contact import check as check_contact
        reason = check_contact(values)
        if reason is not None:
            name = blame(changed, 'contact.detect_force', 'contact.release_force',
                         'force_setpoint', 'contact.enabled')
            raise ParameterError(name, values[name], reason)
        from piezo_force_control.laws import registry as laws
        laws.check(values, changed)  # each law's own (stability bounds of its gains)
    if node == NODE_BRIDGE:
        low, high = values['voltage_min'], values['voltage_max']
        if not low <= values['safe_voltage'] <= high:
            raise ParameterError('safe_voltage', values['safe_voltage'],
                                 f'must lie inside [voltage_min, voltage_max] = '
                                 f'[{low:g}, {high:g}] V', 'V')
        held = values['transport_delay'] / rate
        if not values['command_timeout'] > held:
            raise ParameterError('command_timeout', values['command_timeout'],
                                 f'must exceed transport_delay / control_rate = {held:g} s, '
                                 'or every delayed command is stale when applied')
        if values['force_gain'] == 0.0 or not math.isfinite(values['force_gain']):
            raise ParameterError('force_gain', values['force_gain'], 'must be finite, not 0')
    if 'hysteresis.weights' in values:
        check_hysteresis(values)
    own = registry.node_check(node)
    if own is not None:
        own(values)


def check_hysteresis(values: Mapping[str, Any], prefix: str = 'hysteresis') -> None:
    """Raise :class:`ParameterError` if the ``<prefix>.*`` operator parameters are invalid."""
    from piezo_force_control.hysteresis import from_params
    try:
        from_params(values, prefix)
    except ValueError as error:
        raise ParameterError(prefix + '.weights', values[prefix + '.weights'], str(error))
