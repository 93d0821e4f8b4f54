"""Tests of the generalized Prandtl-Ishlinskii hysteresis module."""

import math

import numpy as np
from piezo_force_control.hysteresis import (
    from_params,
    HysteresisCompensator,
    HysteresisState,
    identify,
    InversePrandtlIshlinskii,
    load_yaml,
    play,
    play_bank,
    PrandtlIshlinskii,
    representative_model,
    save_yaml,
    TanhEnvelope,
    to_params,
    write_params_file,
)
import pytest
import yaml

V_MIN = -20.0
V_MAX = 120.0


@pytest.fixture(scope='module')
def model():
    return representative_model()


def _voltage_histories(seed=1234, n=3000):
    """Return seeded smooth, random-walk and decaying-sine histories in [-20, 120] V."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    smooth = 50.0 + 35.0 * np.sin(2 * np.pi * 3 * t) + 30.0 * np.sin(2 * np.pi * 7.3 * t + 1.0)
    walk = 50.0 + np.cumsum(rng.normal(0.0, 4.0, n))
    walk = V_MIN + np.abs(np.mod(walk - V_MIN, 2 * (V_MAX - V_MIN)) - (V_MAX - V_MIN))
    jumps = rng.uniform(V_MIN, V_MAX, n)
    sweep = 50.0 + 70.0 * (1.0 - t) * np.sin(2 * np.pi * 12 * t)
    hist = {'smooth': np.clip(smooth, V_MIN, V_MAX), 'random_walk': walk,
            'random_jumps': jumps, 'decaying_sine': sweep}
    for name, v in hist.items():
        assert v.min() >= V_MIN and v.max() <= V_MAX, name
    return hist


def _sweep(n=2001, center=50.0, amplitude=70.0, cycles=10):
    """Decaying-amplitude sine sweep (V) that excites nested minor loops."""
    t = np.linspace(0.0, 1.0, n)
    return center + amplitude * (1.0 - 0.9 * t) * np.sin(2 * np.pi * cycles * t)


# ---------------------------------------------------------------------------
# play operator and envelope
# ---------------------------------------------------------------------------

def test_play_operator_basic_facts():
    # inside the band [z - r, z + r] the output holds
    for u in (-0.49, 0.0, 0.3, 0.5):
        assert play(u, 0.5, 0.0) == 0.0
    # leaving upwards follows u - r, downwards u + r
    assert play(2.0, 0.5, 0.0) == pytest.approx(1.5)
    assert play(-2.0, 0.5, 0.0) == pytest.approx(-1.5)
    # zero threshold is the identity
    assert play(0.7, 0.0, -3.0) == 0.7
    # vectorised over thresholds
    out = play(1.0, np.array([0.0, 0.5, 2.0]), np.zeros(3))
    np.testing.assert_allclose(out, [1.0, 0.5, 0.0])
    assert isinstance(play(1.0, 0.5, 0.0), float)


def test_play_sequence_has_memory():
    # the same input value gives different outputs depending on direction
    r = 1.0
    z = 0.0
    for u in (0.0, 3.0, 1.0):
        z = play(u, r, z)
    up = z                                  # came down from 3: holds at 2
    z = 0.0
    for u in (0.0, -3.0, 1.0):
        z = play(u, r, z)
    down = z                                # came up from -3: holds at 0
    assert up == pytest.approx(2.0) and down == pytest.approx(0.0)


def test_play_bank_over_a_history_is_bit_identical_to_stepping_play():
    # identification builds its regressors with the prefix scan; min/max only, so no rounding
    u = _voltage_histories(n=5000)['random_jumps']
    r = np.arange(14) * 5.0
    z = np.full(r.size, u[0])
    expected = np.empty((u.size, r.size))
    for k, uk in enumerate(u):
        z = play(uk, r, z)
        expected[k] = z
    np.testing.assert_array_equal(play_bank(u, r, np.full(r.size, u[0])), expected)


def test_envelope_properties():
    env = TanhEnvelope(0.005, 45.0)
    v = np.linspace(-100.0, 200.0, 3001)
    g = env(v)
    assert np.all(np.diff(g) > 0.0), 'envelope must be strictly increasing'
    assert env(45.0) == pytest.approx(45.0)
    assert env.derivative(45.0) == pytest.approx(1.0)
    dg = np.gradient(g, v)
    np.testing.assert_allclose(dg[1:-1], env.derivative(v)[1:-1], rtol=1e-4)
    np.testing.assert_allclose(env.inverse(g), v, atol=1e-9)
    # scalar and array paths agree
    for x in (-20.0, 45.0, 73.0, 120.0):
        assert env(x) == pytest.approx(float(env(np.array([x]))[0]), abs=1e-12)
        assert env.inverse(env(x)) == pytest.approx(x, abs=1e-9)
        assert isinstance(env(x), float) and isinstance(env.inverse(x), float)
    # rate 0 is the classical PI (identity)
    ident = TanhEnvelope(0.0, 45.0)
    assert ident(12.5) == 12.5 and ident.inverse(12.5) == 12.5
    # outside the range the inverse is clipped: finite, large, correct sign
    far = env.inverse(45.0 + 1.0 / 0.005 + 1.0)
    assert math.isfinite(far) and far > 45.0 + 10.0 / 0.005
    assert env.inverse(45.0 - 1e3) < 45.0 - 10.0 / 0.005


# ---------------------------------------------------------------------------
# forward model and inverse
# ---------------------------------------------------------------------------

def test_vectorised_evaluation_matches_sequential_play(model):
    v = _voltage_histories(n=800)['random_walk']
    y, state = model.evaluate(v)
    r = np.array(model.thresholds)
    z = model.initial_state(v[0])
    y_seq = np.empty_like(v)
    for k, vk in enumerate(v):
        z = play(model.envelope(vk), r, z)
        y_seq[k] = model.offset + np.dot(model.weights, z)
    np.testing.assert_allclose(y, y_seq, rtol=0.0, atol=1e-18)
    np.testing.assert_allclose(state, z, rtol=0.0, atol=1e-12)
    # continuing from a returned state equals one long run
    y1, s1 = model.evaluate(v[:300])
    y2, s2 = model.evaluate(v[300:], s1)
    np.testing.assert_array_equal(np.concatenate((y1, y2)), y)
    np.testing.assert_array_equal(s2, state)


def test_model_is_hysteretic(model):
    v = np.concatenate((np.linspace(V_MIN, V_MAX, 401), np.linspace(V_MAX, V_MIN, 401)))
    y = model(v)
    up = np.interp(50.0, v[:401], y[:401])
    down = np.interp(50.0, v[401:][::-1], y[401:][::-1])
    stroke = model.stroke(V_MIN, V_MAX)
    assert (down - up) / stroke > 0.05, 'descending branch must lie above ascending branch'


def test_kuhnen_inverse_parameters_by_hand():
    m = PrandtlIshlinskii((0.0, 1.0, 3.0), (1.0, 2.0, 1.0))
    np.testing.assert_allclose(m.inverse_thresholds, [0.0, 1.0, 7.0])
    np.testing.assert_allclose(m.inverse_weights, [1.0, -2.0 / 3.0, -1.0 / 12.0])
    # far on the loading curve all plays move: slopes are reciprocal
    assert np.sum(m.inverse_weights) == pytest.approx(1.0 / np.sum(m.weights))
    inv = m.inverse()
    assert isinstance(inv, InversePrandtlIshlinskii)


@pytest.mark.parametrize('name', ['smooth', 'random_walk', 'random_jumps', 'decaying_sine'])
def test_inverse_after_model_is_identity(model, name):
    v = _voltage_histories()[name]
    stroke = model.stroke(V_MIN, V_MAX)
    y, state = model.evaluate(v)
    inv = model.inverse()
    v_rec, _ = inv.evaluate(y, model.inverse_state(model.initial_state(v[0])))
    err_v = float(np.max(np.abs(v_rec - v)))
    # displacement error implied by the voltage error (worst-case slope)
    err_y = err_v * model.slope_bounds(V_MIN, V_MAX)[1]
    assert err_y < 1e-6 * stroke, (
        f'{name}: max |H^-1(H(v)) - v| = {err_v:.3e} V '
        f'({100 * err_y / stroke:.2e} % of stroke)')
    # default initial state of the inverse is the matching demagnetised one
    np.testing.assert_allclose(inv(y), v_rec, atol=1e-9)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_model_after_inverse_is_identity(model, seed):
    rng = np.random.default_rng(seed)
    n = 2000
    t = np.linspace(0.0, 1.0, n)
    y_lo = float(model(np.array([V_MIN]))[0])
    stroke = model.stroke(V_MIN, V_MAX)
    smooth = 0.5 + 0.4 * np.sin(2 * np.pi * (2 + seed) * t) * np.cos(2 * np.pi * 0.7 * t)
    walk = np.clip(0.5 + np.cumsum(rng.normal(0.0, 0.02, n)), 0.02, 0.95)
    for y_ref in (y_lo + stroke * smooth, y_lo + stroke * walk):
        y_ref = np.concatenate(([y_lo], y_ref))
        v, _ = model.inverse().evaluate(y_ref)
        assert np.all(np.isfinite(v))
        y_out, _ = model.evaluate(v, model.initial_state(V_MIN))
        err = float(np.max(np.abs(y_out - y_ref)))
        assert err < 1e-9 * stroke, f'max |H(H^-1(y)) - y| = {err:.3e} m'


def test_naive_inverse_is_not_good_enough(model):
    """Negative control: a hysteresis-free linear inverse misses by several % of stroke."""
    v = _voltage_histories()['decaying_sine']
    y = model(v)
    stroke = model.stroke(V_MIN, V_MAX)
    k = stroke / (V_MAX - V_MIN)
    y0 = float(model(np.array([V_MIN]))[0])
    v_lin = V_MIN + (y - y0) / k
    y_lin = model(v_lin)
    err = float(np.max(np.abs(y_lin - y))) / stroke
    assert err > 0.03, f'linear inverse error only {100 * err:.2f} % of stroke'


def test_inverse_state_relation(model):
    v = _voltage_histories()['random_walk']
    inv = model.inverse()
    y, _ = model.evaluate(v)
    z_init = model.initial_state(v[0])
    # demagnetised forward state maps to the demagnetised inverse state
    np.testing.assert_allclose(model.inverse_state(z_init), inv.initial_state(y[0]),
                               rtol=0.0, atol=1e-18)
    _, zhat_run = inv.evaluate(y[:1], model.inverse_state(z_init))
    for k in (1, 17, 400, 1234, 2999):
        _, z_k = model.evaluate(v[:k])
        _, zhat_along = inv.evaluate(y[:k], model.inverse_state(z_init))
        zhat_rel = model.inverse_state(z_k)
        np.testing.assert_allclose(zhat_rel, zhat_along, rtol=0.0, atol=1e-17)
        # continuing from the related state reproduces the input exactly
        v_cont, _ = inv.evaluate(y[k:k + 200], zhat_rel)
        np.testing.assert_allclose(v_cont, v[k:k + 200], rtol=0.0, atol=1e-9)
        # and the relation is consistent with the current point
        assert np.dot(inv.weights, zhat_rel) == pytest.approx(z_k[0], abs=1e-9)
        assert zhat_rel[0] == pytest.approx(y[k - 1] - model.offset, abs=1e-18)


def test_major_loop_facts_match_simulation(model):
    n = 4001
    up = np.linspace(V_MIN, V_MAX, n)
    down = up[::-1]
    y, _ = model.evaluate(np.concatenate((up, down, up)))
    y_desc = y[n:2 * n][::-1]
    y_asc = y[2 * n:]
    stroke_sim = y_desc[-1] - y_asc[0]
    width_sim = float(np.max(y_desc - y_asc))
    assert model.stroke(V_MIN, V_MAX) == pytest.approx(stroke_sim, rel=1e-12)
    assert model.max_loop_width(V_MIN, V_MAX) == pytest.approx(width_sim, rel=1e-3)
    assert model.max_loop_width(V_MIN, V_MAX) >= width_sim - 1e-18
    v, asc, desc = model.major_loop(V_MIN, V_MAX, n)
    np.testing.assert_allclose(asc, y_asc, rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(desc, y_desc, rtol=0.0, atol=1e-15)
    k_min, k_max = model.slope_bounds(V_MIN, V_MAX)
    slopes = np.diff(np.concatenate((asc, desc))) / np.diff(np.concatenate((v, v)))
    slopes = slopes[np.isfinite(slopes) & (np.abs(slopes) < 1.0)]
    assert slopes.min() >= k_min * (1 - 1e-6) and slopes.max() <= k_max * (1 + 1e-6)


# ---------------------------------------------------------------------------
# compensator
# ---------------------------------------------------------------------------

def test_compensator_tracks_reference_exactly(model):
    comp = HysteresisCompensator(model, V_MIN, V_MAX)
    stroke = model.stroke(V_MIN, V_MAX)
    # after an excursion the lowest reachable point at V_MIN is the major-loop
    # bottom (above the initial-curve value H(V_MIN) = 0)
    y_bottom = float(model.major_loop(V_MIN, V_MAX, 2)[1][0])
    assert y_bottom > comp.applied_displacement + 0.01 * stroke
    rng = np.random.default_rng(7)
    ref = y_bottom + stroke * np.clip(0.5 + np.cumsum(rng.normal(0.0, 0.03, 1500)), 0.03, 0.95)
    volts = np.empty_like(ref)
    for k, y in enumerate(ref):
        volts[k] = comp.command(y)
        assert not comp.clamped
        assert abs(comp.applied_displacement - y) < 1e-12 * stroke
    y_model, z = model.evaluate(volts, model.initial_state(V_MIN))
    err = float(np.max(np.abs(y_model - ref)))
    assert err < 1e-12 * stroke, f'feedforward error {err:.3e} m'
    np.testing.assert_allclose(comp.state, z, rtol=0.0, atol=1e-12)


def test_compensator_clamps_without_windup(model):
    comp = HysteresisCompensator(model, V_MIN, V_MAX)
    stroke = model.stroke(V_MIN, V_MAX)
    y0 = comp.applied_displacement
    applied = []
    # ramp up into and far beyond the upper limit
    for frac in np.linspace(0.0, 1.5, 300):
        applied.append(comp.command(y0 + frac * stroke))
    assert comp.clamped and comp.voltage == V_MAX and applied[-1] == V_MAX
    y_sim, _ = model.evaluate(np.array(applied), model.initial_state(V_MIN))
    assert comp.applied_displacement == pytest.approx(y_sim[-1], abs=1e-15)
    assert comp.applied_displacement == pytest.approx(
        model.major_loop(V_MIN, V_MAX, 2)[2][-1], abs=1e-15)
    # staying saturated must not wind anything up
    for _ in range(500):
        comp.command(y0 + 3.0 * stroke)
    # back inside the range: exact again on the very first sample
    target = y0 + 0.6 * stroke
    v = comp.command(target)
    assert not comp.clamped and V_MIN < v < V_MAX
    assert abs(comp.applied_displacement - target) < 1e-12 * stroke
    # lower limit
    v = comp.command(y0 - 0.5 * stroke)
    assert comp.clamped and v == V_MIN
    target = y0 + 0.2 * stroke
    comp.command(target)
    assert not comp.clamped
    assert abs(comp.applied_displacement - target) < 1e-12 * stroke


def test_compensator_peek_and_reset(model):
    comp = HysteresisCompensator(model, V_MIN, V_MAX)
    stroke = model.stroke(V_MIN, V_MAX)
    y0 = comp.applied_displacement
    comp.command(y0 + 0.7 * stroke)
    comp.command(y0 + 0.3 * stroke)
    before = comp.state
    res = comp.peek_detailed(y0 + 0.5 * stroke)
    assert comp.peek(y0 + 0.5 * stroke) == res.voltage
    np.testing.assert_array_equal(comp.state, before)
    v = comp.command(y0 + 0.5 * stroke)
    assert v == res.voltage and comp.applied_displacement == res.applied_displacement
    assert comp.peek_detailed(y0 + 2 * stroke).clamped
    with pytest.raises(ValueError, match='displacement_m'):
        comp.command(float('nan'))
    comp.reset(10.0)
    np.testing.assert_allclose(comp.state, model.initial_state(10.0))
    assert comp.voltage == 10.0
    assert comp.command(comp.applied_displacement) == pytest.approx(10.0, abs=1e-9)
    with pytest.raises(ValueError, match='voltage_min'):
        HysteresisCompensator(model, 10.0, -10.0)


def test_the_compensator_runs_the_tested_inverse(model):
    """One inverse: each command equals one step of the batch inverse from the same state."""
    comp = HysteresisCompensator(model, V_MIN, V_MAX)
    inv = model.inverse()
    stroke = model.stroke(V_MIN, V_MAX)
    rng = np.random.default_rng(3)
    ref = comp.applied_displacement + stroke * np.clip(
        np.cumsum(rng.normal(0.02, 0.05, 400)), 0.0, 0.9)
    for y in ref:
        expected, _ = inv.evaluate([y], model.inverse_state(comp.state))
        assert comp.command(y) == min(max(expected[0], V_MIN), V_MAX)


def test_hysteresis_state_is_the_forward_model_with_its_memory(model):
    v = _voltage_histories(n=600)['random_walk']
    stage = HysteresisState(model, v[0])
    np.testing.assert_array_equal(stage.state, model.initial_state(v[0]))
    assert stage.displacement == pytest.approx(model.output(model.initial_state(v[0])),
                                               rel=1e-15)
    y = []
    for vk in v:
        before = stage.state
        peeked = stage.peek(vk)
        np.testing.assert_array_equal(stage.state, before)  # peeking changes nothing
        y.append(stage.step(vk))
        assert y[-1] == peeked
    y_model, z = model.evaluate(v)
    np.testing.assert_array_equal(y, y_model)
    np.testing.assert_array_equal(stage.state, z)
    # the memory matters: back at the first voltage, the displacement is another one
    assert abs(stage.step(v[0]) - y_model[0]) > 1e-3 * model.stroke(V_MIN, V_MAX)
    assert stage.reset(v[0]) == pytest.approx(y_model[0], rel=1e-12)
    with pytest.raises(ValueError, match='voltage'):
        stage.step(float('nan'))
    with pytest.raises(ValueError, match='model'):
        HysteresisState(model.inverse(), 0.0)


# ---------------------------------------------------------------------------
# identification
# ---------------------------------------------------------------------------

def test_identify_recovers_known_model():
    n, r_max = 10, 70.0
    r = np.arange(n) / n * r_max
    p = np.concatenate(([2.0e-6], 4.0e-7 * np.exp(-r[1:] / 30.0)))
    true = PrandtlIshlinskii(tuple(r), tuple(p), 1.0e-5, TanhEnvelope(0.004, 55.0))
    v = _sweep()
    y = true(v)
    fit, report = identify(v, y, n_operators=n, max_threshold=r_max)
    np.testing.assert_allclose(fit.thresholds, r, rtol=0.0, atol=1e-12)
    w_err = float(np.max(np.abs(np.array(fit.weights) - p))) / float(p.max())
    assert w_err < 1e-6, f'weight error {w_err:.2e} of max weight'
    assert fit.envelope.rate == pytest.approx(0.004, rel=1e-4)
    assert fit.envelope.center == pytest.approx(55.0, abs=1e-2)
    assert fit.offset == pytest.approx(1.0e-5, abs=1e-10)
    assert report.n_samples == v.size
    assert report.stroke_m == pytest.approx(float(np.ptp(y)))
    assert report.rms_error_pct_of_stroke < 0.1, report
    assert report.max_error_pct_of_stroke < 0.1, report
    assert report.rms_error_pct_of_stroke == pytest.approx(
        100.0 * report.rms_error_m / report.stroke_m)


def test_identify_mismatched_structure(model):
    v = _sweep()
    y = model(v)
    fit, report = identify(v, y, n_operators=8)
    assert fit.n_operators == 8
    assert report.rms_error_pct_of_stroke < 1.0, (
        f'RMS error {report.rms_error_pct_of_stroke:.3f} % of stroke')
    assert report.max_error_pct_of_stroke < 2.0, report
    # the identified model also predicts unseen data reasonably
    v_test = _voltage_histories(seed=99, n=1500)['smooth']
    err = np.max(np.abs(fit(v_test) - model(v_test))) / model.stroke(V_MIN, V_MAX)
    assert err < 0.02, f'validation max error {100 * err:.2f} % of stroke'
    # the envelope fit helps on asymmetric data
    _, report_classic = identify(v, y, n_operators=8, fit_envelope=False)
    assert report.rms_error_m < report_classic.rms_error_m


def test_identify_classical_deterministic_and_p0_positive():
    r = np.arange(6) / 6 * 60.0
    p = np.array([1e-12, 5e-7, 4e-7, 3e-7, 2e-7, 1e-7])
    true = PrandtlIshlinskii(tuple(r), tuple(p), 0.0)
    v = _sweep(n=1500)
    y = true(v)
    a, rep_a = identify(v, y, n_operators=6, max_threshold=60.0, fit_envelope=False)
    b, rep_b = identify(v, y, n_operators=6, max_threshold=60.0, fit_envelope=False)
    assert a == b and rep_a == rep_b
    assert a.envelope.rate == 0.0
    assert a.weights[0] > 0.0
    a.inverse()  # invertible
    assert rep_a.rms_error_pct_of_stroke < 0.1, rep_a


def test_identify_rejects_bad_data():
    v = _sweep(n=100)
    with pytest.raises(ValueError, match='displacement'):
        identify(v, v[:-1])
    bad = v.copy()
    bad[5] = np.nan
    with pytest.raises(ValueError, match='voltage'):
        identify(bad, v)
    with pytest.raises(ValueError, match='n_operators'):
        identify(v, v, n_operators=0)


# ---------------------------------------------------------------------------
# parameters and YAML
# ---------------------------------------------------------------------------

def test_params_round_trip(model):
    params = to_params(model)
    assert set(params) == {'hysteresis.thresholds', 'hysteresis.weights', 'hysteresis.offset',
                           'hysteresis.envelope_rate', 'hysteresis.envelope_center'}
    assert all(isinstance(x, float) for x in params['hysteresis.weights'])
    assert from_params(params) == model
    with pytest.raises(ValueError, match='hysteresis.weights'):
        from_params({'hysteresis.thresholds': [0.0]})


def test_yaml_round_trip(model, tmp_path):
    path = tmp_path / 'hyst.yaml'
    save_yaml(model, path)
    loaded = load_yaml(path)
    assert loaded == model
    assert loaded.thresholds == model.thresholds and loaded.weights == model.weights
    doc = yaml.safe_load(path.read_text())
    block = doc['/**']['ros__parameters']['hysteresis']
    assert block['envelope_rate'] == model.envelope.rate
    assert block['offset'] == model.offset
    # custom node name, and a params file with other parameters around it
    path2 = tmp_path / 'ctrl.yaml'
    save_yaml(model, path2, node_name='force_controller')
    doc = yaml.safe_load(path2.read_text())
    doc['force_controller']['ros__parameters']['gain'] = 3.0
    doc['plant'] = {'ros__parameters': {'mass': 1.0}}
    path2.write_text(yaml.safe_dump(doc))
    assert load_yaml(path2) == model
    assert load_yaml(path2, node_name='force_controller') == model
    with pytest.raises(ValueError, match='plant'):
        load_yaml(path2, node_name='missing_node_plant')
    empty = tmp_path / 'empty.yaml'
    empty.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'gain': 1.0}}}))
    with pytest.raises(ValueError, match='hysteresis'):
        load_yaml(empty)


def test_params_file_writer_is_the_one_the_identification_tool_uses(model, tmp_path):
    from piezo_sim.studies import identify as tool
    from piezo_sim.plant.config import REFERENCE_PREFIX
    other = PrandtlIshlinskii(GOOD_R, GOOD_P, 1e-6, TanhEnvelope(0.01, 30.0))
    path = tmp_path / 'two.yaml'
    write_params_file(path, {'a': {'hysteresis': model}, 'b': {'hysteresis': other}},
                      comment='first line\nsecond line')
    text = path.read_text()
    assert text.startswith('# first line\n# second line\n')
    assert '&' not in text and '*' not in text  # no YAML anchors: ROS cannot read them
    assert load_yaml(path, node_name='a') == model and load_yaml(path, node_name='b') == other
    with pytest.raises(ValueError, match='several different'):
        load_yaml(path)
    # identify_hysteresis writes the controller's model and the plant's reference through it
    report = identify(_sweep(n=300), model(_sweep(n=300)), n_operators=4)[1]
    out = tmp_path / 'identified.yaml'
    tool.write_params(other, report, str(out))
    doc = yaml.safe_load(out.read_text())
    controller = doc['force_controller']['ros__parameters']
    plant = doc['plant_sim']['ros__parameters']
    block = controller['hysteresis']
    assert from_params({f'hysteresis.{k}': v for k, v in block.items()}) == other
    assert from_params({f'{REFERENCE_PREFIX}.{k}': v for k, v in
                        plant[REFERENCE_PREFIX].items()}, REFERENCE_PREFIX) == other


@pytest.mark.parametrize('changes, words', [
    ({'weights': [1e-6, -2e-7, 1e-7]}, r'reference_hysteresis\.weights\[1\] = -2e-07'),
    ({'thresholds': [0.0, 10.0]}, r'reference_hysteresis\.weights has 3 elements'),
    ({'envelope_rate': 0.06}, r'reference_hysteresis\.envelope_rate = 0\.06'),
    ({'envelope_center': float('nan')}, r'reference_hysteresis\.envelope_center'),
])
def test_parameter_errors_name_the_prefixed_parameter(changes, words):
    values = to_params(PrandtlIshlinskii(GOOD_R, GOOD_P), 'reference_hysteresis')
    values.update({f'reference_hysteresis.{k}': v for k, v in changes.items()})
    with pytest.raises(ValueError, match=words):
        from_params(values, 'reference_hysteresis')


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------

GOOD_R = (0.0, 10.0, 20.0)
GOOD_P = (1e-6, 2e-7, 1e-7)


@pytest.mark.parametrize('kwargs, field', [
    ({'weights': (1e-6, float('nan'), 1e-7)}, r'weights\[1\]'),
    ({'weights': (1e-6, -2e-7, 1e-7)}, r'weights\[1\]'),
    ({'weights': (0.0, 2e-7, 1e-7)}, r'weights\[0\]'),
    ({'weights': (1e-6, 2e-7)}, 'weights'),
    ({'thresholds': (0.0, 20.0, 10.0)}, r'thresholds\[2\]'),
    ({'thresholds': (0.0, 10.0, 10.0)}, r'thresholds\[2\]'),
    ({'thresholds': (1.0, 10.0, 20.0)}, r'thresholds\[0\]'),
    ({'thresholds': (0.0, float('inf'), 20.0)}, r'thresholds\[1\]'),
    ({'thresholds': ()}, 'thresholds'),
    ({'offset': float('nan')}, 'offset'),
    ({'envelope': TanhEnvelope(0.06, 50.0)}, 'rate'),
])
def test_invalid_model_raises(kwargs, field):
    args = {'thresholds': GOOD_R, 'weights': GOOD_P, 'offset': 0.0,
            'envelope': TanhEnvelope(0.005, 50.0)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        PrandtlIshlinskii(**args)


def test_invalid_envelope_and_state_raise():
    with pytest.raises(ValueError, match='rate'):
        TanhEnvelope(float('nan'), 0.0)
    with pytest.raises(ValueError, match='center'):
        TanhEnvelope(0.0, float('inf'))
    m = PrandtlIshlinskii(GOOD_R, GOOD_P)
    with pytest.raises(ValueError, match='state'):
        m.evaluate([1.0, 2.0], state=[0.0, 0.0])
    with pytest.raises(ValueError, match='v_history'):
        m.evaluate([1.0, float('nan')])
    with pytest.raises(ValueError, match='v_min'):
        m.stroke(10.0, 0.0)


# ---------------------------------------------------------------------------
# representative model
# ---------------------------------------------------------------------------

def test_representative_model_numbers(model):
    stroke = model.stroke(V_MIN, V_MAX)
    width = model.max_loop_width(V_MIN, V_MAX)
    assert 400e-6 <= stroke <= 440e-6, f'stroke {1e6 * stroke:.1f} um'
    assert 0.10 <= width / stroke <= 0.15, f'width {100 * width / stroke:.1f} % of stroke'
    assert 12 <= model.n_operators <= 16
    assert 0.003 <= model.envelope.rate <= 0.006
    assert 40.0 <= model.envelope.center <= 60.0
    assert abs(float(model(np.array([V_MIN]))[0])) < 1e-12
    p = np.array(model.weights[1:])
    assert np.all(np.diff(p) < 0.0), 'weight density must decay'
    # the envelope makes the major loop asymmetric: the classical PI loop is
    # point-symmetric about its centre, this one is not
    v, asc, desc = model.major_loop(V_MIN, V_MAX, 1401)
    mid = 0.5 * (asc[0] + desc[-1])
    asym = float(np.max(np.abs((asc - mid) + (desc[::-1] - mid)))) / stroke
    classic = PrandtlIshlinskii(model.thresholds, model.weights, model.offset)
    _, asc_c, desc_c = classic.major_loop(V_MIN, V_MAX, 1401)
    mid_c = 0.5 * (asc_c[0] + desc_c[-1])
    asym_c = float(np.max(np.abs((asc_c - mid_c) + (desc_c[::-1] - mid_c))))
    assert asym_c < 1e-12
    assert 0.005 < asym < 0.1, f'loop asymmetry {100 * asym:.2f} % of stroke'
