"""Identification of the simulated stage from its own bags (``identify``), and bad input."""

from __future__ import annotations

import math

import numpy as np
from piezo_force_control import params
from piezo_force_control.evaluation.bag import write_trace
from piezo_force_control.hysteresis import identify
from piezo_force_control.model import ActuatorModel
from piezo_force_control.stage_id.cli import main
from piezo_force_control.stage_id.excitation import Excitation, ExciteLoop
from piezo_force_control.stage_id.fit import suggest_impedance
from piezo_sim.bringup.excite_run import excite_values, simulate_excitation
import pytest
from scipy import signal
import yaml

FREE = {'environment.contact_position': 1.0}  # the object out of reach: free space

pytestmark = pytest.mark.slow  # identification from simulated recordings


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """Free-space and contact excitation bags of the default simulated stage."""
    folder = tmp_path_factory.mktemp('ident')
    free_values = params.load_params(params.NODE_PLANT, (), FREE)
    contact_values = params.load_params(params.NODE_PLANT)
    free = simulate_excitation(free_values, excite_values(free_values))
    contact = simulate_excitation(contact_values, excite_values(contact_values))
    write_trace(free, folder / 'free')
    write_trace(contact, folder / 'contact')
    return folder, free, contact_values


@pytest.fixture(scope='module')
def identified(bags):
    folder, _, _ = bags
    out = folder / 'stage.yaml'
    assert main([str(folder / 'free'), str(folder / 'contact'), '--out', str(out),
                 '--no-figures']) == 0
    with open(out, encoding='utf-8') as stream:
        return out, yaml.safe_load(stream)


def test_identifies_m_c_k_within_two_percent_of_what_the_plant_was_given(bags, identified):
    _, _, truth = bags
    true = ActuatorModel.from_params(truth)
    _, doc = identified
    for node in (params.NODE_CONTROLLER, params.NODE_OBSERVER):
        model = doc[node]['ros__parameters']['model']
        assert model['mass'] == pytest.approx(true.mass, rel=0.02)
        assert model['damping'] == pytest.approx(true.damping, rel=0.02)
        assert model['stiffness'] == pytest.approx(true.stiffness, rel=0.02)


def test_hysteresis_residue_within_twice_the_offline_fit_on_the_same_data(bags, identified):
    out, doc = identified
    _, free, _ = bags
    model = params.load_params(params.NODE_CONTROLLER, [out])
    from piezo_force_control.hysteresis import from_params
    fitted = from_params(model)
    sine = free.time < Excitation().sine_duration  # the quasi-static sweep, by its definition
    offline, report = identify(free.voltage[sine][::10], free.position[sine][::10],
                               n_operators=fitted.n_operators)
    residue = np.sqrt(np.mean((fitted(free.voltage)[sine] - free.position[sine]) ** 2))
    assert residue <= 2.0 * report.rms_error_m
    assert params.load_params(params.NODE_PLANT, [out])['reference_hysteresis.weights']


def test_the_identified_file_is_accepted_by_every_node(identified):
    out, _ = identified
    for node in (params.NODE_CONTROLLER, params.NODE_OBSERVER, params.NODE_PLANT):
        params.load_params(node, [out])


def test_environment_and_impedance_suggestion(bags, capsys):
    folder, _, truth = bags
    main([str(folder / 'free'), str(folder / 'contact'), '--out', str(folder / 'e.yaml'),
          '--no-figures'])
    text = capsys.readouterr().out
    line = next(x for x in text.splitlines() if x.startswith('contact:'))
    ke = float(line.split('k_e = ')[1].split()[0])
    ce = float(line.split('c_e = ')[1].split()[0])
    assert ke == pytest.approx(truth['environment.stiffness'], rel=0.02)
    assert ce == pytest.approx(truth['environment.damping'], rel=0.02)


def test_suggested_impedance_settles_the_eq_20_loop_in_the_chosen_time():
    ke, ce, ts = 2000.0, 1.0, 0.015
    mc, cc = suggest_impedance(ke, ce, ts)
    # M_c x'' + (C_c + c_e) x' + k_e x = F_d: step response of k_e / (M_c s^2 + ... + k_e).
    t = np.linspace(0.0, 4 * ts, 40001)
    _, y = signal.step(([ke], [mc, cc + ce, ke]), T=t)
    outside = np.flatnonzero(np.abs(y - 1.0) > 0.02)
    assert t[outside[-1]] == pytest.approx(ts, rel=1e-3)  # last exit from the 2 % band
    assert y.max() <= 1.0 + 1e-9  # critically damped: no overshoot


def _run(args, tmp_path, capsys):
    out = tmp_path / 'out.yaml'
    code = main([*map(str, args), '--out', str(out), '--no-figures'])
    return code, out.exists(), capsys.readouterr().err


def test_a_bag_without_the_command_topic_is_refused(bags, tmp_path, capsys):
    _, free, _ = bags
    from piezo_force_control.messages import topics
    write_trace(free, tmp_path / 'bag', topics_to_write=[topics.FORCE, topics.JOINT_STATES])
    code, written, err = _run([tmp_path / 'bag'], tmp_path, capsys)
    assert (code, written) == (1, False)
    assert 'command' in err and 'bringup --excite' in err


def test_a_too_short_bag_is_refused(bags, tmp_path, capsys):
    _, free, _ = bags
    from piezo_force_control.evaluation.trace import Trace
    short = Trace(*(getattr(free, name)[:500] for name in (
        'time', 'setpoint', 'force', 'contact_force', 'position', 'velocity', 'disturbance',
        'disturbance_estimate', 'effort', 'voltage')))
    write_trace(short, tmp_path / 'short')
    code, written, err = _run([tmp_path / 'short'], tmp_path, capsys)
    assert (code, written) == (1, False) and 'too short' in err


def test_contact_only_is_refused_with_what_to_record(bags, tmp_path, capsys):
    folder, _, _ = bags
    code, written, err = _run([folder / 'contact'], tmp_path, capsys)
    assert (code, written) == (1, False) and 'free space' in err


def test_free_space_alone_cannot_give_k(bags, tmp_path, capsys):
    folder, _, _ = bags
    code, written, err = _run([folder / 'free'], tmp_path, capsys)
    assert (code, written) == (1, False) and 'not identifiable' in err


def test_a_saturated_position_sensor_is_refused(bags, tmp_path, capsys):
    _, free, _ = bags
    from dataclasses import replace
    clipped = replace(free, position=np.minimum(free.position, 0.8 * free.position.max()))
    write_trace(clipped, tmp_path / 'sat')
    code, written, err = _run([tmp_path / 'sat'], tmp_path, capsys)
    assert (code, written) == (1, False) and 'saturated' in err


def test_a_bag_without_dynamic_excitation_is_refused(tmp_path, capsys):
    free_values = params.load_params(params.NODE_PLANT, (), FREE)
    values = excite_values(free_values, {'excite.chirp_duration': 0.0,
                                         'excite.step_duration': 0.0,
                                         'excite.sine_duration': 1.0})
    write_trace(simulate_excitation(free_values, values, values_duration(values)),
                tmp_path / 'slow')
    code, written, err = _run([tmp_path / 'slow', '--stiffness', '1e5'], tmp_path, capsys)
    assert (code, written) == (1, False) and 'dynamic samples' in err


def values_duration(values):
    return Excitation.from_params(values).duration


def test_excitation_stays_in_range_and_retracts_above_the_force_limit():
    values = params.load_params(params.NODE_EXCITE)
    loop = ExciteLoop(values)
    period_ns = int(1e9 / values['control_rate'])
    volts = []
    for k in range(0, 45000, 7):
        loop.on_force(k * period_ns, 0.0)
        volts.append(loop.on_state(k * period_ns, 0.0, 0.0)[0].voltage)
    assert min(volts) >= values['voltage_min'] and max(volts) <= values['voltage_max']
    # First crest at t = 1 / (2 f): mid + half (1 - (1 - final) t / T_sine) (linear decay).
    half = 0.5 * (values['voltage_max'] - values['voltage_min'])
    crest = 0.5 / values['excite.sine_frequency']
    expected = (values['voltage_min'] + half + half * (
        1.0 - (1.0 - values['excite.sine_final_fraction']) * crest
        / values['excite.sine_duration']))
    # The decay moves the maximum a little before the crest and above it: within 0.2 V.
    assert expected - 0.05 <= max(volts) <= expected + 0.2
    stamp = 50000 * period_ns
    loop.on_force(stamp, 2.0 * values['excite.force_limit'])
    answer = loop.on_state(stamp, 0.0, 0.0)[0]
    assert answer.latched and answer.voltage == values['voltage_min']


def test_a_chirp_above_nyquist_is_refused():
    with pytest.raises(params.ParameterError, match='excite.chirp_stop'):
        params.load_params(params.NODE_EXCITE, (), {'excite.chirp_stop': 6000.0})
    assert math.isfinite(Excitation().duration)


def test_noisy_sensors_without_velocity_still_give_m_c_k_within_two_percent(tmp_path):
    """Force noise 1 mN (plant), position noise 10 nm and no velocity (added to the trace)."""
    from dataclasses import replace
    rng = np.random.default_rng(3)
    for name, overrides in (('free', FREE), ('contact', {})):
        values = params.load_params(params.NODE_PLANT, (), {**overrides,
                                                            'sensor.force_noise': 1e-3})
        trace = simulate_excitation(values, excite_values(values))
        trace = replace(trace, position=trace.position + 10e-9 * rng.standard_normal(len(trace)),
                        velocity=np.full(len(trace), np.nan))
        write_trace(trace, tmp_path / name)
    out = tmp_path / 'stage.yaml'
    assert main([str(tmp_path / 'free'), str(tmp_path / 'contact'), '--out', str(out),
                 '--no-figures']) == 0
    true = ActuatorModel.from_params(params.load_params(params.NODE_PLANT))
    found = ActuatorModel.from_params(params.load_params(params.NODE_CONTROLLER, [out]))
    for name in ('mass', 'damping', 'stiffness'):
        assert getattr(found, name) == pytest.approx(getattr(true, name), rel=0.02), name
