# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The suite's own guards: a hung test fails alone with its stacks; a hang holding the GIL ends it.

Run as pytest sessions of their own on two tiny test files, with setup.cfg's settings and short
limits: a test stuck in Python (a wait that never ends) fails with "Timeout" and the stacks of
every thread, and the next test still runs; a test stuck in C with the GIL held (two locks of
one mutex from a ctypes.PyDLL call: what the Fast DDS 2.14 event/receive deadlock does inside
rclpy, eProsima/Fast-DDS#6502) cannot be interrupted, so faulthandler dumps the stacks and ends
the session well before CI's limit.
"""
import configparser
import re
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STUCK_IN_PYTHON = """
import threading


def executor_thread(event):
    event.wait()


def test_stuck():
    event = threading.Event()
    threading.Thread(target=executor_thread, args=(event,), daemon=True).start()
    event.wait()


def test_next():
    pass
"""
STUCK_IN_C = """
import ctypes


def test_deadlock():
    libc = ctypes.PyDLL(None)        # a call that keeps the GIL, as rclpy's C calls do
    mutex = ctypes.create_string_buffer(64)
    libc.pthread_mutex_init(mutex, None)
    libc.pthread_mutex_lock(mutex)
    libc.pthread_mutex_lock(mutex)   # never returns; SIGALRM cannot interrupt it
"""


def settings():
    """Return the [tool:pytest] section of setup.cfg."""
    parser = configparser.ConfigParser()
    parser.read(REPO / 'setup.cfg')
    return parser['tool:pytest']


def run_session(tmp_path, source, timeout, hard):
    (tmp_path / 'test_case.py').write_text(source)
    started = time.monotonic()
    out = subprocess.run(
        [sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider', '-c',
         str(REPO / 'setup.cfg'), '--rootdir', str(tmp_path), '-o', f'timeout={timeout}',
         '-o', f'faulthandler_timeout={hard}', str(tmp_path / 'test_case.py')],
        capture_output=True, text=True, timeout=60, cwd=tmp_path)
    return out, time.monotonic() - started


def test_the_suite_has_both_limits_and_the_hard_one_is_the_longer():
    section = settings()
    timeout, hard = float(section['timeout']), float(section['faulthandler_timeout'])
    assert 0 < timeout < hard and section['faulthandler_exit_on_timeout'] == 'true'
    marks = [float(m) for path in Path(__file__).parent.glob('test_*.py')
             for m in re.findall(r'mark\.timeout\(([0-9.]+)', path.read_text())]
    assert all(m < hard for m in marks), (marks, hard)


def test_a_test_stuck_in_python_fails_alone_with_its_stacks(tmp_path):
    out, _ = run_session(tmp_path, STUCK_IN_PYTHON, 1, 30)
    assert out.returncode == 1, out.stdout + out.stderr
    assert 'Timeout (>1.0s) from pytest-timeout' in out.stdout, out.stdout
    assert 'test_case.py:12' in out.stdout                 # where the test is stuck
    assert 'in executor_thread' in out.stdout              # and the other threads' stacks
    assert '1 failed, 1 passed' in out.stdout, out.stdout  # and the suite went on


def test_a_test_stuck_in_c_with_the_gil_ends_the_session_with_its_stacks(tmp_path):
    out, took = run_session(tmp_path, STUCK_IN_C, 1, 3)
    assert out.returncode != 0
    assert 'Timeout (0:00:03)!' in out.stderr, out.stderr   # faulthandler's dump
    assert 'in test_deadlock' in out.stderr
    assert took < 30.0, took
