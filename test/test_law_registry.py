"""
The law registry: a law registered once is everywhere the laws are listed, and gone after.

The toy law (``toy_law.py``, proportional force control) is registered for a test and
unregistered after it; it must then show in MODES and the ``mode`` / ``fallback.mode``
choices, in the ``force_controller`` table with its own row, be validated by its own check,
be built and stepped by ``ForceController`` (against a twin: PI with no integral action is the
same law), reach the launch plan, ``bringup --mode`` and the launch file, and the generated
parameter page.
"""

import importlib.util
from pathlib import Path

from piezo_force_control import params, readme
from piezo_force_control.laws import chain, registry
from piezo_force_control.laws.chain import ForceController
from piezo_force_control.model import Measurement
from piezo_force_control.supervision.fallback import OFF
from piezo_sim.bringup import cli as bringup, launch_plan
import pytest
import toy_law

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / 'docs' / 'parameters.md'
NODE = params.NODE_CONTROLLER
NAME = toy_law.NAME


@pytest.fixture
def toy():
    registry.register(toy_law.ENTRY)
    try:
        yield toy_law.ENTRY
    finally:
        registry.unregister(NAME)


def _values(**overrides):
    return params.load_params(NODE, overrides={'mode': NAME, **overrides})


def test_a_registered_law_is_a_mode_and_a_fallback_with_its_own_rows(toy):
    assert registry.MODES[-1] == NAME and NAME in chain.MODES  # the view imported before
    table = params.specs(NODE)
    assert NAME in table['mode'].choices and NAME in table['fallback.mode'].choices
    assert table['toy.gain'] is toy_law.PARAMS[0]
    values = _values(**{'fallback.mode': NAME})
    assert values['toy.gain'] == 1.5 and values['fallback.mode'] == NAME


def test_its_own_check_validates_every_set_and_names_the_value_just_set(toy):
    values = _values()
    too_much = 10.0
    assert too_much * values['force_setpoint'] == values['force_limit']  # 10 * 0.05 N = 0.5 N
    with pytest.raises(params.ParameterError, match=r'toy.gain = 10.0 rejected: toy.gain \* '
                       r'force_setpoint = 0.5 N must stay below force_limit = 0.5 N'):
        params.validate(NODE, dict(values, **{'toy.gain': too_much}), ['toy.gain'])
    with pytest.raises(params.ParameterError, match='^force_limit = 0.5 rejected'):
        params.validate(NODE, dict(values, **{'toy.gain': too_much}), ['force_limit'])
    # All laws are built whichever runs, so the check holds for another mode too.
    with pytest.raises(params.ParameterError, match='toy.gain'):
        params.validate(NODE, dict(values, mode='pi', **{'toy.gain': too_much}))
    with pytest.raises(params.ParameterError, match='must be >= 0.0'):
        params.validate(NODE, dict(values, **{'toy.gain': -1.0}))
    params.validate(NODE, dict(values, **{'toy.gain': 0.99 * too_much}))


def test_the_force_controller_builds_and_steps_it_like_its_twin(toy):
    values = _values(**{'toy.gain': 2.0})
    controller = ForceController.from_params(values)
    assert isinstance(controller.law, toy_law.ProportionalLaw) and controller.law.gain == 2.0
    # Twin: PI with Ki = Kb = 0 and Kp = toy.gain commands T = Kp (F_d - F_e) too.
    twin = ForceController.from_params(dict(values, mode='pi', **{
        'pi.proportional_gain': 2.0, 'pi.integral_gain': 0.0, 'pi.antiwindup_gain': 0.0}))
    for k, force in enumerate((0.0, 0.01, 0.03, 0.06, 0.05)):
        sample = Measurement(1e-6 * k, 1e-4, force)
        assert controller.step(sample, 0.05, 0.0, 1e-4) == twin.step(sample, 0.05, 0.0, 1e-4)
    controller.apply_params(params.validate(NODE, dict(values, **{'toy.gain': 3.0})))
    assert controller.law.gain == 3.0  # a run-time set reaches it through its retune


def test_the_launch_plan_and_bringup_take_it_as_a_mode(toy, capsys):
    processes = {p.name: p for p in launch_plan.plan('nominal', NAME, 0.3, bag='/tmp/bag')}
    assert processes[NODE].parameters['mode'] == NAME
    assert processes[params.NODE_RECORDER].parameters['controller'] == NAME  # resolved
    with pytest.raises(SystemExit) as leaving:
        bringup.main(['--mode', NAME, '--help'])  # --mode is parsed (and checked) first
    assert leaving.value.code == 0
    assert f',{NAME}}}' in capsys.readouterr().out.replace('\n', '').replace(' ', '')


def test_the_launch_file_lists_it(toy):
    pytest.importorskip('launch')
    pytest.importorskip('launch_ros')
    path = ROOT / 'launch' / 'force_control.launch.py'
    spec = importlib.util.spec_from_file_location('force_control_launch', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = {name: text for name, _, text in module.ARGUMENTS}['mode']
    assert ', '.join(registry.MODES) in description and NAME in description


def test_the_generated_parameter_page_documents_it(toy):
    text = readme.render(PAGE.read_text(encoding='utf-8'), ('parameters',))
    assert '| force_controller | `toy.gain` | 1.5 |  | [0, inf) | Toy law: effort per force ' \
        'error Kp |' in text
    assert f'| `{NAME}` | {toy_law.ENTRY.summary} | `toy.gain` |' in text
    assert f'proposed_2dof \\| {NAME} | Control law |' in text


def test_unregistered_it_is_gone_everywhere(capsys):
    registry.register(toy_law.ENTRY)
    registry.unregister(NAME)
    assert NAME not in registry.MODES and NAME not in chain.MODES
    table = params.specs(NODE)
    assert 'toy.gain' not in table and NAME not in table['fallback.mode'].choices
    with pytest.raises(params.ParameterError, match='mode'):
        params.load_params(NODE, overrides={'mode': NAME})
    with pytest.raises(params.ParameterError, match='mode'):
        launch_plan.plan('nominal', NAME, 0.3, bag='/tmp/bag')
    with pytest.raises(SystemExit) as leaving:
        bringup.main(['--mode', NAME, '--help'])
    assert leaving.value.code == 2 and 'invalid choice' in capsys.readouterr().err
    text = PAGE.read_text(encoding='utf-8')
    assert readme.render(text, ('parameters',)) == text


@pytest.mark.parametrize('entry, reason', [
    (registry.LawEntry('pi', 'again', toy_law.ProportionalLaw.from_params), 'registered'),
    (registry.LawEntry(OFF, 'fallback off', toy_law.ProportionalLaw.from_params), OFF),
    (registry.LawEntry('Toy-Law', 'bad name', toy_law.ProportionalLaw.from_params), 'lower'),
    (registry.LawEntry(NAME, 'another law\'s row, changed', toy_law.ProportionalLaw.from_params,
                       (params.ParamSpec('sliding_gain', 1.0, '1/s', 'eta1', low=0.0),)),
     'sliding_gain'),
])
def test_a_law_that_does_not_fit_is_refused_and_changes_nothing(entry, reason):
    before = tuple(registry.MODES), params.specs(NODE)
    with pytest.raises(ValueError, match=reason):
        registry.register(entry)
    assert (tuple(registry.MODES), params.specs(NODE)) == before


def test_a_row_named_like_a_shared_row_stops_the_tables_until_the_law_is_removed():
    shared = params.specs(NODE)['force_setpoint']
    clash = registry.LawEntry(NAME, 'a shared row', toy_law.ProportionalLaw.from_params,
                              (params.ParamSpec('force_setpoint', 0.1, 'N', 'F_d'),))
    registry.register(clash)
    try:
        with pytest.raises(ValueError, match='force_controller declares force_setpoint more '
                           'than once'):
            params.specs(NODE)
    finally:
        registry.unregister(NAME)
    assert params.specs(NODE)['force_setpoint'] == shared
