"""The recorder node end to end: a fake 1 kHz controller, `recorder_node` as a subprocess."""
import re
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from nav_msgs.msg import Path as PathMsg
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from param_files import assert_config_mirrors
from primary_controller.review.run_file import DESCRIPTION, JOINT_STATES
from test_recorder_support import (
    PERIOD_NS, RECORDER, RECOVER, FakeController, Recorder, bits, env, read_mcap, sample_values,
)

from primary_controller.recording.lanes import bag_name
from primary_controller.control import recorder_config

URDF = '<robot name="fake"><link name="base_link"/></robot>'


def bag_dirs(path):
    return sorted(p for p in Path(path).iterdir() if p.is_dir())


def as_ros(data, cls):
    """Return the rclpy message of CDR bytes."""
    return deserialize_message(data, cls)


def joint_key(msg):
    """Identity of a JointState: stamp, names and the bit patterns of every value."""
    return (msg.header.stamp.sec, msg.header.stamp.nanosec, tuple(msg.name),
            bits(msg.position), bits(msg.velocity), bits(msg.effort))


def joint_slice(fc, items):
    """Index in fc.published of the first recorded joint state; asserts no gap, no duplicate."""
    recorded = [joint_key(as_ros(m.data, JointState)) for _, c, m, _ in items
                if c.topic == '/primary_controller/joint_states']
    assert recorded, 'no joint states recorded'
    published = [joint_key(p[1]) for p in fc.published]
    start = published.index(recorded[0])
    assert recorded == published[start:start + len(recorded)]   # contiguous, bit for bit
    return start, len(recorded)


def check_run_samples(items, t_start, n):
    """Assert the n planned samples are in the file once each, stamped exactly, bit for bit."""
    run = [(m, d) for _, c, m, d in items if c.topic == '/primary_controller/joint_states'
           and t_start <= d.header.stamp.sec * 10**9 + d.header.stamp.nanosec
           <= t_start + (n - 1) * PERIOD_NS]
    assert len(run) == n
    for k, (message, decoded) in enumerate(run):
        stamp = decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec
        assert stamp == t_start + k * PERIOD_NS
        position, velocity, effort = sample_values(k)
        assert bits(decoded.position) == bits(position)
        assert bits(decoded.velocity) == bits(velocity)
        assert bits(decoded.effort) == bits(effort)
        assert message.publish_time <= message.log_time
    return run


def by_topic(items):
    out = {}
    for _, channel, message, decoded in items:
        out.setdefault(channel.topic, []).append((message, decoded))
    return out


def test_per_run_bags_hold_each_run_bit_exact(node, tmp_path):
    fc = FakeController(node)
    fc.publish_description(URDF)
    old_plan = fc.publish_plan(fc.now_ns() - 5 * 10**9, 100)   # latched, long over
    rec = Recorder(tmp_path, 'max_unflushed_s:=0.2', 'run_tail_s:=0.3')
    try:
        fc.wait_subscribed()
        fc.start()
        fc.publish_diagnostics()
        time.sleep(0.5)
        assert bag_dirs(tmp_path) == []     # the stale latched plan is not a run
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
        time.sleep(2.0)
        fc.stop()
        wait_until(lambda: len(wire) == len(fc.published))
        time.sleep(0.2)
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


def wait_until(predicate, timeout=5.0):
    """Poll predicate until true; assert it became true."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, 'condition not reached'
        time.sleep(0.02)


def begin_run(fc, rec, n=5000, lead_ns=200_000_000):
    """Start the fake stream and a run of n samples lead_ns from now; wait for its file."""
    fc.wait_subscribed()
    fc.start()
    t_start = fc.now_ns() + lead_ns
    fc.publish_plan(t_start, n)
    fc.schedule_run(t_start, n)
    rec.wait_for_line('opened run file')
    return t_start


def test_sigint_mid_run_leaves_a_complete_file(node, tmp_path):
    fc = FakeController(node)
    fc.publish_description(URDF)
    rec = Recorder(tmp_path)
    try:
        begin_run(fc, rec)
        time.sleep(1.2)
        code = rec.stop(signal.SIGINT)
        fc.stop()
    finally:
        rec.kill()
    assert code == 0
    (bag,) = bag_dirs(tmp_path)
    header, summary, items, metadata = read_mcap(bag / f'{bag.name}_0.mcap')
    assert summary is not None and summary.chunk_indexes
    start, count = joint_slice(fc, items)
    assert count > 900
    assert 'closed run file' in rec.output
    with AnyReader([bag]) as reader:
        assert sum(1 for c, _, _ in reader.messages() if c.topic == JOINT_STATES) == count


def test_sigkill_then_recover_loses_at_most_the_flush_bound(node, tmp_path):
    bound_s = 0.3
    fc = FakeController(node)
    fc.publish_description(URDF)
    rec = Recorder(tmp_path, f'max_unflushed_s:={bound_s}', 'chunk_size:=268435456')  # by time
    try:
        begin_run(fc, rec)
        time.sleep(1.5)
        kill_wall = time.time_ns()
        rec.proc.kill()
        rec.proc.wait()
        fc.stop()
    finally:
        rec.kill()
    (bag,) = bag_dirs(tmp_path)
    mcap = bag / f'{bag.name}_0.mcap'
    assert not (bag / 'metadata.yaml').exists()
    done = subprocess.run([str(RECOVER), str(mcap)], env=env(), capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 0, done.stderr
    out = bag / f'{bag.name}_0.recovered.mcap'
    assert str(out) in done.stdout
    header, summary, items, metadata = read_mcap(out)
    start, count = joint_slice(fc, items)
    last_wall = fc.published_wall[start + count - 1]
    assert last_wall >= kill_wall - int((bound_s + 0.1) * 1e9), (kill_wall - last_wall) / 1e9
    assert [d.data for _, d in by_topic(items)['/primary_controller/robot_description']] == [URDF]
    with AnyReader([bag]) as reader:   # recover wrote metadata.yaml: the directory is a bag
        assert sum(1 for c, _, _ in reader.messages() if c.topic == JOINT_STATES) == count


def test_bad_parameters_and_unusable_output_dir_give_one_clear_line(tmp_path):
    blocker = tmp_path / 'file.txt'
    blocker.write_text('not a directory')
    cases = [
        (['split:=sometimes'], 2, ('split', 'sometimes')),
        (['compression:=gzip'], 2, ('compression', 'gzip')),
        (['chunk_size:=5'], 2, ('chunk_size', '5')),
        (['max_unflushed_s:=fast'], 2, ('max_unflushed_s', 'fast')),
        ([f'output_dir:={blocker}/runs'], 1, (f'{blocker}/runs',)),
    ]
    procs = []
    for params, _, _ in cases:
        out = tmp_path / 'out' if not params[0].startswith('output_dir') else None
        args = [str(RECORDER), '--ros-args']
        if out is not None:
            args += ['-p', f'output_dir:={out}']
        for param in params:
            args += ['-p', param]
        procs.append(subprocess.Popen(args, env=env(), stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True))
    for proc, (params, code, words) in zip(procs, cases):
        stdout, stderr = proc.communicate(timeout=30)
        assert proc.returncode == code, (params, stdout, stderr)
        lines = [line for line in (stdout + stderr).splitlines() if line.strip()]
        assert len(lines) == 1, lines
        assert 'Traceback' not in lines[0] and all(w in lines[0] for w in words), lines
    assert not (tmp_path / 'out').exists() or not any((tmp_path / 'out').iterdir())


def limit_file_size():
    resource.setrlimit(resource.RLIMIT_FSIZE, (1_000_000, 1_000_000))


def test_full_disk_stops_with_an_error_naming_the_file_and_keeps_earlier_runs(node, tmp_path):
    fc = FakeController(node)
    fc.publish_description(URDF)
    # A 1 MB file-size limit stands in for a full disk: writes fail with EFBIG instead of ENOSPC.
    rec = Recorder(tmp_path, 'compression:=none', 'run_tail_s:=0.1', 'max_unflushed_s:=0.1',
                   preexec_fn=limit_file_size)
    try:
        fc.wait_subscribed()
        fc.start()
        t_start = fc.now_ns() + 100_000_000
        fc.publish_plan(t_start, 100)
        fc.schedule_run(t_start, 100)
        rec.wait_for_line('closed run file')
        t_start = fc.now_ns() + 100_000_000
        fc.publish_plan(t_start, 5000)
        fc.schedule_run(t_start, 5000)
        code = rec.proc.wait(15)
        fc.stop()
    finally:
        rec.kill()
    assert code == 1
    first, second = bag_dirs(tmp_path)
    # Said once (a loaded machine may add loss lines of its own: they are not this error).
    errors = [line for line in rec.lines if 'ERROR' in line and 'cannot write' in line]
    assert len(errors) == 1, rec.output
    (error,) = errors
    assert f'cannot write {second / (second.name + "_0.mcap")}' in error
    assert 'File too large' in error
    header, summary, items, metadata = read_mcap(first / f'{first.name}_0.mcap')
    check_run_samples(items, *_first_run(items))
    assert (first / 'metadata.yaml').exists() and not (second / 'metadata.yaml').exists()


def _first_run(items):
    (plan,) = [d for _, c, _, d in items if c.topic == '/primary_controller/planned_path']
    return plan.header.stamp.sec * 10**9 + plan.header.stamp.nanosec, 100


def test_config_file_mirrors_the_declared_parameters():
    assert_config_mirrors(recorder_config, 'recorder.yaml', 'mcap_recorder')


def test_names_patterns_and_bag_names():
    assert recorder_config.resolve_name('joint_states', '/', '/mcap_recorder') == '/joint_states'
    assert recorder_config.resolve_name('joint_states', '/arm', '/arm/rec') == '/arm/joint_states'
    assert recorder_config.resolve_name('~/x', '/arm', '/arm/rec') == '/arm/rec/x'
    pattern = recorder_config.topic_pattern('/primary_controller/*')
    assert pattern.match('/primary_controller/dynamics')
    assert not pattern.match('/primary_controller/a/b') and not pattern.match('/other')
    assert recorder_config.topic_pattern('/a/**').match('/a/b/c')
    assert bag_name('run', 1797210123_123456789) == \
        'run_20261214T010203_123456789'
    names = [bag_name('run', t) for t in (5 * 10**9, 5 * 10**9 + 1, 6 * 10**9)]
    assert names == sorted(names) and len(set(names)) == 3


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
        spin_for(executor, 3.0)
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
        time.sleep(0.25)                   # ~200 samples are out before the plan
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
        time.sleep((300 + n + 400) * 1e-3)
        fc.publish_plan(t_start, n)
        if late_plan_s == '0.0':
            rec.wait_for_line('already over; not a new run', timeout=10)
            time.sleep(0.5)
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


def one_line_run(args, timeout=30):
    """Run the recorder with args; return (exit code, non-empty output lines)."""
    done = subprocess.run([str(RECORDER), '--ros-args', *args], env=env(), capture_output=True,
                          text=True, timeout=timeout)
    return done.returncode, [line for line in (done.stdout + done.stderr).splitlines()
                             if line.strip()]


@pytest.mark.parametrize('args, words', [
    (['-p', 'output_dir:='], ('-p output_dir:=', 'no value')),
    (['-p', 'split:=continuous', '-p'], ('trailing -p',)),
    (['--params-file', '/nonexistent/recorder.yaml'],
     ('/nonexistent/recorder.yaml', 'no such file')),
    (['--params-file'], ('trailing --params-file',)),
])
def test_command_line_errors_give_one_line_and_exit_2(args, words):
    """rclpy.init refuses these (RCLError): one line naming the problem, exit code 2."""
    code, lines = one_line_run(args)
    assert code == 2, lines
    assert len(lines) == 1, lines
    assert lines[0].startswith('[ERROR] [mcap_recorder]: bad command line: '), lines
    assert all(w in lines[0] for w in words) and 'Traceback' not in lines[0], lines


@pytest.mark.parametrize('before, after, named', [
    (['--bogus'], [], 'argument --bogus ('),
    ([], ['--', 'extra', 'more'], 'arguments extra more ('),
])
def test_arguments_outside_ros_args_are_refused(before, after, named, tmp_path):
    """An option of its own (it has none) was silently ignored: one line naming it, exit 2."""
    out = tmp_path / 'out'
    done = subprocess.run([str(RECORDER), *before, '--ros-args', '-p', f'output_dir:={out}',
                           *after], env=env(), capture_output=True, text=True, timeout=30)
    lines = [line for line in (done.stdout + done.stderr).splitlines() if line.strip()]
    assert done.returncode == 2 and len(lines) == 1, (done.returncode, lines)
    assert lines[0].startswith('[ERROR] [mcap_recorder]: bad command line: unknown '
                               + named), lines
    assert not out.exists()


# recorder_node whose stop drain lasts until a second signal (at most 10 s): as with a long
# backlog, so that the second signal surely comes while the first is being handled. The seam:
# main(core_class=...), a core whose drain waits for give_up() first.
SLOW_DRAIN = """
import sys, threading, time
from primary_controller.recording.recorder import Recorder
from primary_controller.ros import recorder_node
from primary_controller.review.run_file import DESCRIPTION, JOINT_STATES
class SlowDrain(Recorder):
    given_up = threading.Event()
    def give_up(self):
        self.given_up.set()
        super().give_up()
    def drain(self, stop_ns):
        self.given_up.wait(10.0)
        super().drain(stop_ns)
sys.exit(recorder_node.main(core_class=SlowDrain))
"""


def test_a_second_sigint_stops_at_once_with_one_line_and_exit_130(node, tmp_path):
    fc = FakeController(node)
    fc.publish_description(URDF)
    rec = Recorder(tmp_path, executable=[sys.executable, '-c', SLOW_DRAIN])
    try:
        begin_run(fc, rec)
        time.sleep(0.5)
        rec.proc.send_signal(signal.SIGINT)
        rec.wait_for_line('SIGINT: stopping')
        time.sleep(0.2)                 # the stream goes on: messages queue up unwritten
        code = rec.stop(signal.SIGINT)
        fc.stop()
    finally:
        rec.kill()
    assert code == 130, rec.output
    assert 'Traceback' not in rec.output
    (line,) = [line for line in rec.lines if 'second signal' in line]
    unwritten = int(re.search(r'(\d+) messages received before the first signal were not '
                              r'written', line).group(1))
    assert unwritten > 0 and '[ERROR]' in line and 'second signal (SIGINT)' in line
    (bag,) = bag_dirs(tmp_path)          # the file is finished all the same
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    custom = meta['custom_data']
    assert custom['primary_controller.messages_not_written_at_stop'] == str(unwritten)
    assert custom['primary_controller.run'] == 'incomplete'
    header, summary, items, metadata = read_mcap(bag / f'{bag.name}_0.mcap')
    assert summary is not None and [m.name for m in metadata] == ['rosbag2']


def test_two_quick_sigints_never_give_a_traceback(node, tmp_path):
    """Back to back: handled as one (exit 0) or two (exit 130), a finished file either way."""
    fc = FakeController(node)
    fc.publish_description(URDF)
    rec = Recorder(tmp_path)
    try:
        begin_run(fc, rec)
        time.sleep(0.5)
        rec.proc.send_signal(signal.SIGINT)
        time.sleep(0.01)
        code = rec.stop(signal.SIGINT)
        fc.stop()
    finally:
        rec.kill()
    assert code in (0, 130), rec.output
    assert 'Traceback' not in rec.output
    assert len([line for line in rec.lines if 'second signal' in line]) == (code == 130)
    (bag,) = bag_dirs(tmp_path)
    assert (bag / 'metadata.yaml').exists()
