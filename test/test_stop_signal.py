"""
The stop request of the nodes is signal-safe: a signal handler may interrupt another anywhere.

A double Ctrl-C runs the SIGINT handler (``stop_spin``) while the first run of it is still
inside. Python runs a handler between two bytecodes of the main thread, so the oracle is a
trace function that calls ``stop_spin`` again at each line the first call executes, in turn
(the first call at line 1, the next run at line 2, ...). A handler that takes a lock (a
``threading.Event``) deadlocks at the line that holds it; the run is a child process with a
timeout, so the deadlock shows as a failure rather than a hung suite.
"""

import subprocess
import sys

import pytest

pytest.importorskip('rclpy')

pytestmark = pytest.mark.ros

CHILD = r'''
import sys
from piezo_force_control.nodes.process import spin

def lines_of_one_call():
    count = 0
    def tracer(frame, event, arg):
        nonlocal count
        if event == 'line':
            count += 1
        return tracer
    sys.settrace(tracer)
    spin.stop_spin()
    sys.settrace(None)
    return count

total = lines_of_one_call()
for where in range(1, total + 1):
    seen = 0
    def tracer(frame, event, arg, where=where):
        global seen
        if event == 'line':
            seen += 1
            if seen == where:
                sys.settrace(None)
                spin.stop_spin()  # the second signal's handler, nested at this line
                return None
        return tracer
    sys.settrace(tracer)
    spin.stop_spin()
    sys.settrace(None)
print('nested at', total, 'lines')
'''


def test_stop_spin_nested_inside_itself_at_every_line_returns():
    done = subprocess.run([sys.executable, '-c', CHILD], capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 0, done.stderr
    assert 'nested at' in done.stdout
