# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""Helpers of the recorder tests: a fake controller publishing at 1 kHz, a recorder subprocess."""
import math
import os
import random
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

from primary_controller.ros.messages import time_msg
from primary_controller.review.run_file import DESCRIPTION, JOINT_STATES

REPO = Path(__file__).resolve().parents[1]
RECORDER = Path(sys.prefix) / 'bin' / 'recorder_node'
RECOVER = Path(sys.prefix) / 'bin' / 'recover'
RATE_HZ = 1000
PERIOD_NS = 1_000_000_000 // RATE_HZ
JOINTS = ['joint_1', 'joint_2']
# ~/model_parameters as the controller publishes it (read whole: base_link and tip_link too).
MODEL_PARAMETERS = f'base_link: base_link\ntip_link: tool\nrate_hz: {float(RATE_HZ)}\n'
SPECIAL = [0.0, -0.0, 5e-324, -2.2250738585072014e-308, 1.7976931348623157e308, math.pi,
           1.0 / 3.0, -1e-300]


def bits(values):
    """Return the IEEE-754 bit patterns of a float sequence (for bit-exact comparisons)."""
    return struct.pack(f'<{len(values)}d', *values)


def sample_values(k, salt=0):
    """
    Known, deterministic (position, velocity, effort) of sample k: odd bit patterns included.

    A motion the recorder's jump check accepts: joint 1 at 1/3 + t^2 / 2 rad with q' = t
    (t = k ms; the trapezoid rule is exact on it), joint 2 held at -0.0 (q' 5e-324); an idle
    sample (salt 1) holds t = 0. The efforts are random bit patterns and the SPECIAL values.
    """
    rng = random.Random(k * 7919 + salt)

    def finite():
        while True:
            value = struct.unpack('<d', rng.getrandbits(64).to_bytes(8, 'little'))[0]
            if math.isfinite(value):
                return value
    t = 0.0 if salt else k * 1e-3
    position = [1.0 / 3.0 + 0.5 * t * t, -0.0]
    velocity = [t, 5e-324]
    effort = [finite(), SPECIAL[k % len(SPECIAL)]]
    return position, velocity, effort


def env(domain_id=None):
    """Environment for a recorder subprocess: localhost DDS, our domain, the repo importable."""
    out = dict(os.environ)
    out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if domain_id is not None:
        out['ROS_DOMAIN_ID'] = str(domain_id)
    out['PYTHONPATH'] = os.pathsep.join([str(REPO)] + [
        p for p in out.get('PYTHONPATH', '').split(os.pathsep) if p])
    out['PYTHONUNBUFFERED'] = '1'
    out.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
    return out


class Recorder:
    """`recorder_node` as a subprocess; stdout+stderr collected in a thread."""

    def __init__(self, output_dir, *params, preexec_fn=None, executable=None, ros_args=()):
        args = list(executable or [str(RECORDER)])
        args += ['--ros-args', *ros_args, '-p', f'output_dir:={output_dir}']
        for param in params:
            args += ['-p', param]
        self.proc = subprocess.Popen(args, env=env(), stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True,
                                     preexec_fn=preexec_fn)
        self.lines = []
        self._cond = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            with self._cond:
                self.lines.append(line.rstrip('\n'))
                self._cond.notify_all()

    @property
    def output(self):
        """Everything the recorder printed so far."""
        with self._cond:
            return '\n'.join(self.lines)

    def wait_for_line(self, text, timeout=10.0, count=1):
        """Wait until `count` lines contain text; return those lines."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                found = [line for line in self.lines if text in line]
                if len(found) >= count:
                    return found
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None and not self._reader.is_alive():
                    raise AssertionError(f'no {count}x {text!r} in recorder output:\n'
                                         + '\n'.join(self.lines))
                self._cond.wait(min(left, 0.1))

    def stop(self, sig=signal.SIGINT, timeout=15.0):
        """Send a signal and wait; returns the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError('recorder did not stop:\n' + self.output)
        self._reader.join(5.0)
        return code

    def kill(self):
        """Stop for good (clean-up)."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._reader.join(5.0)


class FakeController:
    """
    The controller's topics with its QoS; 1 kHz joint states and dynamics in a thread.

    namespace: e.g. '/left' for a controller in /left (/left/primary_controller/joint_states, ...;
    /diagnostics stays absolute, as the controller's).
    """

    def __init__(self, node, namespace=''):
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Path as PathMsg
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String
        from trajectory_msgs.msg import JointTrajectory
        self.node = node
        self.namespace = ns = namespace.rstrip('/')
        volatile = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.joint_pub = node.create_publisher(JointState, ns + JOINT_STATES, volatile)
        self.dyn_pub = node.create_publisher(JointTrajectory,
                                             ns + '/primary_controller/dynamics', volatile)
        self.urdf_pub = node.create_publisher(String, ns + DESCRIPTION, latched)
        self.plan_pub = node.create_publisher(PathMsg,
                                              ns + '/primary_controller/planned_path', latched)
        self.diag_pub = node.create_publisher(DiagnosticArray, '/diagnostics',
                                              QoSProfile(depth=100))
        # As the controller: latched model parameters; rate_hz gives the recorder the period.
        self.model_pub = node.create_publisher(String,
                                               ns + '/primary_controller/model_parameters',
                                               latched)
        self.model_pub.publish(String(data=MODEL_PARAMETERS))
        self.published = []          # (stamp_ns, JointState, run sample k or None)
        self.published_wall = []     # time.time_ns() just before each joint state publish
        self._lock = threading.Lock()
        self._thread = None
        self._stop = threading.Event()
        self._run = None             # (t_start_ns, n_samples)
        self._next_k = 0

    def now_ns(self):
        """ROS time of the test node (system time)."""
        return self.node.get_clock().now().nanoseconds

    def publish_description(self, text='<robot name="fake"/>'):
        """Latched robot description."""
        from std_msgs.msg import String
        self.urdf_pub.publish(String(data=text))

    def publish_plan(self, t_start_ns, n_samples):
        """Latched plan: header.stamp = t_start, pose k stamped t_start + k / rate."""
        from nav_msgs.msg import Path as PathMsg
        plan = PathMsg()
        plan.header.frame_id = 'base_link'
        plan.header.stamp = _stamp(t_start_ns)
        for k in range(0, n_samples, 10):
            plan.poses.append(self._pose(t_start_ns + k * PERIOD_NS, k))
        plan.poses.append(self._pose(t_start_ns + (n_samples - 1) * PERIOD_NS, n_samples - 1))
        self.plan_pub.publish(plan)
        return plan

    @staticmethod
    def _pose(t_ns, k):
        from geometry_msgs.msg import PoseStamped
        pose = PoseStamped()
        pose.header.frame_id = 'base_link'
        pose.header.stamp = _stamp(t_ns)
        pose.pose.position.x = k * 1e-3
        return pose

    def publish_diagnostics(self):
        """One status array."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        array = DiagnosticArray()
        array.header.stamp = _stamp(self.now_ns())
        array.status.append(DiagnosticStatus(level=DiagnosticStatus.OK,
                                             name='primary_controller: controller',
                                             message='ok',
                                             values=[KeyValue(key='rate_hz', value='1000')]))
        self.diag_pub.publish(array)

    def start(self):
        """Start the 1 kHz stream (idle samples until a run is scheduled)."""
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def schedule_run(self, t_start_ns, n_samples):
        """Publish samples stamped t_start + k / rate, k < n_samples, from t_start on."""
        with self._lock:
            self._run, self._next_k = (t_start_ns, n_samples), 0

    def wait_published(self, count, timeout=20.0):
        """Wait until count joint states were published since start() (a stream that lags)."""
        wait_until(lambda: len(self.published) >= count, timeout)

    def wait_acked(self, timeout=10.0):
        """Wait until every reader of the stream acknowledged every sample published (has it)."""
        from rclpy.duration import Duration
        for pub in (self.joint_pub, self.dyn_pub):
            assert pub.wait_for_all_acked(Duration(seconds=timeout)), 'stream not acknowledged'

    def stop(self):
        """Stop the stream thread."""
        self._stop.set()
        if self._thread:
            self._thread.join(5.0)

    def wait_subscribed(self, timeout=10.0):
        """Wait until the recorder subscribed to every stream we publish."""
        pubs = [self.joint_pub, self.dyn_pub, self.urdf_pub, self.plan_pub, self.diag_pub,
                self.model_pub]
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in pubs):
                time.sleep(0.3)   # let the recorder's side of the matching settle too
                return
            time.sleep(0.02)
        raise AssertionError('recorder did not subscribe to all fake controller topics')

    def _loop(self):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Header
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
        next_ns = time.monotonic_ns()
        idle_k = 0
        while not self._stop.is_set():
            now = self.now_ns()
            with self._lock:
                run, k = self._run, self._next_k
                if run is not None and now >= run[0] and k >= run[1]:
                    self._run = run = None
                if run is not None and now >= run[0]:
                    self._next_k += 1
                else:
                    k = None
            if k is not None:
                stamp, values = run[0] + k * PERIOD_NS, sample_values(k)
                while self.now_ns() < stamp:   # like the controller: never ahead of time
                    time.sleep(max(0.0, (stamp - self.now_ns()) / 1e9))
            else:
                idle_k += 1
                stamp, values = now, sample_values(-idle_k, salt=1)
            msg = JointState(name=JOINTS, position=values[0], velocity=values[1],
                             effort=values[2])
            msg.header.stamp = _stamp(stamp)
            dyn = JointTrajectory(header=Header(stamp=_stamp(stamp), frame_id='base_link'),
                                  joint_names=JOINTS)
            dyn.points = [JointTrajectoryPoint(positions=values[0], effort=values[2])
                          for _ in range(5)]
            self.published_wall.append(time.time_ns())
            self.joint_pub.publish(msg)
            self.dyn_pub.publish(dyn)
            self.published.append((stamp, msg, k))
            next_ns += PERIOD_NS
            delay = next_ns - time.monotonic_ns()
            if delay > 0:
                time.sleep(delay / 1e9)
            elif delay < -50 * PERIOD_NS:
                next_ns = time.monotonic_ns()  # fell far behind: do not burst


def _stamp(t_ns):
    return time_msg(t_ns)


def read_mcap(path, topic=None):
    """Return (schema, channel, message, decoded) of every message, by mcap_ros2, CRCs checked."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(path, 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        header = reader.get_header()
        items = list(reader.iter_decoded_messages(topics=[topic] if topic else None,
                                                  log_time_order=False))
        metadata = list(reader.iter_metadata())
    return header, summary, items, metadata


def without_a_skip(record, log_of, skipped_text, attempts=3):
    """
    Return record(attempt) once log_of(its result) holds no skipped_text, after 'attempts'.

    A run the stream skipped samples of after a stall (the loaded machine: the trust rules at
    work, README "Trust the stream") is recorded again by the tests that judge something else;
    all attempts with a skip fail with the last log.
    """
    for attempt in range(attempts):
        result = record(attempt)
        if skipped_text not in log_of(result):
            return result
    raise AssertionError(f'{attempts} recordings, each with a skip after a stall:\n'
                         f'{log_of(result)}')


# -- run files of recorder_node (test_recorder_node*.py) ---------------------------------------
URDF = '<robot name="fake"><link name="base_link"/></robot>'


def bag_dirs(path):
    return sorted(p for p in Path(path).iterdir() if p.is_dir())


def as_ros(data, cls):
    """Return the rclpy message of CDR bytes."""
    from rclpy.serialization import deserialize_message
    return deserialize_message(data, cls)


def joint_key(msg):
    """Identity of a JointState: stamp, names and the bit patterns of every value."""
    return (msg.header.stamp.sec, msg.header.stamp.nanosec, tuple(msg.name),
            bits(msg.position), bits(msg.velocity), bits(msg.effort))


def joint_slice(fc, items):
    """Index in fc.published of the first recorded joint state; asserts no gap, no duplicate."""
    from sensor_msgs.msg import JointState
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
