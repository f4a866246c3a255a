# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Nothing lost silently (issue 11, items 2 and 8), with `recorder_node` as a subprocess.

A 300 s plan (300 001 poses, 24 MB) arrives while the 1 kHz stream runs: no sample may go
missing around it. When loss is forced (queues of 5 messages, a take period of 50 ms), it is
counted, logged as an ERROR and written into the bag's metadata (custom_data). A run whose
stream stops mid-run (the controller died) is marked incomplete: a WARN line with the counts,
custom_data, and compare_run says "incomplete run" first.
"""
import re
import struct
import threading
import time
from pathlib import Path

import numpy as np
import yaml
from nav_msgs.msg import Path as PathMsg
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from test_recorder_support import (
    MODEL_PARAMETERS, PERIOD_NS, RATE_HZ, FakeController, Recorder, read_mcap,
)

from primary_controller.review import compare_run
from primary_controller.ros.cdr_stream import PathLayout
from primary_controller.review.run_file import JOINT_STATES

PREFIX = 'primary_controller.'


class RawStream:
    """
    The controller's traffic as pre-serialized bytes, as scripts/bench_recorder.py sends it.

    1 kHz /primary_controller/joint_states stamped on the millisecond grid (never ahead of time;
    behind, it catches up in a burst: the stamps published never have a gap), a latched plan (bytes
    by PathLayout) and latched model parameters.
    """

    def __init__(self, node):
        volatile = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.joint_pub = node.create_publisher(JointState, JOINT_STATES, volatile)
        self.plan_pub = node.create_publisher(PathMsg, '/primary_controller/planned_path',
                                              latched)
        self.model_pub = node.create_publisher(String, '/primary_controller/model_parameters',
                                               latched)
        self.model_pub.publish(String(data=MODEL_PARAMETERS))
        self.template = bytearray(serialize_message(JointState(
            name=['joint1', 'joint2'], position=[0.1, 1.5], velocity=[0.0, 0.0],
            effort=[1.25, -2.5])))
        self.published = []
        self._stop = threading.Event()
        self._thread = None

    def wait_subscribed(self, timeout=10.0):
        pubs = [self.joint_pub, self.plan_pub, self.model_pub]
        deadline = time.monotonic() + timeout
        while not all(p.get_subscription_count() for p in pubs):
            assert time.monotonic() < deadline, 'recorder did not subscribe'
            time.sleep(0.02)
        time.sleep(0.3)   # the recorder's side of the matching settles

    def start(self):
        """Start the stream; return the stamp of its first sample (on the ms grid)."""
        self.t0 = (time.time_ns() // PERIOD_NS + 20) * PERIOD_NS
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()
        return self.t0

    def _loop(self):
        data, pack, k = self.template, struct.pack_into, 0
        while not self._stop.is_set():
            stamp = self.t0 + k * PERIOD_NS
            delay = stamp - time.time_ns()
            if delay > 0:
                time.sleep(delay / 1e9)
            pack('<iI', data, 4, stamp // 1_000_000_000, stamp % 1_000_000_000)
            self.joint_pub.publish(bytes(data))
            self.published.append(stamp)
            k += 1

    def publish_plan(self, t_start, seconds):
        """Publish a plan: one pose per sample from t_start, `seconds` long (PathLayout bytes)."""
        n = int(round(seconds * RATE_HZ)) + 1
        stamps = t_start + np.arange(n, dtype=np.int64) * PERIOD_NS
        quat = np.zeros((n, 4))
        quat[:, 3] = 1.0
        self.plan_pub.publish(PathLayout('base_link').encode(np.zeros((n, 3)), quat, stamps,
                                                             t_start))
        return n

    def wait_published(self, count, timeout=20.0):
        """Wait until count samples were published since start()."""
        deadline = time.monotonic() + timeout
        while len(self.published) < count:
            assert time.monotonic() < deadline, f'the stream published {len(self.published)}'
            time.sleep(0.01)

    def wait_published_until(self, stamp, timeout=60.0):
        """Wait until the sample stamped `stamp` (ns, on the grid) was published."""
        self.wait_published((stamp - self.t0) // PERIOD_NS + 1, timeout)

    def stop(self):
        self._stop.set()
        self._thread.join(5.0)
        assert self.joint_pub.wait_for_all_acked(Duration(seconds=10.0))


def next_ms(lead_s):
    return (time.time_ns() + int(lead_s * 1e9)) // PERIOD_NS * PERIOD_NS


def only_bag(path):
    (bag,) = [p for p in Path(path).iterdir() if p.is_dir()]
    return bag, bag / f'{bag.name}_0.mcap'


def custom_data(bag):
    """custom_data of metadata.yaml, checked equal to the one in the file's rosbag2 record."""
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    _, _, _, records = read_mcap(bag / f'{bag.name}_0.mcap', topic='/none')
    (record,) = [r for r in records if r.name == 'rosbag2']
    assert yaml.safe_load(record.metadata['serialized_metadata'])['custom_data'] == \
        meta['custom_data']
    return meta['custom_data']


def joint_stamps(mcap_file):
    from mcap.reader import make_reader
    out = []
    with open(mcap_file, 'rb') as f:
        reader = make_reader(f)
        for _, _, message in reader.iter_messages(topics=[JOINT_STATES], log_time_order=False):
            sec, nsec = struct.unpack_from('<iI', message.data, 4)
            out.append(sec * 1_000_000_000 + nsec)
    return out


def test_a_300_s_plan_is_recorded_with_no_hole(node, tmp_path):
    """
    The plan message is 24 MB; the stream's samples around it must all be in the file.

    queue_depth 2000 (2 s at 1 kHz): a take thread that decoded the poses (~30 us each, 9 s)
    would overflow it.
    """
    stream = RawStream(node)
    rec = Recorder(tmp_path, 'queue_depth:=2000', 'run_tail_s:=0.1')
    try:
        stream.wait_subscribed()
        stream.start()
        stream.wait_published(500)       # the stream runs when the plan comes
        t_start = next_ms(0.3)
        n = stream.publish_plan(t_start, 300.0)
        rec.wait_for_line('opened run file', timeout=30)
        stream.wait_published_until(t_start + 3000 * PERIOD_NS)   # 3 s of the run
        stream.stop()                    # every sample acknowledged: the recorder has them
        code = rec.stop()
    finally:
        rec.kill()
    assert code == 0, rec.output
    assert 'ERROR' not in rec.output, rec.output
    bag, mcap_file = only_bag(tmp_path)
    stamps = joint_stamps(mcap_file)
    in_run = [s for s in stream.published if s >= t_start]
    assert len(in_run) > 2500
    assert len(stamps) == len(set(stamps))
    assert set(in_run) <= set(stamps), f'{len(set(in_run) - set(stamps))} samples missing'
    data = custom_data(bag)
    assert data[PREFIX + 'samples_expected'] == str(n) == '300001'
    assert data[PREFIX + 'samples_recorded'] == str(len(in_run))
    assert data[PREFIX + 'samples_lost'] == data[PREFIX + 'messages_lost'] == '0'
    assert data[PREFIX + 'samples_missing_at_start'] == '0'
    assert data[PREFIX + 'run'] == 'incomplete'     # stopped 3 s into a 300 s run
    assert 'the recorder was stopped' in data[PREFIX + 'run_detail']


def test_forced_loss_is_counted_logged_and_in_the_metadata(node, tmp_path):
    """Queues of 5 messages emptied every 50 ms at 1 kHz: most samples are lost, none silently."""
    stream = RawStream(node)
    rec = Recorder(tmp_path, 'queue_depth:=5', 'take_period_s:=0.05', 'run_tail_s:=0.1')
    try:
        stream.wait_subscribed()
        stream.start()
        t_start = next_ms(0.3)
        n = stream.publish_plan(t_start, 1.5)
        rec.wait_for_line('opened run file')
        stream.wait_published_until(t_start + (n + 100) * PERIOD_NS)
        stream.stop()
        rec.wait_for_line('closed run file', timeout=10)
        code = rec.stop()
    finally:
        rec.kill()
    assert code == 0, rec.output
    bag, mcap_file = only_bag(tmp_path)
    every = joint_stamps(mcap_file)
    stamps = sorted(s for s in every if t_start <= s < t_start + n * PERIOD_NS)
    ks = [(s - t_start) // PERIOD_NS for s in stamps]
    # Samples before t_start (the pre-roll) and after t_end (the tail) bound holes too.
    head = 0 if min(every) < t_start else ks[0]
    tail = 0 if max(every) > t_start + (n - 1) * PERIOD_NS else n - 1 - ks[-1]
    holes = n - len(ks) - head - tail
    assert holes > n // 2, (holes, n)
    data = custom_data(bag)
    assert data[PREFIX + 'samples_recorded'] == str(len(ks))
    assert data[PREFIX + 'samples_lost'] == str(holes)           # exactly the holes in the file
    assert data[PREFIX + 'samples_skipped'] == '0'               # sequence gaps: published
    assert data[PREFIX + 'run'] == 'incomplete'
    assert data[PREFIX + 'samples_missing_at_start'] == str(head)
    assert data[PREFIX + 'samples_missing_at_end'] == str(tail)
    assert int(data[PREFIX + 'messages_lost']) >= holes            # publication sequence gaps
    assert '/primary_controller/joint_states: ' in data[PREFIX + 'messages_lost_by_topic']
    errors = [line for line in rec.lines if '[ERROR]' in line]
    assert any(re.search(r'lost \d+ samples of /primary_controller/joint_states in the run of', e)
               for e in errors)
    assert any(re.search(r'lost \d+ messages of /primary_controller/joint_states before they were '
                         r'taken', e)
               for e in errors)
    (summary,) = [e for e in errors if 'samples lost (DDS) in' in e]
    assert f'{mcap_file}: {holes} samples lost (DDS) in ' in summary, summary
    assert len(errors) < 20     # at most one line per second and kind, and the summaries


URDF = '<robot name="fake"><link name="base_link"/></robot>'


def test_a_run_cut_short_is_marked_incomplete(node, tmp_path, capsys):
    """The controller dies 1 s into a 2.5 s run: WARN, custom_data, compare_run first line."""
    fc = FakeController(node)
    fc.publish_description(URDF)
    rec = Recorder(tmp_path, 'run_tail_s:=0.1')
    n = 2500
    try:
        fc.wait_subscribed()
        fc.start()
        t_start = fc.now_ns() + 200_000_000
        fc.publish_plan(t_start, n)
        fc.schedule_run(t_start, n)
        rec.wait_for_line('opened run file')
        while fc.now_ns() < t_start + 1_000_000_000:
            time.sleep(0.01)
        fc.stop()                       # the stream stops mid-run
        (closed,) = rec.wait_for_line('closed run file', timeout=10)
        (warning,) = rec.wait_for_line('incomplete', timeout=2)
        code = rec.stop()
    finally:
        rec.kill()
    assert code == 0
    bag, mcap_file = only_bag(tmp_path)
    recorded = [s for s in joint_stamps(mcap_file) if t_start <= s]
    k_last = (max(recorded) - t_start) // PERIOD_NS
    assert 800 < len(recorded) < 1500 and len(recorded) == k_last + 1
    assert '[WARN]' in warning and str(mcap_file) in warning
    assert (f'incomplete: {len(recorded)} of {n} samples recorded; none after sample {k_last} '
            f'(t = {k_last / 1000:.3f} s of {(n - 1) / 1000:.3f} s): the stream stopped'
            in warning), warning
    data = custom_data(bag)
    assert data[PREFIX + 'run'] == 'incomplete'
    assert (data[PREFIX + 'samples_expected'], data[PREFIX + 'samples_recorded']) == (
        str(n), str(len(recorded)))
    assert data[PREFIX + 'samples_missing_at_end'] == str(n - len(recorded))
    assert data[PREFIX + 'last_sample_ns'] == str(max(recorded))
    capsys.readouterr()
    assert compare_run.main([str(mcap_file)]) == compare_run.EXIT_INCOMPLETE
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f'incomplete run: {len(recorded)} of {n} samples recorded'), out
