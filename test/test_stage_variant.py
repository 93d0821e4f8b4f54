"""Stage variants (``piezo_sim.emulator.variant``): the mapping to plant_sim, its errors."""

from __future__ import annotations

import numpy as np
from piezo_force_control import params
from piezo_sim.emulator.cli import main as emulator_main
from piezo_sim.emulator.variant import StageVariant, VariantError
from piezo_sim.plant.config import config_from_params
import pytest
import yaml


def test_each_key_sets_its_plant_parameter_from_the_representative_values():
    base = params.defaults(params.NODE_PLANT)
    variant = StageVariant.parse('mass=+0.3, damping=-0.5,stiffness=-0.3,object_stiffness=5,'
                                 'object_position=25e-6')
    assert variant.plant_overrides() == {
        'deviation.mass': 0.3, 'deviation.damping': -0.5, 'deviation.stiffness': -0.3,
        'environment.stiffness': 5 * base['environment.stiffness'],
        'environment.contact_position': 25e-6}
    config = config_from_params({**base, **variant.plant_overrides()})
    true = config.true_model  # the plant's own reading of the deviations
    assert variant.true_values() == pytest.approx({
        'mass': true.mass, 'damping': true.damping, 'stiffness': true.stiffness,
        'environment_stiffness': config.environment.stiffness}, rel=1e-15)
    assert true.mass == pytest.approx(1.3 * base['model.mass'], rel=1e-15)


def test_the_representative_variant_changes_nothing():
    assert StageVariant.parse('').plant_overrides() == {}
    assert StageVariant().spec() == ''


def test_hysteresis_scales_the_stroke_by_its_factor():
    base = params.defaults(params.NODE_PLANT)
    voltage = np.concatenate([np.linspace(-20.0, 120.0, 400), np.linspace(120.0, -20.0, 400)])

    def curve(values):
        model = config_from_params(values).hysteresis
        return model(voltage) - values['hysteresis.offset']

    scaled = {**base, **StageVariant(hysteresis=1.5).plant_overrides()}
    # H(v) - q is linear in the weights p_i (eq. 30): 1.5 times the weights, 1.5 times H - q
    np.testing.assert_allclose(curve(scaled), 1.5 * curve(base), rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize('text, message', [
    ('massa=0.3', 'no variant key'), ('mass', 'expected KEY=VALUE'),
    ('mass=heavy', 'is no number'), ('mass=-0.95', 'must be > -0.9'),
    ('mass=0.1,mass=0.2', 'given twice'), ('object_stiffness=0', 'must be > 0'),
    ('hysteresis=-1', 'must be > 0'), ('object_position=nan', 'finite'),
])
def test_a_bad_variant_is_refused_with_the_reason(text, message):
    with pytest.raises(VariantError, match=message):
        StageVariant.parse(text)


def test_the_params_file_is_what_plant_sim_loads(tmp_path):
    variant = StageVariant(mass=0.3, hysteresis=2.0, object_stiffness=0.3)
    path = tmp_path / 'stage.yaml'
    variant.write(path)
    loaded = params.load_params(params.NODE_PLANT, [str(path)])
    for name, value in variant.plant_overrides().items():
        assert loaded[name] == value
    assert list(yaml.safe_load(path.read_text())) == [params.NODE_PLANT]


def test_stage_emulator_refuses_a_bad_variant_before_it_listens(capsys):
    assert emulator_main(['--variant', 'stiffness=stiff', '--port', '0', '--rdt-port', '-1']) == 2
    assert "stiffness = 'stiff' is no number" in capsys.readouterr().err
