# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder in a namespace and with several robots (issue 13, item 3).

`recorder_node` as a subprocess, fake 1 kHz controllers in /left and /right:

- `-r __ns:=/left` with the defaults records the robot of /left (relative defaults), and only it;
- `namespaces: [left, right]`, per_run: each robot's runs in files of its own (output_dir/left,
  output_dir/right), two runs at once both complete;
- continuous: one bag holds both robots, the runs followed per namespace; compare_run then asks
  for --namespace;
- bad namespaces and a plan topic the robots would share: one line, exit code 2.
"""
import re
import subprocess

import pytest
import yaml
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from test_recorder_support import (
    PERIOD_NS, RECORDER, FakeController, Recorder, bits, env, read_mcap, sample_values,
)

from primary_controller.review import compare_run
from primary_controller.recording.lanes import bag_name
from primary_controller.control import recorder_config
from primary_controller.ros.messages import stamp_ns
from primary_controller.review.run_file import DESCRIPTION, JOINT_STATES

URDF = '<robot name="fake"><link name="base_link"/></robot>'
PREFIX = 'primary_controller.'
ROBOT_TOPICS = (JOINT_STATES, DESCRIPTION, '/primary_controller/dynamics',
                '/primary_controller/planned_path', '/primary_controller/model_parameters')


def stamp_of(msg):
    return stamp_ns(msg.header.stamp)


def check_run(items, topic, t_start, n):
    """Assert the n samples of a run are on topic once each, stamped on the grid, bit for bit."""
    run = [deserialize_message(m.data, JointState) for _, c, m, _ in items if c.topic == topic]
    run = [msg for msg in run if t_start <= stamp_of(msg) <= t_start + (n - 1) * PERIOD_NS]
    assert [stamp_of(msg) for msg in run] == [t_start + k * PERIOD_NS for k in range(n)]
    for k, msg in enumerate(run):
        position, velocity, effort = sample_values(k)
        assert (bits(msg.position), bits(msg.velocity), bits(msg.effort)) == (
            bits(position), bits(velocity), bits(effort))


def custom_data(bag):
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return meta['custom_data']


def channels(path):
    _, summary, items, _ = read_mcap(path)
    return {c.topic for c in summary.channels.values()}, items


def start_runs(fcs, sizes, lead_ns=300_000_000, stagger_ns=150_000_000):
    """Publish a plan on each fake controller (overlapping runs); return their t_start."""
    starts = []
    for i, (fc, n) in enumerate(zip(fcs, sizes)):
        t_start = fc.now_ns() + lead_ns + i * stagger_ns
        fc.publish_plan(t_start, n)
        fc.schedule_run(t_start, n)
        starts.append(t_start)
    return starts


def test_a_namespaced_recorder_records_its_robot_with_the_defaults(node, tmp_path):
    """
    `recorder_node -r __ns:=/left`: the defaults resolve in /left; the root robot is not recorded.

    The bag is in output_dir as in the root namespace, and its metadata as before.
    """
    left = FakeController(node, '/left')
    root = FakeController(node)          # latched topics of a robot in the root: not recorded
    left.publish_description(URDF)
    root.publish_description('<robot name="root"/>')
    rec = Recorder(tmp_path, 'run_tail_s:=0.2', ros_args=['-r', '__ns:=/left'])
    try:
        left.wait_subscribed()
        left.start()
        left.publish_diagnostics()
        (t_start,) = start_runs([left], [400])
        (line,) = rec.wait_for_line('closed run file', timeout=15)
        left.stop()
    finally:
        assert rec.stop() == 0, rec.output
    assert root.urdf_pub.get_subscription_count() == 0
    path = re.search(r'closed run file (\S+) ', line).group(1)
    (bag,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    assert bag.name == bag_name('run', t_start) and path.startswith(str(bag))
    topics, items = channels(path)
    assert topics == {'/left' + t for t in ROBOT_TOPICS} | {'/diagnostics'}
    check_run(items, '/left/primary_controller/joint_states', t_start, 400)
    data = custom_data(bag)
    assert data[PREFIX + 'run'] == 'complete' and data[PREFIX + 'samples_expected'] == '400'
    assert PREFIX + 'namespace' not in data           # one robot: the metadata as before
    assert 'Traceback' not in rec.output


def test_two_robots_per_run_get_files_of_their_own(node, tmp_path):
    """
    With namespaces [left, /right], per_run: two runs at once, each complete in its directory.

    Each file holds its robot's topics and the shared /diagnostics, never the other robot's.
    """
    fcs = [FakeController(node, '/left'), FakeController(node, '/right')]
    for fc in fcs:
        fc.publish_description(URDF)
    rec = Recorder(tmp_path, 'run_tail_s:=0.2', 'namespaces:=[left, /right]')
    try:
        for fc in fcs:
            fc.wait_subscribed()
            fc.start()
        fcs[0].publish_diagnostics()
        starts = start_runs(fcs, [900, 500])   # right starts 150 ms after left, ends before it
        lines = rec.wait_for_line('closed run file', timeout=20, count=2)
        for fc in fcs:
            fc.stop()
    finally:
        assert rec.stop() == 0, rec.output
    paths = {re.search(r'closed run file (\S+) ', line).group(1) for line in lines}
    for name, fc, t_start, n in zip(('left', 'right'), fcs, starts, (900, 500)):
        (bag,) = [p for p in (tmp_path / name).iterdir() if p.is_dir()]
        assert bag.name == bag_name('run', t_start)
        path = str(bag / f'{bag.name}_0.mcap')
        assert path in paths
        topics, items = channels(path)
        assert topics == {f'/{name}' + t for t in ROBOT_TOPICS} | {'/diagnostics'}
        check_run(items, f'/{name}/primary_controller/joint_states', t_start, n)
        data = custom_data(bag)
        assert data[PREFIX + 'namespace'] == f'/{name}'
        assert data[PREFIX + 'run'] == 'complete', data
        assert data[PREFIX + 'samples_recorded'] == str(n)
        assert f'/{name}: run file {path} complete: {n} of {n} samples recorded' in rec.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ['left', 'right']


def test_two_robots_continuous_share_one_bag_and_compare_run_asks_which(
        node, tmp_path, capsys):
    """Continuous: one bag, the runs followed per namespace; compare_run needs --namespace."""
    fcs = [FakeController(node, '/left'), FakeController(node, '/right')]
    for fc in fcs:
        fc.publish_description(URDF)
    rec = Recorder(tmp_path, 'run_tail_s:=0.2', 'split:=continuous',
                   'namespaces:=[/left, /right]')
    try:
        for fc in fcs:
            fc.wait_subscribed()
            fc.start()
        starts = start_runs(fcs, [700, 400])
        rec.wait_for_line('/left: run of t_start', timeout=20)
        rec.wait_for_line('/right: run of t_start', timeout=20)
        for fc in fcs:
            fc.stop()
    finally:
        assert rec.stop() == 0, rec.output
    (bag,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    path = bag / f'{bag.name}_0.mcap'
    topics, items = channels(path)
    assert topics == {ns + t for ns in ('/left', '/right') for t in ROBOT_TOPICS} | {
        '/diagnostics'}
    for ns, t_start, n in zip(('/left', '/right'), starts, (700, 400)):
        check_run(items, f'{ns}/primary_controller/joint_states', t_start, n)
        assert f'{ns}: run of t_start {t_start} in {path} complete: {n} of {n} samples ' \
               'recorded' in rec.output
    data = custom_data(bag)
    assert (data[PREFIX + 'runs'], data[PREFIX + 'runs_incomplete']) == ('2', '0')
    assert data[PREFIX + 'namespaces'] == '/left, /right'
    capsys.readouterr()
    assert compare_run.main([str(path)]) == compare_run.EXIT_UNREADABLE == 2
    out, err = capsys.readouterr()
    assert out == '' and err.splitlines() == [
        f'compare_run: {path} holds 2 robots, namespaces /left, /right: choose one with '
        '--namespace']
    assert compare_run.main([str(path), '--namespace', 'middle']) == 2
    assert capsys.readouterr().err.strip().endswith(
        'no robot in namespace /middle (the file holds namespaces /left, /right)')


@pytest.mark.parametrize('params, words', [
    (['namespaces:=[left, le-ft]'], ("namespaces=['left', 'le-ft']", "'le-ft' is not a")),
    (['namespaces:=[left, /left/]'], ('namespaces=', 'a namespace twice')),
    (['namespaces:=left'], ("namespaces='left'", 'expected a list of strings')),
    (['namespaces:=[left, right]', 'plan_topic:=/primary_controller/planned_path'],
     ("plan_topic='/primary_controller/planned_path'", 'give a relative name')),
])
def test_bad_namespaces_give_one_line_and_exit_2(tmp_path, params, words):
    args = [str(RECORDER), '--ros-args', '-p', f'output_dir:={tmp_path}']
    for param in params:
        args += ['-p', param]
    done = subprocess.run(args, env=env(), capture_output=True, text=True, timeout=30)
    lines = [line for line in (done.stdout + done.stderr).splitlines() if line.strip()]
    assert done.returncode == 2 and len(lines) == 1, lines
    assert all(w in lines[0] for w in words) and 'Traceback' not in lines[0], lines


def test_namespace_names():
    assert recorder_config.resolve_namespace('left', '/') == '/left'
    assert recorder_config.resolve_namespace('left/', '/fleet') == '/fleet/left'
    assert recorder_config.resolve_namespace('/right/', '/fleet') == '/right'
    assert recorder_config.resolve_namespace('/', '/fleet') == '/'
    for good in ('/', 'left', '/left', '/a/b_2', '_x/'):
        assert recorder_config.NAMESPACE.fullmatch(good), good
    for bad in ('', '//', 'a//b', '2a', 'le-ft', '~/x', 'a b'):
        assert not recorder_config.NAMESPACE.fullmatch(bad), bad
