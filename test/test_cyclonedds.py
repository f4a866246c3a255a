# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The Cyclone DDS route (issue 26, item 2): the package unchanged under rmw_cyclonedds_cpp.

The nodes run as processes in the kit's environment (`review.middleware.environment`: its
env.sh, which preloads rmw_cyclonedds_cpp over the wheels' Fast DDS): controller_node (and its
stream process), recorder_node and plant_node; plan_trajectory sends the paper's request over
the controller's service; the recorder closes the run file, complete; compare_run passes it,
the plant's state recorded. Each process is shown to run Cyclone DDS from its memory map (Cyclone's
libddsc, no Fast DDS shared-memory segment). Skipped, in one line, without the kit or its
Debian libraries (`make test-cyclonedds` installs them). The recorder's receive-time estimate
(`recorder_node.TopicTake`) is checked here too, without DDS.

Under the take-time stamps of rmw_cyclonedds_cpp the recorder before TopicTake closed the run
file with none of the run's samples ('incomplete: no sample of the run recorded (the stream
stopped)'): this test then fails at the 'complete' line.
"""
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from primary_controller.review import middleware
from primary_controller.ros.recorder_node import SEQUENCE_UNSUPPORTED, TopicTake

pytestmark = pytest.mark.cyclonedds

BIN = Path(sys.executable).parent
REQUEST = ['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1.15']
NODES = ('controller_node', 'recorder_node', 'plant_node')
TIMEOUT_S = 90.0   # a step's bound (start-up on a loaded 2-core machine took 20-50 s)


class _Topic:
    name = '/primary_controller/joint_states'


def test_receive_times_without_reception_stamps_are_the_send_times():
    """Take-time stamps (Cyclone): the send time, not before the subscription, not after."""
    take, topic = TopicTake(True), _Topic()
    take.subscribed(topic, 500)
    # A backlog: sent at 1000, taken at 9000 -> received at 1000 (not at the take).
    assert take.received(topic, {'received_timestamp': 9000, 'source_timestamp': 1000}) == 1000
    # A latched message sent before the subscription existed: received once subscribed.
    assert take.received(topic, {'received_timestamp': 9000, 'source_timestamp': 10}) == 500
    # Never after the take (the sender's clock ahead).
    assert take.received(topic, {'received_timestamp': 9000, 'source_timestamp': 9500}) == 9000
    # An rmw with reception stamps (Fast DDS): as given.
    assert TopicTake(False).received(topic, {'received_timestamp': 9000,
                                             'source_timestamp': 1000}) == 9000
    assert SEQUENCE_UNSUPPORTED == 0xFFFFFFFFFFFFFFFF


@pytest.fixture(scope='module')
def cyclone_env():
    """Return the kit's environment (this session's domain, localhost), or skip in one line."""
    reason = middleware.unavailable()
    if reason:
        pytest.skip(reason)
    return middleware.environment('cyclonedds')


def _wait_log(path, pattern, procs, timeout=TIMEOUT_S):
    """Return the first match of pattern in the log at path; fail if a node exits or time out."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = re.search(pattern, path.read_text(encoding='utf-8'))
        if found:
            return found
        for name, (proc, _) in procs.items():
            assert proc.poll() is None, f'{name} exited with {proc.returncode}: see its log'
        time.sleep(0.1)
    raise AssertionError(f'{pattern!r} not in {path} within {timeout:g} s:\n'
                         + path.read_text(encoding='utf-8')[-2000:])


def _pids(pid):
    """Return pid and its descendants (the controller's stream process)."""
    out = [pid]
    for task in Path(f'/proc/{pid}/task').glob('*'):
        try:
            children = (task / 'children').read_text().split()
        except OSError:
            continue
        for child in children:
            out += _pids(int(child))
    return out


def _start(name, args, env, logs):
    log = open(logs / f'{name}.log', 'w', encoding='utf-8')
    return subprocess.Popen([str(BIN / name), *args], env=env, stdout=log,
                            stderr=subprocess.STDOUT), log


def _stop(procs):
    codes = {}
    for name, (proc, log) in procs.items():
        if proc.poll() is None:
            proc.send_signal(2)
        try:
            codes[name] = proc.wait(20.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            codes[name] = proc.wait()
        log.close()
    return codes


@pytest.mark.timeout(300)
def test_the_paper_run_under_cyclonedds(cyclone_env, tmp_path):
    """Stream, plan service, recorder, plant and compare_run, all under rmw_cyclonedds_cpp."""
    runs = tmp_path / 'runs'
    args = {'controller_node': [],
            # The file stays open 5 s after t_end: samples a starved recorder takes late count.
            'recorder_node': ['--ros-args', '-p', f'output_dir:={runs}', '-p', 'run_tail_s:=5.0'],
            # One Euler step a sample: the route is under test here, not the integration.
            'plant_node': ['--ros-args', '-p', 'substeps:=1', '-p', 'integrator:=Euler']}
    procs = {name: _start(name, args[name], cyclone_env, tmp_path) for name in NODES}
    recorder_log = tmp_path / 'recorder_node.log'
    try:
        # The recorder subscribes once a publisher exists: the stream and the plant are up.
        for topic in ('/primary_controller/joint_states', '/plant/joint_states',
                      '/plant/tip_pose'):
            _wait_log(recorder_log, f'subscribed to {topic} ', procs)
        plan = subprocess.run([str(BIN / 'plan_trajectory'), *REQUEST, '--timeout', '60'],
                              env=cyclone_env, capture_output=True, text=True,
                              timeout=TIMEOUT_S)
        assert plan.returncode == 0, plan.stdout + plan.stderr
        assert 'accepted: 1151 samples' in plan.stdout
        closed = _wait_log(recorder_log, r'closed run file (\S+\.mcap)', procs)
        _wait_log(recorder_log, r'\.mcap complete: 1151 of 1151 samples recorded', procs)
        on = {name: {p: middleware.mapped(p) for p in _pids(proc.pid)}
              for name, (proc, _) in procs.items()}
    finally:
        codes = _stop(procs)
    assert codes == {name: 0 for name in NODES}
    assert len(on['controller_node']) >= 2, on    # the controller and its stream process
    assert all(m == 'cyclonedds' for pids in on.values() for m in pids.values()), on
    compare = subprocess.run([str(BIN / 'compare_run'), closed.group(1)], capture_output=True,
                             text=True, timeout=120)
    assert compare.returncode == 0, compare.stdout + compare.stderr
    assert '1151 of 1151 samples recorded, 0 missing' in compare.stdout
    # The plant's state went out over Cyclone and was recorded (its tracking of the run is
    # compare_run's when its samples of the run came in time: not asserted, a loaded machine
    # holds the plant back for seconds).
    metadata = yaml.safe_load((Path(closed.group(1)).parent / 'metadata.yaml').read_text())
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in metadata['rosbag2_bagfile_information']['topics_with_message_count']}
    assert counts.get('/plant/joint_states', 0) > 0, counts
