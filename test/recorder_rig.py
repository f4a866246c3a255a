# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's core without DDS or rclpy: a fake clock, fake queues, CDR bytes made by hand.

`Rig` drives `recording.recorder.Recorder` as the node's take thread does (adopt, step, drain,
close_all); the files it writes are read back with the mcap reader. Used by the core's tests
(test_recorder_core*.py, test_recorder_checks.py).
"""
import collections
import errno
import re
import struct
import sys

import yaml
from mcap.reader import make_reader

from primary_controller.recording import rosbag2
from primary_controller.recording.lanes import LaneSpec, RecordingOptions
from primary_controller.recording.recorder import Recorder

T0 = 1_797_210_000_000_000_000
MS = 1_000_000
RECEIVE_LAG = 200_000          # each message is received 0.2 ms after its stamp
PREFIX = 'primary_controller.'
JOINT_STATE, PATH = 'sensor_msgs/msg/JointState', 'nav_msgs/msg/Path'
STRING = 'std_msgs/msg/String'
PARAMS = 'base_link: base_link\ntip_link: tool\nrate_hz: 1000.0\n'


class Cdr:
    """Little-endian CDR bytes, written field by field (alignment after the 4-byte header)."""

    def __init__(self):
        self.buf = bytearray(b'\x00\x01\x00\x00')

    def align(self, size):
        self.buf += b'\0' * (-(len(self.buf) - 4) % size)

    def u32(self, value):
        self.align(4)
        self.buf += struct.pack('<I', value)

    def stamp(self, t_ns):
        self.align(4)
        self.buf += struct.pack('<iI', t_ns // 10**9, t_ns % 10**9)

    def string(self, text):
        raw = text.encode() + b'\0'
        self.u32(len(raw))
        self.buf += raw

    def float64(self, *values):
        self.align(8)
        self.buf += struct.pack(f'<{len(values)}d', *values)


def joint_state(t_ns, q=(), dq=()):
    """Return a serialized JointState stamped t_ns: positions q, velocities dq (none: none)."""
    cdr = Cdr()
    cdr.stamp(t_ns)
    cdr.string('base_link')
    cdr.u32(len(q))
    for j in range(len(q)):
        cdr.string(f'joint{j + 1}')
    for values in (q, dq, ()):   # position, velocity, effort
        cdr.u32(len(values))
        if values:
            cdr.float64(*values)
    return bytes(cdr.buf)


def plan(t_start, t_end):
    """Return a serialized nav_msgs/Path from t_start to t_end (two poses)."""
    cdr = Cdr()
    cdr.stamp(t_start)
    cdr.string('base_link')
    cdr.u32(2)
    for t in (t_start, t_end):
        cdr.stamp(t)
        cdr.string('base_link')
        cdr.float64(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    return bytes(cdr.buf)


def string(text):
    """Return a serialized std_msgs/String."""
    cdr = Cdr()
    cdr.string(text)
    return bytes(cdr.buf)


def exact(*names):
    return tuple(re.compile(re.escape(name) + r'\Z') for name in names)


def lane(namespace, out_dir=None):
    """Return the LaneSpec of a robot in namespace, as recorder_config makes it by default."""
    ns = namespace.rstrip('/')
    plan_topic, rate_topic = (f'{ns}/primary_controller/planned_path',
                              f'{ns}/primary_controller/model_parameters')
    return LaneSpec(namespace, plan_topic, rate_topic, f'{ns}/joint_states',
                    exact(f'{ns}/joint_states', f'{ns}/robot_description', plan_topic,
                          rate_topic, f'{ns}/primary_controller/stops'), out_dir)


class FullDisk(rosbag2.Ros2BagWriter):
    """A bag whose writes fail with ENOSPC once `Rig.disk_full` is set."""

    rig = None

    def write_batch(self, messages):
        """Write, or raise OSError (no space left) when the rig's disk is full."""
        if self.rig.disk_full:
            raise OSError(errno.ENOSPC, 'No space left on device')
        super().write_batch(messages)


class Rig:
    """A Recorder with fake clocks (ROS = system time), a log, queues and the closed files."""

    def __init__(self, tmp_path, namespaces=('/',), per_run=True, take_batch=1000, **options):
        self.now = T0               # ns, the ROS and the system clock
        self.monotonic = 0.0
        self.tick_s = 0.0           # the monotonic clock advances this much at each look
        self.lines = []
        self.sites = {}             # (file, line) -> the severity logged there (rclpy's rule)
        self.closed = []
        self.queues = {}
        self.schedule = {}          # Topic -> deque of the stamps of its JointStates to come
        self.sequence = collections.Counter()
        self.rmw_lost_pending = {}    # Topic -> count rmw reports at the next refresh
        self.disk_full = False
        rig = self

        class Bag(FullDisk):
            pass
        Bag.rig = rig
        self.recorder = Recorder(
            RecordingOptions(tmp_path, per_run, multi=len(namespaces) > 1, **options),
            [lane(ns, tmp_path / ns.strip('/') if per_run and len(namespaces) > 1 else None)
             for ns in namespaces], exact('/diagnostics'), clock_ns=lambda: self.now,
            log=self, take=self.take, closed=self.closed.append, refresh_losses=self.refresh,
            wall_ns=lambda: self.now, monotonic=self.clock, sleep=self.sleep,
            take_batch=take_batch, open_bag=Bag)

    # The logger, the clocks and the take the core is given.
    def info(self, text):
        self._log('INFO', text)

    def warning(self, text):
        self._log('WARN', text)

    def error(self, text):
        self._log('ERROR', text)

    def _log(self, level, text):
        # As rclpy's logger (rcutils_logger.log): a call site that logged at one severity
        # raises ValueError('Logger severity cannot be changed between calls.') at another.
        caller = sys._getframe(2)
        site = (caller.f_code.co_filename, caller.f_lineno)
        if self.sites.setdefault(site, level) != level:
            raise ValueError('Logger severity cannot be changed between calls.')
        self.lines.append((level, text))

    def clock(self):
        self.monotonic += self.tick_s
        return self.monotonic

    def sleep(self, seconds):
        self.monotonic += seconds

    def take(self, topic, limit, max_count):
        queue, items = self.queues[topic], []
        while queue and len(items) < max_count:
            items.append(queue.popleft())
            if items[-1][0] > limit:
                break
        return items, 1

    def refresh(self, topics):
        for topic in topics:
            count = self.rmw_lost_pending.pop(topic, 0)
            if count:
                self.recorder.note_rmw_lost(topic, count)

    # What the node does.
    def add(self, name, type_name, latched=False):
        """Discover a topic (subscribe) and hand it to the core."""
        if not self.recorder.wants(name):
            return None
        topic = self.recorder.topic(name, type_name, [rosbag2.qos_profile()], '', latched)
        self.queues[topic] = collections.deque()
        self.recorder.adopt(topic)
        return topic

    def receive(self, topic, data, stamp=None, skip=0, received=None):
        """Queue a message received now (or RECEIVE_LAG after stamp); skip: sequence gap."""
        self.sequence[topic] += 1 + skip
        if received is None:
            received = self.now if stamp is None else stamp + RECEIVE_LAG
        self.queues[topic].append((received, topic, data, received - 50_000,
                                   self.sequence[topic]))

    def stream(self, topic, stamps, make=joint_state, late=None, lost=()):
        """
        Receive JointStates make(stamp) with these stamps on topic, RECEIVE_LAG after each.

        late(stamp) -> ns: a sample received that much later still (a stall: None, none);
        lost: stamps published and never received (a gap in the sequence numbers).
        """
        queue = self.schedule.setdefault(topic, collections.deque())
        lost, skip = set(lost), 0
        for stamp in sorted(set(stamps) | lost):
            if stamp in lost:
                skip += 1
                continue
            queue.append((stamp + RECEIVE_LAG + (late(stamp) if late else 0), make(stamp),
                          skip))
            skip = 0

    def run_until(self, t_ns):
        """Advance to t_ns ms by ms: receive what the streams sent meanwhile, step."""
        while self.now < t_ns:
            self.now = min(t_ns, self.now + MS)
            for topic, queue in self.schedule.items():
                while queue and queue[0][0] <= self.now:
                    received, data, skip = queue.popleft()
                    self.receive(topic, data, skip=skip, received=received)
            while self.recorder.step():
                pass

    def said(self, level, text):
        return [line for lvl, line in self.lines if lvl == level and text in line]


def robot(rig, ns=''):
    """Return the controller's topics of a robot in ns ('' or '/left'), latched ones sent."""
    topics = {
        'js': rig.add(f'{ns}/joint_states', JOINT_STATE),
        'desc': rig.add(f'{ns}/robot_description', STRING, latched=True),
        'plan': rig.add(f'{ns}/primary_controller/planned_path', PATH, latched=True),
        'params': rig.add(f'{ns}/primary_controller/model_parameters', STRING, latched=True),
    }
    rig.receive(topics['desc'], string(f'<robot name="{ns or "root"}"/>'))
    rig.receive(topics['params'], string(PARAMS))
    return topics


def grid(t_start, n):
    return [t_start + k * MS for k in range(n)]


def read_bag(path):
    """Return ([(topic, log_time, data)] in file order, custom_data) of a closed bag file."""
    with open(path, 'rb') as f:
        messages = [(channel.topic, message.log_time, message.data) for _, channel, message
                    in make_reader(f, validate_crcs=True).iter_messages(log_time_order=False)]
    meta = yaml.safe_load((path.parent / 'metadata.yaml').read_text())
    return messages, meta['rosbag2_bagfile_information']['custom_data']


def stamps_of(messages, topic):
    return [struct.unpack_from('<iI', data, 4) for name, _, data in messages if name == topic]


def ns_of(pair):
    return pair[0] * 10**9 + pair[1]
