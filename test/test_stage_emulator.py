"""``stage_emulator`` as a process: ready line, scheduled faults, clean exit on signals."""

import re
import signal
import subprocess
import sys
import time

from pipython import GCSDevice
from pipython.pidevice.interfaces.pisocket import PISocket
import pytest


def _start(*args):
    process = subprocess.Popen([sys.executable, '-m', 'piezo_sim.emulator.cli', '--port', '0',
                                '--rdt-port', '0', *args], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    line = process.stdout.readline()
    match = re.match(r'stage_emulator ready: gcs 127\.0\.0\.1:(\d+) rdt 127\.0\.0\.1:(\d+)$',
                     line.strip())
    assert match, (line, process.stderr.read() if process.poll() is not None else '')
    return process, int(match.group(1))


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_emulator_reports_a_scheduled_device_error_and_stops_on_a_signal(signum):
    process, port = _start('--fault', 'error@0.2:10', '--voltage-max', '100')
    sock = PISocket('127.0.0.1', port)
    device = GCSDevice(gateway=sock)
    try:
        assert 'E-727' in device.qIDN()
        assert device.qVMA(1)[1] == 100.0
        deadline = time.monotonic() + 10.0
        while device.qERR() != 10:     # the fault fires 0.2 s after the start
            assert time.monotonic() < deadline, 'the scheduled error never came'
            time.sleep(0.01)
        assert device.qERR() == 0      # read and cleared
    finally:
        sock.unregister_connection_status_changed_callback(device.connection_status_changed)
        process.send_signal(signum)
        assert process.wait(timeout=10.0) == 0


def test_emulator_refuses_an_unknown_fault_with_one_line():
    process = subprocess.run([sys.executable, '-m', 'piezo_sim.emulator.cli', '--port', '0',
                              '--fault', 'melt@1'], capture_output=True, text=True,
                             timeout=30.0)
    assert process.returncode == 2
    assert process.stderr.strip().count('\n') == 0 and "'melt@1'" in process.stderr
