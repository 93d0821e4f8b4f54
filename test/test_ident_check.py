"""``ident_report.check``: an identified stage against the plant, by twin runs."""

from types import SimpleNamespace

from piezo_force_control import params
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_sim.offline.runner import run_scenario
from piezo_sim.reports import ident_report
import pytest
import yaml

KEYS = {'mass': 'model.mass', 'damping': 'model.damping', 'stiffness': 'model.stiffness'}


@pytest.mark.parametrize('scale', [(1.0, 1.0, 1.0), (1.05, 0.98, 1.01)])
def test_check_gives_the_relative_errors_and_the_twin_runs_ratio(tmp_path, scale):
    # An "identified" stage: the plant's true m, c, k scaled; the errors must be the scales
    # (in %), and the RMS figures those of the 20 Hz run with the file and without it,
    # computed here again.
    plant = params.load_params(params.NODE_PLANT)
    values = {key: plant[key] * s for key, s in zip(KEYS.values(), scale)}
    stage = tmp_path / 'stage.yaml'
    stage.write_text(yaml.safe_dump({node: {'ros__parameters': values} for node in (
        params.NODE_CONTROLLER, params.NODE_OBSERVER)}), encoding='utf-8')
    identified = SimpleNamespace(**{name: values[key] for name, key in KEYS.items()})
    found = ident_report.check(identified, stage)
    assert set(found.errors_percent) == set(ident_report.PARAMETERS) == set(KEYS)
    for (name, key), s in zip(KEYS.items(), scale):
        assert found.errors_percent[name] == pytest.approx((s - 1) * 100, abs=1e-9)
    rms = compute_metrics(run_scenario('disturbance_20hz', 'proposed', files=[stage]))
    ref = compute_metrics(run_scenario('disturbance_20hz', 'proposed'))
    assert found.rms_identified_N == rms.rms_force_error_N
    assert found.rms_true_N == ref.rms_force_error_N
    assert found.ratio == rms.rms_force_error_N / ref.rms_force_error_N
    assert (found.ratio == 1.0) == (scale == (1.0, 1.0, 1.0))
