"""The parameter table: validation, cross-checks and params-file loading."""

import math
from pathlib import Path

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
    with pytest.raises(ParameterError, match='L >= 2 \\* control_rate = 20000 1/s at 10000 Hz'):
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


def test_the_control_side_never_names_the_simulator():
    """Deliverable 3: ``piezo_force_control`` is hardware-agnostic (the simulator extends it)."""
    root = Path(params.__file__).resolve().parent.parent
    offenders = [str(path.relative_to(root)) for path in sorted(root.rglob('*.py'))
                 if 'piezo_sim' in path.read_text(encoding='utf-8')]
    assert offenders == []


def test_an_extension_node_is_loaded_validated_and_documented():
    spec = params.ParamSpec('extra.gain', 2.0, '1/s', 'A gain of an extension', low=0.0)

    def check(values):
        if values['extra.gain'] == 3.0:
            raise params.ParameterError('extra.gain', 3.0, 'three is refused by the extension')

    params.register_node('extra_node', lambda: (spec,), check)
    try:
        assert params.load_params('extra_node') == {'extra.gain': 2.0}
        with pytest.raises(params.ParameterError, match='must be >= 0.0 1/s'):
            params.validate('extra_node', {'extra.gain': -1.0})
        with pytest.raises(params.ParameterError, match='refused by the extension'):
            params.validate('extra_node', {'extra.gain': 3.0})
        assert '| extra_node | `extra.gain` | 2.0 | 1/s |' in params.markdown_table()
    finally:
        params.unregister_node('extra_node')
    with pytest.raises(KeyError, match='extra_node'):
        params.specs('extra_node')


def test_the_simulator_registers_its_table_and_ground_truth_topics():
    from piezo_force_control.messages import topics
    from piezo_sim.plant import params as plant_params, topics as sim_topics
    assert set(params.specs(params.NODE_PLANT)) >= {spec.name for spec in plant_params.PLANT}
    assert all(topic in topics.recorded() for topic in sim_topics.ALL)
    recorded = params.defaults(params.NODE_RECORDER)['topics']
    assert all(topic.name in recorded for topic in sim_topics.ALL)
    assert all(topic.name == topics.ground_truth_name(topic.name.split('/', 1)[1])
               for topic in sim_topics.ALL)
    # The plant's own cross-check: a ground-truth hysteresis that is given must be valid.
    values = dict(params.defaults(params.NODE_PLANT), **{
        'reference_hysteresis.weights': [0.0, 1.0],  # p_0 = 0: no model
        'reference_hysteresis.thresholds': [0.0, 1.0]})
    with pytest.raises(params.ParameterError, match='reference_hysteresis.weights'):
        params.validate(params.NODE_PLANT, values)


def test_the_paper_forms_sliding_rate_is_bounded_by_forward_euler():
    """Inside the boundary layer S' = -g S; forward Euler at 10 kHz is stable for g < 2e4 1/s."""
    values = dict(params.defaults(params.NODE_CONTROLLER), switching_gain=0.0)
    params.validate(params.NODE_CONTROLLER, dict(values, sliding_gain=19999.0))
    with pytest.raises(ParameterError, match=r'sliding_gain = 20000.0 .* 2 \* control_rate '
                                             r'= 20000 1/s'):
        params.validate(params.NODE_CONTROLLER, dict(values, sliding_gain=20000.0))
    # eta2 / eps counts as well: 0.02 N / 1e-5 N s = 2000 1/s on top of eta1.
    with pytest.raises(ParameterError, match='sliding_gain'):
        params.validate(params.NODE_CONTROLLER, dict(values, sliding_gain=18500.0,
                                                     switching_gain=0.02, boundary_layer=1e-5))


# -- grouped lists, set one member at a time (params.groups) ------------------------------

def _set_one_at_a_time(node, changes):
    """Apply ``changes`` in order as single sets; return (applied, requested, pending)."""
    applied = params.validate(node, params.defaults(node))
    requested = dict(applied)
    pending = {}
    for name, value in changes:
        candidate = dict(requested, **{name: value})
        applied, pending = params.groups.resolve(node, applied, candidate, [name])
        requested = candidate
    return applied, requested, pending


def test_the_plant_harmonics_apply_once_their_lists_agree():
    import piezo_sim  # noqa: F401  (registers plant_sim)
    node = params.NODE_PLANT
    applied, requested, pending = _set_one_at_a_time(
        node, [('disturbance.harmonic_amplitudes', [0.01])])
    assert applied['disturbance.harmonic_amplitudes'] == []  # the old (none) holds
    assert requested['disturbance.harmonic_amplitudes'] == [0.01]
    assert 'equal length' in pending['disturbance.harmonics']
    applied, _, pending = _set_one_at_a_time(node, [
        ('disturbance.harmonic_amplitudes', [0.01]), ('environment.damping', 2.0),
        ('disturbance.harmonic_frequencies', [20.0])])
    assert pending == {}
    assert applied['disturbance.harmonic_amplitudes'] == [0.01]
    assert applied['disturbance.harmonic_frequencies'] == [20.0]
    assert applied['environment.damping'] == 2.0


def test_a_group_member_invalid_on_its_own_and_a_bad_scalar_are_rejected():
    node = params.NODE_CONTROLLER
    applied = params.validate(node, params.defaults(node))
    with pytest.raises(params.ParameterError) as info:
        params.groups.resolve(node, applied, dict(applied, **{'profile.forces': [-0.1]}),
                              ['profile.forces'])
    assert info.value.name == 'profile.forces' and 'must be >= 0' in str(info.value)
    # A profile in use that a new force_limit would cut: rejected, not made pending.
    applied = params.validate(node, dict(applied, **{'profile.times': [0.0, 0.1],
                                                     'profile.forces': [0.05, 0.3]}))
    with pytest.raises(params.ParameterError,
                       match='force_limit = 0.2 rejected: the profile reaches 0.3 N'):
        params.groups.resolve(node, applied, dict(applied, force_limit=0.2), ['force_limit'])


def test_a_sensor_fault_can_be_set_kind_first():
    import piezo_sim  # noqa: F401  (registers plant_sim)
    node = params.NODE_PLANT
    applied, _, pending = _set_one_at_a_time(node, [('sensor.fault', 'stuck')])
    assert applied['sensor.fault'] == 'none' and 'fault_window' in pending['sensor.fault']
    applied, _, pending = _set_one_at_a_time(node, [('sensor.fault', 'stuck'),
                                                    ('sensor.fault_window', [0.1, 0.2])])
    assert pending == {} and (applied['sensor.fault'], applied['sensor.fault_window']) == (
        'stuck', [0.1, 0.2])


def test_a_params_file_changed_on_disk_is_read_again(tmp_path):
    path = tmp_path / 'gains.yaml'
    path.write_text('disturbance_observer:\n  ros__parameters:\n    observer_gain: 2000.0\n')
    assert params.load_params(params.NODE_OBSERVER, [path])['observer_gain'] == 2000.0
    path.write_text('disturbance_observer:\n  ros__parameters:\n    observer_gain: 3000.25\n')
    assert params.load_params(params.NODE_OBSERVER, [path])['observer_gain'] == 3000.25
