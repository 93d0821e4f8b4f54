"""
Every stage driver through its real client code against the emulators over loopback sockets.

``pi_gcs`` goes through ``pipython``'s own ``GCSDevice`` and ``PISocket``; ``netft`` through
the RDT client over UDP; both against :class:`piezo_sim.emulator.stage.Emulator`, whose
controller reports a voltage range (-10..100 V) unlike the package defaults, so that limits
that were assumed rather than read would show.
"""

from dataclasses import replace
import math
import socket
import time

from piezo_force_control import params
from piezo_force_control.hardware.bridge import StageBridge
from piezo_force_control.hardware.driver import (ConfigMismatch, ConnectError, ConnectionLost,
                                                 DeviceError, make_driver)
from piezo_force_control.hardware.netft import StaleForce
from piezo_sim.emulator.gcs_server import GcsDevice
from piezo_sim.emulator.stage import Emulator
from piezo_sim.offline.runner import ideal_sensors
from pipython import GCSError
import pytest

VMIN, VMAX = -10.0, 100.0
DEVICE = replace(GcsDevice(), voltage_min=VMIN, voltage_max=VMAX, force_offset_volts=0.5)


# The driver tests check protocol and calibration arithmetic against the plant's state: on the
# paper's ideal sensors, so that a reading equals the state it was taken from.
IDEAL = params.load_params(params.NODE_PLANT, [ideal_sensors()])


@pytest.fixture
def emulator():
    with Emulator(plant_values=IDEAL, device=DEVICE) as emulator:
        yield emulator


def _values(emulator, **overrides):
    values = params.defaults(params.NODE_BRIDGE)
    values.update({'port': emulator.gcs.port, 'netft.port': emulator.rdt.port,
                   'voltage_min': VMIN, 'voltage_max': VMAX, 'safe_voltage': VMIN,
                   'force_offset': 0.01, 'netft.max_age': 0.1})  # generous under load
    values.update(overrides)
    return params.validate(params.NODE_BRIDGE, values)


def _wait(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.005)


def _applied(emulator):
    return [v for _, v in emulator.gcs.voltages]


def _assert_inside_device_limits(emulator):
    voltages = _applied(emulator)
    assert voltages and all(math.isfinite(v) and VMIN <= v <= VMAX for v in voltages)
    assert emulator.gcs.error == 0 or emulator.gcs.error not in (5, 17)


def test_pi_gcs_reads_identification_and_limits_from_the_device(emulator):
    driver = make_driver(_values(emulator))
    limits = driver.open()
    try:
        assert limits.identification == DEVICE.identification
        assert (limits.voltage_min, limits.voltage_max) == (VMIN, VMAX)
        assert (limits.position_min, limits.position_max) == pytest.approx((0.0, 420e-6))
        assert _applied(emulator) == [VMIN]          # safe voltage on open
        assert emulator.gcs.servo is False           # open loop
        assert driver.write_voltage(500.0) == VMAX and driver.write_voltage(-500.0) == VMIN
        assert _applied(emulator)[-2:] == [VMAX, VMIN]
    finally:
        driver.close()


def test_pi_gcs_sample_is_the_plant_state_in_metres_and_calibrated_newtons(emulator):
    driver = make_driver(_values(emulator))
    driver.open()
    try:
        driver.write_voltage(60.0)
        time.sleep(0.3)  # let the stage settle (damping time constant ~9 ms)
        sample, truth = driver.read_sample(), emulator.plant.sample()
        assert sample.position == pytest.approx(truth.position, abs=1e-9)
        # force = gain * (sensitivity * F + offset_V) + offset_N = 0.1 * (10 F + 0.5) + 0.01
        assert truth.force > 0.0
        assert sample.force == pytest.approx(truth.force + 0.06, abs=1e-6)
        assert math.isnan(sample.velocity)
        assert abs(sample.time - time.time()) < 1.0
    finally:
        driver.close()


@pytest.mark.parametrize('overrides, words', [
    ({'stage_axis': 'A'}, ["stage_axis = 'A'", 'has axes 1']),
    ({'position_unit': 'nm'}, ["position_unit = 'nm'", "reports 'um'"]),
    ({'voltage_min': -20.0, 'safe_voltage': -5.0}, ['voltage_min = -20 V', '[-10, 100] V']),
    ({'voltage_max': 120.0}, ['voltage_max = 120 V', '[-10, 100] V']),
    ({'force_channel': 3}, ['force_channel = 3', 'TAV?']),
    ({'output_channel': 2}, ['output_channel = 2', 'VMI?/VMA?']),
])
def test_pi_gcs_refuses_a_configuration_the_device_contradicts(emulator, overrides, words):
    driver = make_driver(_values(emulator, **overrides))
    with pytest.raises(ConfigMismatch) as error:
        driver.open()
    for word in words:
        assert word in str(error.value)
    assert '\n' not in str(error.value)


def _closed_port():
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def test_pi_gcs_unreachable_host_names_host_and_port_within_the_connect_timeout(emulator):
    port = _closed_port()
    start = time.monotonic()
    with pytest.raises(ConnectError) as error:
        make_driver(_values(emulator, port=port, connect_timeout=0.5)).open()
    assert time.monotonic() - start < 0.5 + 0.5
    assert f'127.0.0.1:{port}' in str(error.value) and 'refused' in str(error.value)


def test_pi_gcs_device_error_reply_carries_the_gcs_text(emulator):
    driver = make_driver(_values(emulator))
    driver.open()
    try:
        emulator.gcs.inject_error(10)
        with pytest.raises(DeviceError) as error:
            driver.write_voltage(20.0)
        assert error.value.code == 10
        assert error.value.text == GCSError.translate_error(10)  # pipython's own table
    finally:
        driver.close()


def test_pi_gcs_dropped_connection_is_lost_within_the_reply_timeout_then_reopens(emulator):
    driver = make_driver(_values(emulator, reply_timeout=0.1))
    driver.open()
    emulator.gcs.drop_connections()
    start = time.monotonic()
    with pytest.raises(ConnectionLost, match=f'127.0.0.1:{emulator.gcs.port}'):
        driver.read_sample()
        driver.write_voltage(0.0)
    assert time.monotonic() - start < 0.1 * 2 + 0.5
    assert driver.open().identification == DEVICE.identification
    driver.close()


def test_bridge_over_gcs_survives_faults_without_leaving_the_device_limits(emulator):
    values = _values(emulator, reconnect_attempts=5, reconnect_period=0.05, reply_timeout=0.1)
    driver = make_driver(values)
    driver.open()
    bridge = StageBridge(driver, values)
    try:
        for stamp, command in enumerate([50.0, 1e6, -1e6, math.nan, math.inf, 40.0], 1):
            bridge.gate.offer(float(stamp), command, time.monotonic())
            bridge.step()
        assert _applied(emulator)[-1] == 40.0
        emulator.gcs.inject_error(10)
        bridge.step()
        assert _applied(emulator)[-1] == VMIN and bridge.counters['device_errors'] == 1
        assert 'device error 10' in bridge.last_error
        bridge.gate.offer(time.time() + 1.0, 30.0, time.monotonic())
        bridge.step()
        assert _applied(emulator)[-1] == 30.0
        emulator.gcs.drop_connections()
        bridge.step()                        # lost, reconnected, safe voltage on reopen
        assert bridge.counters['reconnects'] == 1 and _applied(emulator)[-1] == VMIN
        _assert_inside_device_limits(emulator)
    finally:
        bridge.shutdown()
    assert _applied(emulator)[-1] == VMIN


def test_bridge_gives_up_when_the_controller_stays_away(emulator):
    values = _values(emulator, reconnect_attempts=2, reconnect_period=0.01, reply_timeout=0.1)
    driver = make_driver(values)
    driver.open()
    bridge = StageBridge(driver, values)
    emulator.gcs.close()
    with pytest.raises(ConnectionLost, match='gave up after 2 reconnect'):
        for _ in range(3):
            bridge.step()
    bridge.shutdown()


def test_netft_force_with_gcs_stage_drops_and_counts_bad_packets(emulator):
    driver = make_driver(_values(emulator, driver='pi_gcs+netft'))
    driver.open()
    try:
        driver.write_voltage(60.0)
        time.sleep(0.3)

        def fresh():
            try:
                return driver.read_sample()
            except StaleForce:
                return None  # a loaded machine may starve the streamer for a while
        _wait(fresh, 5.0, 'a fresh RDT sample')
        sample, truth = fresh() or driver.read_sample(), emulator.plant.sample()
        assert sample.force == pytest.approx(truth.force, abs=2e-6)  # counts of 1 uN
        assert sample.position == pytest.approx(truth.position, abs=1e-9)
        rdt = emulator.rdt
        rdt.malformed(3)
        rdt.bad_status(2)
        rdt.out_of_order(4)
        counters = driver.force.validator.counters

        def dropped():
            try:
                driver.read_sample()
            except StaleForce:
                pass  # a loaded machine may starve the streamer; not what this test checks
            return (counters['malformed'], counters['status'], counters['out_of_order']) == (
                3, 2, 4)
        _wait(dropped, 5.0, 'the injected bad packets to be dropped')
        assert math.isfinite(driver.read_sample().force)
        assert driver.counters()['rdt_malformed'] == 3
    finally:
        driver.close()


def test_netft_stale_stream_gives_no_sample_until_it_resumes(emulator):
    values = _values(emulator, driver='pi_gcs+netft')
    driver = make_driver(values)
    driver.open()
    bridge = StageBridge(driver, values)
    try:
        emulator.rdt.pause(0.5)
        _wait(lambda: bridge.step() is None, 2.0, 'a stale force')
        assert bridge.counters['stale_samples'] >= 1
        with pytest.raises(StaleForce, match='netft.max_age = 100 ms'):
            driver.read_sample()
        _wait(lambda: bridge.step() is not None, 2.0, 'the stream to resume')
    finally:
        bridge.shutdown()


def test_sim_driver_is_loaded_by_import_path_and_runs_in_real_time():
    values = params.validate(params.NODE_BRIDGE, dict(params.defaults(params.NODE_BRIDGE),
                                                      driver='sim'))
    driver = make_driver(values)
    before = time.monotonic()
    limits = driver.open()
    opened = time.monotonic()
    assert (limits.voltage_min, limits.voltage_max) == (-20.0, 120.0)
    assert driver.write_voltage(500.0) == 120.0
    first = driver.read_sample()
    time.sleep(0.2)
    read_from = time.monotonic()
    later = driver.read_sample()  # integrates the plant up to a time inside [read_from, now]
    # the plant started inside open(); wall time it could not keep up with is dropped, counted
    simulated = driver.plant.plant.time + driver.plant.lag_dropped
    now = time.monotonic()
    assert later.position > first.position
    assert math.isnan(later.velocity)  # the default sensors measure no velocity
    assert read_from - opened - 1e-4 - 1e-9 <= simulated <= now - before + 1e-9
    driver.close()
