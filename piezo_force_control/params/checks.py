"""
Cross-checks between the parameters of one node's complete value set.

The stability limits come from :mod:`piezo_force_control.stability` (the one place of each);
a node registered by an extension adds its own check (:func:`.registry.register_node`).
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

from piezo_force_control.params import registry
from piezo_force_control.params.spec import (NODE_BRIDGE, NODE_CONTROLLER, NODE_EXCITE,
                                             NODE_OBSERVER, ParameterError)
from piezo_force_control.stability import (adrc_controller_limit, discrete_sliding_limit,
                                           observer_stability_limit, sliding_stability_limit)


def cross_check(node: str, values: Mapping[str, Any]) -> None:
    """Raise :class:`ParameterError` if a complete value set is inconsistent."""
    rate = values.get('control_rate')
    if 'voltage_min' in values and not values['voltage_min'] < values['voltage_max']:
        raise ParameterError('voltage_min', values['voltage_min'],
                             f'must be below voltage_max = {values["voltage_max"]} V')
    if node == NODE_OBSERVER and values.get('observer_form', 'continuous') == 'continuous':
        limit = observer_stability_limit(1.0 / rate)
        if not values['observer_gain'] < limit:
            raise ParameterError('observer_gain', values['observer_gain'],
                                 f'the discrete observer diverges for L dt >= 2, L >= 2 * '
                                 f'control_rate = {limit:g} 1/s at {rate:g} Hz')
    if node == NODE_EXCITE:
        from piezo_force_control.excitation import Excitation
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
        if not values['force_limit'] > values['force_setpoint']:
            raise ParameterError('force_limit', values['force_limit'],
                                 f'must exceed force_setpoint = {values["force_setpoint"]:g} N')
        low, high = values['voltage_min'], values['voltage_max']
        if not low <= values['safe_voltage'] <= high:
            raise ParameterError('safe_voltage', values['safe_voltage'],
                                 f'must lie inside the amplifier range [voltage_min, '
                                 f'voltage_max] = [{low:g}, {high:g}] V')
        from piezo_force_control.profiles import check as check_profile
        reason = check_profile(values)
        if reason is not None:
            raise ParameterError('profile.forces', values['profile.forces'], reason)
        from piezo_force_control.contact import check as check_contact
        reason = check_contact(values)
        if reason is not None:
            raise ParameterError('contact.detect_force', values['contact.detect_force'], reason)
        linear_rate = values['sliding_gain'] + values['switching_gain'] / values['boundary_layer']
        if values['mode'] == 'proposed_discrete':  # its bound lies below the paper form's
            delay = values.get('transport_delay', 0)
            limit = discrete_sliding_limit(1.0 / rate, delay)
            bound = f'{limit:g} 1/s (discrete form, transport_delay {delay})'
        else:
            limit = sliding_stability_limit(1.0 / rate)
            bound = f'2 * control_rate = {limit:g} 1/s (rate dt < 2)'
        if not linear_rate < limit:
            raise ParameterError('sliding_gain', values['sliding_gain'],
                                 f'sliding_gain + switching_gain / boundary_layer = '
                                 f'{linear_rate:g} 1/s must stay below {bound} or the sliding '
                                 'loop diverges')
        _check_adrc(values, rate)
    if node == NODE_BRIDGE:
        low, high = values['voltage_min'], values['voltage_max']
        if not low <= values['safe_voltage'] <= high:
            raise ParameterError('safe_voltage', values['safe_voltage'],
                                 f'must lie inside [voltage_min, voltage_max] = '
                                 f'[{low:g}, {high:g}] V')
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


def _check_adrc(values: Mapping[str, Any], rate: float) -> None:
    """Bandwidth separation and the discrete loop's bound ``omega_c / control_rate < 1``."""
    wc = values['adrc.controller_bandwidth']
    wo = values['adrc.observer_bandwidth']
    limit = adrc_controller_limit(1.0 / rate)
    if not wc < wo:
        raise ParameterError('adrc.controller_bandwidth', wc,
                             f'must stay below adrc.observer_bandwidth = {wo:g} rad/s')
    if not wc < limit:
        raise ParameterError('adrc.controller_bandwidth', wc,
                             f'the discrete ADRC loop diverges for omega_c * period >= 1, '
                             f'omega_c >= {limit:g} rad/s at control_rate = {rate:g} Hz')
