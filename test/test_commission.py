"""``commission``: the tuners on another stage's twin, the file, the stops, one whole run."""

from __future__ import annotations

from pathlib import Path

from piezo_force_control import params
from piezo_force_control.evaluation.bag import write_trace
from piezo_force_control.hysteresis import from_params as hysteresis_from_params
from piezo_force_control.hysteresis import representative_model
from piezo_force_control.resources import config_path
from piezo_sim.bringup.excite_run import excite_values, simulate_excitation
from piezo_sim.bringup.launch_plan import resolved_mode
from piezo_sim.emulator.variant import StageVariant
from piezo_sim.offline.runner import ideal_sensors, load_system_params, params_files
from piezo_sim.reports.ident_report import SHORT
from piezo_sim.studies import tune_2dof, tuning, tuning_adrc
from piezo_sim.studies.commission.cli import identify, main
from piezo_sim.studies.commission.gains import file_sections, TunedGains, write_file
from piezo_sim.studies.commission.model import (CommissionError, contact_voltage_max,
                                                IdentifiedModel, latched, usable, write_sections)
import pytest
import yaml


def representative() -> IdentifiedModel:
    """Return the representative stage as a model: what the base files and defaults say."""
    plant = params.load_params(params.NODE_PLANT, params_files('nominal'))
    controller = params.load_params(params.NODE_CONTROLLER, params_files('nominal'))
    return IdentifiedModel(plant['model.mass'], plant['model.damping'],
                           plant['model.stiffness'], hysteresis_from_params(controller),
                           plant['environment.stiffness'], plant['environment.damping'],
                           plant['environment.contact_position'], representative_model())


@pytest.fixture(scope='module')
def twin(tmp_path_factory):
    path = tmp_path_factory.mktemp('twin') / 'twin.yaml'
    representative().write_twin(path)
    return str(path)


def test_the_twin_of_the_representative_stage_loads_the_same_values(twin):
    for mode in ('pi', 'adrc', 'proposed_2dof'):
        assert (load_system_params('nominal', mode, [ideal_sensors(), twin])
                == load_system_params('nominal', mode, [ideal_sensors()]))


def test_the_tuners_score_the_representative_twin_as_the_built_in_stage(twin):
    # twin runs: a tuner given the representative stage's file scores every candidate as today
    for rate, delay in ((10000.0, 0), (1000.0, 1)):
        assert (tuning.evaluate(0.11, 8800.0, 0.05, rate, delay, [twin])
                == tuning.evaluate(0.11, 8800.0, 0.05, rate, delay))
        assert (tuning_adrc.evaluate(700.0, 7000.0, 6e5, 0.05, rate, delay, [twin])
                == tuning_adrc.evaluate(700.0, 7000.0, 6e5, 0.05, rate, delay))
    stage = tune_2dof.Stage([twin])
    assert stage.objects() == tune_2dof.OBJECTS == (1000.0, 2000.0, 4000.0)
    assert (tune_2dof.evaluate(150.0, 300.0, 0.03, stage)
            == tune_2dof.evaluate(150.0, 300.0, 0.03))


def test_the_tuners_see_the_identified_stage(tmp_path):
    stiff = IdentifiedModel(0.026, 4.0, 7e4, representative_model(), 6000.0, 1.0, 20e-6)
    values = load_system_params('nominal', 'pi', [ideal_sensors()])
    plant = dict(values[params.NODE_PLANT], **{'model.mass': 0.026, 'model.damping': 4.0,
                                               'model.stiffness': 7e4,
                                               'environment.stiffness': 6000.0})
    _, pm = tuning.loop_margins(0.1, 8000.0, plant)  # the margin of the stage's own plant
    path = tmp_path / 'twin.yaml'
    stiff.write_twin(path)
    assert tuning.evaluate(0.1, 8000.0, 0.02, files=[str(path)]).phase_margin_deg == pm
    assert tune_2dof.Stage([str(path)]).objects() == (3000.0, 6000.0, 12000.0)


def _gains() -> TunedGains:
    pi = tuning.Candidate(0.05, 5000.0, 3.0, 60.0, 1e-3, 0.0)
    return TunedGains(500.0, 1, pi, None, None, float('nan'), {'adrc': 'test'})


def test_the_file_holds_the_model_the_gains_and_the_real_time_settings(tmp_path):
    model = IdentifiedModel(0.026, 4.0, 7e4, representative_model(), 600.0, 1.0, 20e-6)
    path = tmp_path / 'stage.yaml'
    write_sections(path, file_sections(model, _gains()), 'a comment')
    files = params_files('nominal', [str(config_path('realtime.yaml')), str(path)])
    controller = params.load_params(params.NODE_CONTROLLER, files)
    assert (controller['control_rate'], controller['transport_delay']) == (500.0, 1)
    assert (controller['model.mass'], controller['model.stiffness']) == (0.026, 7e4)
    assert (controller['pi.proportional_gain'], controller['pi.integral_gain']) == (0.05, 5000.0)
    assert controller['pi.antiwindup_gain'] == min(250.0, 5000.0 / 0.05)
    assert controller['proposed_2dof.environment_stiffness'] == 600.0
    assert hysteresis_from_params(controller) == representative_model()
    assert resolved_mode(files) == 'proposed_discrete'
    for node in (params.NODE_PLANT, params.NODE_OBSERVER, params.NODE_BRIDGE):
        values = params.load_params(node, files)
        assert (values['control_rate'], values['transport_delay']) == (500.0, 1)
    assert params.load_params(params.NODE_PLANT, files)['lockstep'] is False
    assert params.load_params(params.NODE_PLANT, files)['model.mass'] == 0.02  # the true stage


def test_a_value_a_node_refuses_writes_nothing(tmp_path):
    path = tmp_path / 'bad.yaml'
    with pytest.raises(ValueError, match='model.mass'):
        write_sections(path, {params.NODE_CONTROLLER: {'model.mass': -1.0}})
    model = IdentifiedModel(0.026, 4.0, 7e4, representative_model(), 600.0, 1.0, 20e-6)
    two = TunedGains(1000.0, 2, _gains().pi, None, None, float('nan'))
    with pytest.raises(CommissionError, match='sliding_gain .* transport_delay 2'):
        write_file(path, model, two, 'summary', [])  # the policy's eta1 dt = 0.9 needs delay 1
    assert not path.exists()


def _excitation_bags(folder: Path, variant: StageVariant, **excite: float) -> list[str]:
    """Record the free-space and contact excitations offline (the nodes' loop object)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, reach in (('free', {'environment.contact_position': 1.0}), ('contact', {})):
        values = params.load_params(params.NODE_PLANT, (),
                                    {**variant.plant_overrides(), **reach})
        write_trace(simulate_excitation(values, excite_values(values, {**SHORT, **excite})),
                    folder / name)
        paths.append(str(folder / name))
    return paths


STIFF = StageVariant(mass=-0.3, stiffness=0.3, object_stiffness=2.0)
"""A stage whose object the full-range contact excitation presses above 1 N."""


@pytest.mark.slow
def test_a_contact_excitation_that_latched_is_refused_when_given(tmp_path, capsys):
    bags = _excitation_bags(tmp_path, STIFF)
    out = tmp_path / 'stage.yaml'
    assert main(['--stage', 'sim', '--bags', *bags, '--out', str(out)]) == 1
    assert 'reached excite.force_limit 1 N and retracted' in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_a_contact_excitation_up_to_the_sized_voltage_gives_k(tmp_path):
    limit = params.defaults(params.NODE_EXCITE)['excite.force_limit']
    first = identify([Path(p) for p in _excitation_bags(tmp_path / 'a', STIFF)])
    assert latched(first, limit)
    top = contact_voltage_max(first, limit, -20.0, 120.0)
    limited = {'voltage_max': top, 'excite.dynamic_offset': 0.5 * (top - 20.0)}
    free, _ = _excitation_bags(tmp_path / 'b', STIFF, **limited)
    _, contact = _excitation_bags(tmp_path / 'c', STIFF, **limited, **{
        'excite.step_duration': 0.0, 'excite.chirp_duration': 0.0})  # as commission runs it
    again = identify([Path(free), Path(contact)])
    assert not latched(again, limit)
    usable(again)
    true = STIFF.true_values()
    for name in ('mass', 'damping', 'stiffness'):  # the variant's true values
        assert getattr(again, name) == pytest.approx(true[name], rel=0.02)


@pytest.mark.slow
def test_no_contact_stops_with_the_reason_and_writes_nothing(tmp_path, capsys):
    bags = _excitation_bags(tmp_path, StageVariant(object_position=1.0))  # out of reach
    out = tmp_path / 'out' / 'stage.yaml'
    assert main(['--stage', 'sim', '--bags', *bags, '--out', str(out)]) == 1
    err = capsys.readouterr().err
    assert 'no contact found' in err and 'nothing written' in err
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('argv, message', [
    (['--stage', 'pi_gcs'], 'needs --bags'),
    (['--stage', 'sim', '--host', 'x'], '--host and --port go with --stage pi_gcs'),
    (['--stage', 'sim', '--variant', 'mass=1,foo=2'], 'no variant key'),
    (['--stage', 'sim', '--attempts', '0'], '--attempts >= 1'),
])
def test_bad_arguments_exit_2_with_the_reason(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as stop:
        main([*argv, '--out', str(tmp_path / 'x.yaml')])
    assert stop.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / 'x.yaml').exists()


@pytest.mark.slow
@pytest.mark.ros
def test_commission_on_sim_identifies_tunes_and_validates_or_writes_nothing(tmp_path, capsys):
    """
    The whole command on the simulated stage (a variant), from recorded excitations.

    Identification and tuning must pass. Validation is a real-time run: where the loop holds
    F_d the file must carry the variant's identified values and bringup must take it; where
    the machine cannot keep the loop's rate (docs/commissioning.md) the command must stop at
    validation with the reason and write nothing.
    """
    variant = StageVariant(mass=0.3, stiffness=-0.3, object_stiffness=1.0)
    bags = _excitation_bags(tmp_path, variant)
    variant_file = tmp_path / 'variant.yaml'
    variant.write(variant_file)
    out = tmp_path / 'stage.yaml'
    code = main(['--stage', 'sim', '--bags', *bags, '--stage-params', str(variant_file),
                 '--out', str(out), '--validate-seconds', '3'])
    printed = capsys.readouterr()
    assert '[3/6] tuning' in printed.out and '[4/6] validation' in printed.out, printed.err
    if code != 0:
        assert code == 1 and 'commission: validation: ' in printed.err, printed.err
        assert 'nothing written' in printed.err and not out.exists()
        return
    files = params_files('nominal', [str(config_path('realtime.yaml')), str(out)])
    controller = params.load_params(params.NODE_CONTROLLER, files)
    true = variant.true_values()
    assert controller['model.mass'] == pytest.approx(true['mass'], rel=0.02)
    assert controller['model.stiffness'] == pytest.approx(true['stiffness'], rel=0.02)
    assert controller['proposed_2dof.environment_stiffness'] == pytest.approx(
        true['environment_stiffness'], rel=0.05)
    page = (tmp_path / 'stage_report' / 'index.md').read_text()
    assert '| nominal | proposed_discrete |' in page and '![hysteresis]' in page
    assert yaml.safe_load(out.read_text())[params.NODE_CONTROLLER]['ros__parameters'][
        'mode'] == 'proposed_discrete'
