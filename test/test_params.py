"""The parameter table: validation, cross-checks and params-file loading."""

import math

from piezo_force_control import params
from piezo_force_control.params import ParameterError
import pytest


@pytest.mark.parametrize('node', [params.NODE_PLANT, params.NODE_OBSERVER,
                                  params.NODE_CONTROLLER])
def test_defaults_are_valid_and_every_parameter_says_its_meaning(node):
    params.validate(node, params.defaults(node))
    for spec in params.specs(node).values():
        assert spec.description, spec.name


@pytest.mark.parametrize('name, value, words', [
    ('observer_gain', -5.0, 'must be > 0'),
    ('observer_gain', math.nan, 'finite'),
    ('observer_gain', math.inf, 'finite'),
    ('observer_gain', 'fast', 'double'),
])
def test_bad_values_are_rejected_with_name_value_and_limit(name, value, words):
    values = dict(params.defaults(params.NODE_OBSERVER), **{name: value})
    with pytest.raises(ParameterError, match=words) as info:
        params.validate(params.NODE_OBSERVER, values)
    assert info.value.name == name
    assert name in str(info.value) and repr(value) in str(info.value)


def test_integer_for_a_double_is_taken_as_that_double():
    values = dict(params.defaults(params.NODE_OBSERVER), observer_gain=3)
    checked = params.validate(params.NODE_OBSERVER, values)
    assert checked['observer_gain'] == 3.0 and isinstance(checked['observer_gain'], float)
    with pytest.raises(ParameterError, match='expects a double'):
        params.validate(params.NODE_OBSERVER, dict(values, observer_gain=True))


def test_observer_gain_beyond_the_discrete_stability_limit_is_rejected():
    values = dict(params.defaults(params.NODE_OBSERVER), observer_gain=25000.0)
    with pytest.raises(ParameterError, match='L >= 20000 1/s at control_rate = 10000 Hz'):
        params.validate(params.NODE_OBSERVER, values)
    values['control_rate'] = 20000.0
    params.validate(params.NODE_OBSERVER, values)


def test_sliding_rate_cross_check_names_the_combination():
    values = dict(params.defaults(params.NODE_CONTROLLER), boundary_layer=1e-7)
    with pytest.raises(ParameterError, match='switching_gain / boundary_layer'):
        params.validate(params.NODE_CONTROLLER, values)


def test_mode_and_voltage_range_are_checked():
    values = dict(params.defaults(params.NODE_CONTROLLER), mode='bang')
    with pytest.raises(ParameterError, match='proposed, impedance, pi'):
        params.validate(params.NODE_CONTROLLER, values)
    values = dict(params.defaults(params.NODE_CONTROLLER), voltage_min=200.0)
    with pytest.raises(ParameterError, match='voltage_max'):
        params.validate(params.NODE_CONTROLLER, values)


def test_hysteresis_arrays_are_validated_as_a_model():
    values = dict(params.defaults(params.NODE_CONTROLLER))
    values['hysteresis.weights'] = values['hysteresis.weights'][:-1]
    with pytest.raises(ParameterError, match='hysteresis'):
        params.validate(params.NODE_CONTROLLER, values)


def test_params_file_sections_apply_in_ros_order(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text(
        '/**:\n  ros__parameters:\n    model:\n      mass: 0.03\n    observer_gain: 100.0\n'
        '/ns/disturbance_observer:\n  ros__parameters:\n    observer_gain: 200.0\n'
        'force_controller:\n  ros__parameters:\n    observer_gain_typo: 1.0\n')
    values = params.load_params(params.NODE_OBSERVER, [path])
    assert values['model.mass'] == 0.03 and values['observer_gain'] == 200.0
    with pytest.raises(ParameterError, match='observer_gain_typo'):
        params.load_params(params.NODE_CONTROLLER, [path])


def test_unknown_parameter_and_bad_file_layout_are_errors(tmp_path):
    with pytest.raises(ParameterError, match='not a parameter'):
        params.validate(params.NODE_OBSERVER, {'gain': 1.0})
    path = tmp_path / 'bad.yaml'
    path.write_text('force_controller:\n  mode: pi\n')
    with pytest.raises(ValueError, match='ros__parameters'):
        params.load_params(params.NODE_CONTROLLER, [path])


def test_markdown_table_lists_every_parameter():
    text = params.markdown_table()
    for node in params.NODES:
        for spec in params.specs(node).values():
            assert f'| {node} | `{spec.name}` |' in text
