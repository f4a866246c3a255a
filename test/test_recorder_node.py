# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder node's runs end to end: a fake 1 kHz controller, `recorder_node` as a subprocess.

Per-run and continuous files bit for bit, a real controller's traffic byte for byte, samples
that overtake their plan, a plan delivered after its end. Stops, kills and a full disk:
test_recorder_node_stops.py; parameters and the command line: test_recorder_node_parameters.py.
"""
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from nav_msgs.msg import Path as PathMsg
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from primary_controller.review.run_file import DESCRIPTION, JOINT_STATES
from test_recorder_support import (
    as_ros, bag_dirs, bits, by_topic, check_run_samples, env, FakeController, joint_slice,
    PERIOD_NS, read_mcap, RECORDER, Recorder, URDF, wait_until,
)

from primary_controller.recording.lanes import bag_name


def test_per_run_bags_hold_each_run_bit_exact(node, tmp_path):
    fc = FakeController(node)
    fc.publish_description(URDF)
    old_plan = fc.publish_plan(fc.now_ns() - 5 * 10**9, 100)   # latched, long over
    rec = Recorder(tmp_path, 'max_unflushed_s:=0.2', 'run_tail_s:=0.3')
    try:
        fc.wait_subscribed()
        fc.start()
        fc.publish_diagnostics()
        rec.wait_for_line('already over; not a new run')
        assert bag_dirs(tmp_path) == []     # the stale latched plan is not a run
        fc.wait_published(500)              # and a pre-roll's worth of stream before the plan
        runs = []
        for n in (1500, 300):
            t_start = fc.now_ns() + 300_000_000
            runs.append((t_start, n, fc.publish_plan(t_start, n)))
            fc.schedule_run(t_start, n)
            rec.wait_for_line('closed run file', timeout=10, count=len(runs))
        closed = [re.search(r'closed run file (\S+) \((\d+) messages\)', line).groups()
                  for line in rec.wait_for_line('closed run file', count=2)]
        paths = receive_closed_files(node, 2)
        fc.stop()
    finally:
        code = rec.stop()
    assert code == 0
    dirs = bag_dirs(tmp_path)
    assert [d.name for d in dirs] == [bag_name('run', t) for t, _, _ in runs]
    assert paths == [str(d / f'{d.name}_0.mcap') for d in dirs] == [p for p, _ in closed]
    for (t_start, n, plan), bag, (path, count) in zip(runs, dirs, closed):
        header, summary, items, metadata = read_mcap(path)
        assert header.profile == 'ros2' and summary.statistics.message_count == int(count)
        topics = by_topic(items)
        assert [d.data for _, d in topics['/primary_controller/robot_description']] == [URDF]
        assert [as_ros(m.data, PathMsg) for m, _ in
                topics['/primary_controller/planned_path']] == [plan]
        assert old_plan != plan
        check_run_samples(items, t_start, n)
        start, count_js = joint_slice(fc, items)
        assert count_js >= n + 250             # acceptance (300 ms before t_start) to tail
        assert len(topics['/primary_controller/dynamics']) >= count_js - 5
        for topic, entries in topics.items():
            assert [m.sequence for m, _ in entries] == list(range(1, len(entries) + 1)), topic
        channels = {c.topic: c for c in summary.channels.values()}
        qos = yaml.safe_load(channels[DESCRIPTION].metadata['offered_qos_profiles'])
        assert qos[0]['durability'] == 'transient_local' and qos[0]['reliability'] == 'reliable'
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        assert meta['message_count'] == int(count) and meta['relative_file_paths'] == [
            Path(path).name]
        with AnyReader([bag]) as reader:
            js = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                  if c.topic == '/primary_controller/joint_states']
        assert len(js) == count_js
        window = fc.published[start:start + count_js]
        assert [bits(m.effort) for m in js] == [bits(p[1].effort) for p in window]


def receive_closed_files(node, count, timeout=5.0):
    """Paths on /mcap_recorder/closed_files (transient local: history included)."""
    got = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    sub = node.create_subscription(String, '/mcap_recorder/closed_files',
                                   lambda msg: got.append(msg.data), qos)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout
    while len(got) < count and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    executor.remove_node(node)
    node.destroy_subscription(sub)
    return got


def test_continuous_records_everything_and_stops_cleanly_on_sigterm(node, context, tmp_path):
    fc = FakeController(node)
    fc.publish_description(URDF)
    tap = rclpy.create_node('recorder_test_tap', context=context)
    wire = []     # the CDR bytes exactly as delivered to a second subscriber
    tap.create_subscription(JointState, '/primary_controller/joint_states', wire.append,
                            QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE),
                            raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(tap)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    rec = Recorder(tmp_path, 'split:=continuous', 'compression:=lz4')
    pubs = []
    try:
        fc.wait_subscribed()
        for name in ('/primary_controller/late', '/primary_controller/deep/x', '/other'):
            pubs.append(node.create_publisher(String, name, 10))
        rec.wait_for_line('subscribed to /primary_controller/late')
        wait_until(lambda: pubs[0].get_subscription_count() > 0
                   and fc.joint_pub.get_subscription_count() > 1)
        for k in range(5):
            for pub in pubs:
                pub.publish(String(data=f'late {k}'))
        fc.start()
        fc.wait_published(1000)
        fc.stop()
        wait_until(lambda: len(wire) == len(fc.published))
        fc.wait_acked()                  # the recorder's reader has every sample too
        for pub in pubs:
            assert pub.wait_for_all_acked(Duration(seconds=10.0))
        code = rec.stop(signal.SIGTERM)
    finally:
        rec.kill()
        executor.shutdown()
        spinner.join(5)
        tap.destroy_node()
        for pub in pubs:
            node.destroy_publisher(pub)
    assert code == 0
    (bag,) = bag_dirs(tmp_path)
    assert bag.name.startswith('session_')
    header, summary, items, metadata = read_mcap(bag / f'{bag.name}_0.mcap')
    topics = by_topic(items)
    assert len(topics[JOINT_STATES]) == len(fc.published) > 500   # nothing lost
    assert joint_slice(fc, items) == (0, len(fc.published))
    assert [m.data for m, _ in topics[JOINT_STATES]] == wire       # raw bytes, untouched
    assert len(topics['/primary_controller/dynamics']) == len(fc.published)
    assert [d.data for _, d in topics['/primary_controller/late']] == [
        f'late {k}' for k in range(5)]
    assert '/other' not in topics and '/primary_controller/deep/x' not in topics
    assert {c.compression for c in summary.chunk_indexes} == {'lz4'}
    assert [m.name for m in metadata] == ['rosbag2']
    assert (bag / 'metadata.yaml').exists()


def test_real_controller_traffic_is_recorded_byte_for_byte(node, tmp_path):
    pytest.importorskip('primary_controller.ros.controller_node')
    received = []
    node.create_subscription(JointState, '/primary_controller/joint_states', received.append,
                             QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE),
                             raw=True)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    controller = subprocess.Popen([str(RECORDER.with_name('controller_node'))], env=env(),
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rec = None
    try:
        deadline = time.monotonic() + 15.0   # our subscriber first: it sees all the recorder sees
        while not received and time.monotonic() < deadline:
            spin_for(executor, 0.05)
        assert received, 'controller_node published no joint states'
        rec = Recorder(tmp_path, 'split:=continuous')
        for topic in (JOINT_STATES, DESCRIPTION, '/primary_controller/dynamics',
                      '/diagnostics'):
            rec.wait_for_line(f'subscribed to {topic} ', timeout=30)
        spin_for(executor, 3.0)           # the recorder records the live stream for 3 s
        code = rec.stop()
        (bag,) = bag_dirs(tmp_path)
        header, summary, items, metadata = read_mcap(bag / f'{bag.name}_0.mcap')
        recorded = [m.data for _, c, m, _ in items if c.topic == JOINT_STATES]
        assert len(recorded) > 1000
        deadline = time.monotonic() + 15.0   # our own subscriber may lag: let it catch up
        while recorded[-1] not in received[-2000:] and time.monotonic() < deadline:
            spin_for(executor, 0.2)
    finally:
        if rec is not None:
            rec.kill()
        controller.send_signal(signal.SIGINT)
        try:
            controller.wait(10)
        except subprocess.TimeoutExpired:
            controller.kill()
        executor.remove_node(node)
    assert code == 0
    start = received.index(recorded[0])
    assert received[start:start + len(recorded)] == recorded   # every message, same bytes
    topics = {c.topic for c in summary.channels.values()}
    assert {DESCRIPTION, '/primary_controller/dynamics', '/diagnostics'} <= topics


def spin_for(executor, seconds):
    """Spin an executor for a while."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)


@pytest.mark.parametrize('pre_roll', ['0.5', '0.0'])
def test_samples_that_overtake_the_plan_are_kept_by_the_pre_roll(node, tmp_path, pre_roll):
    """
    The stream may start before the plan message arrives.

    Pre_roll_s keeps those samples (with pre_roll_s = late_plan_s = 0 they are lost, which shows
    the check can fail; late_plan_s alone keeps them from t_start on).
    """
    fc = FakeController(node)
    fc.publish_description(URDF)
    rec = Recorder(tmp_path, 'run_tail_s:=0.2', f'pre_roll_s:={pre_roll}',
                   f'late_plan_s:={pre_roll}')
    try:
        fc.wait_subscribed()
        fc.start()
        t_start, n = fc.now_ns() + 50_000_000, 600
        fc.schedule_run(t_start, n)
        wait_until(lambda: fc.now_ns() >= t_start + 200_000_000, 10.0)   # ~200 samples due
        fc.publish_plan(t_start, n)
        (line,) = rec.wait_for_line('closed run file', timeout=10)
        path = re.search(r'closed run file (\S+) ', line).group(1)
        fc.stop()
    finally:
        assert rec.stop() == 0
    _, _, items, _ = read_mcap(path)
    stamps = [d.header.stamp.sec * 10**9 + d.header.stamp.nanosec
              for _, c, _, d in items if c.topic == '/primary_controller/joint_states']
    in_run = [s for s in stamps if t_start <= s <= t_start + (n - 1) * PERIOD_NS]
    if pre_roll == '0.0':
        assert len(in_run) < n - 100
    else:
        check_run_samples(items, t_start, n)


@pytest.mark.parametrize('split, late_plan_s', [
    ('per_run', '10.0'), ('continuous', '10.0'), ('per_run', '0.0')])
def test_a_plan_delivered_after_its_end_still_gets_its_run(node, tmp_path, split, late_plan_s):
    """
    The plan message comes 0.4 s after the run's last sample.

    As a lost packet repeated at the writer's heartbeat does (2.9 s after t_start once in a
    fresh-clone test run). late_plan_s keeps the samples meanwhile: the run is whole, with a
    WARN; per_run writes it into a run file, continuous reports it. With late_plan_s = 0 no run
    is made (the check can fail).
    """
    fc = FakeController(node)
    fc.publish_description(URDF)
    rec = Recorder(tmp_path, f'split:={split}', 'run_tail_s:=0.2', f'late_plan_s:={late_plan_s}')
    try:
        fc.wait_subscribed()
        fc.start()
        t_start, n = fc.now_ns() + 300_000_000, 500
        fc.schedule_run(t_start, n)
        t_end = t_start + (n - 1) * PERIOD_NS
        wait_until(lambda: fc.now_ns() >= t_end + 400_000_000, 10.0)   # 0.4 s after its end
        fc.publish_plan(t_start, n)
        if late_plan_s == '0.0':     # what the recorder says before its stop is in rec.output
            rec.wait_for_line('already over; not a new run', timeout=10)
        elif split == 'per_run':
            (line,) = rec.wait_for_line('closed run file', timeout=10)
            path = re.search(r'closed run file (\S+) ', line).group(1)
        fc.stop()
    finally:
        assert rec.stop() == 0
    if late_plan_s == '0.0':
        assert 'opened run file' not in rec.output and 'run of t_start' not in rec.output
        return
    (warning,) = [line for line in rec.lines if 'delivered late' in line]
    assert '[WARN]' in warning and 'after its end (delivered late): its run is' in warning
    if split == 'continuous':
        assert f'run of t_start {t_start}' in rec.output
    assert f'complete: {n} of {n} samples recorded' in rec.output, rec.output
    if split == 'per_run':
        _, _, items, _ = read_mcap(path)
        check_run_samples(items, t_start, n)
