# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""Test-session set-up: DDS stays on this machine, in a domain of its own, before rclpy starts."""
import os
import sys
from pathlib import Path

# Discovery on localhost only (Fast DDS multicasts on every interface otherwise), and a domain id
# chosen per pytest session so that concurrent sessions on one machine do not see each other:
# 10-99 from the session's pid (or PC_TEST_DOMAIN_ID), and for pytest-xdist's worker gwK (make
# test runs two) that + 110 K modulo 233, so that the workers do not see each other either.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
_WORKER = os.environ.get('PYTEST_XDIST_WORKER', '')     # gw0, gw1, ... under pytest-xdist
_SESSION = int(os.environ.get('PC_TEST_DOMAIN_ID')
               or (os.getppid() if _WORKER else os.getpid()) % 90 + 10)
os.environ['ROS_DOMAIN_ID'] = str((_SESSION + 110 * (int(_WORKER[2:]) if _WORKER else 0)) % 233)
os.environ.pop('ROS_STATIC_PEERS', None)

# ament_index look-ups (installed message definitions, our share directory) need the venv prefix.
_prefix = sys.prefix
_paths = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
if _prefix not in _paths:
    os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join([_prefix] + _paths)

REPO = Path(__file__).resolve().parents[1]


import pytest  # noqa: E402
from primary_controller.ros.fastdds_shm import remove_stale_fastdds_segments  # noqa: E402


def pytest_sessionstart(session):
    """
    Remove what killed DDS processes of earlier sessions left in /dev/shm (ros.fastdds_shm).

    And build matplotlib's font cache now if it is missing (`make setup` builds it), not inside
    the first test that draws a figure (400 s once, in a timed test).
    """
    remove_stale_fastdds_segments()
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.font_manager  # noqa: F401


def pytest_sessionfinish(session, exitstatus):
    """
    End every process this session started and left running, then what they left in /dev/shm.

    A test that times out (pytest-timeout) or fails before its clean-up leaves its nodes running
    (six controller_node of a SIGINT test ran on, each with a SCHED_FIFO stream, for as long as
    the machine was up); each xdist worker ends its own (the controller's descendants are the
    workers themselves: it leaves them be).
    """
    xdist_controller = (not hasattr(session.config, 'workerinput')
                        and session.config.getoption('dist', 'no') != 'no')
    if not xdist_controller:
        _end_descendants()
    remove_stale_fastdds_segments()


def _descendants(pid):
    """Return the pids of every living descendant of pid (from /proc/*/stat), deepest last."""
    children = {}
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def _end_descendants():
    import signal
    for pid in _descendants(os.getpid()):
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


@pytest.fixture(scope='module')
def context():
    """Return an rclpy context of the test module's own, shut down after its last test."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def harness():
    """Return a `ros_harness.Harness` (a context of its own), closed after the test."""
    from ros_harness import Harness
    h = Harness()
    yield h
    h.close()


@pytest.fixture
def node(request, context):
    """Return a node of the test, named after its module (test_a -> a_test)."""
    import rclpy
    name = request.module.__name__.rsplit('.', 1)[-1].removeprefix('test_') + '_test'
    test_node = rclpy.create_node(name, context=context)
    yield test_node
    test_node.destroy_node()


@pytest.fixture(scope='session')
def demo_run_dir(tmp_path_factory):
    """
    Run the demo end to end, once per session.

    Both nodes as processes, the plan_trajectory client, the recorder's run file and compare_run.
    Returns (output dir, run .mcap file).
    """
    from primary_controller.review import demo_run
    out = tmp_path_factory.mktemp('demo')
    assert demo_run.run_demo(out, timeout=60.0) == 0
    (mcap_file,) = sorted((out / 'runs').glob('*/*.mcap'))
    return out, mcap_file


@pytest.fixture
def cores_to_itself(tmp_path_factory):
    """
    Hold the session's lock of the CPU-heavy tests: no two of them share the 2 cores.

    The 300 s check (its 300 001-pose answer) beside the plant tracking test left the plant
    (~30 % of a core at 1 kHz) 11 s behind the stream in a fresh-clone run; each worker of
    pytest-xdist waits here for the other's heavy test to end (a file lock in the session's
    temporary root, which the workers share).
    """
    import fcntl
    root = tmp_path_factory.getbasetemp()
    if _WORKER:
        root = root.parent
    with open(root / 'cores_to_itself.lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield
