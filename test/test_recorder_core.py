"""
The recorder's core without DDS or rclpy: a fake clock, fake queues, CDR bytes made by hand.

`recording.recorder.Recorder` decides everything that reaches the disk; here it is driven as
the node's take thread drives it (adopt, step, drain, close_all) and the files it writes are
read back with the mcap reader: runs and their reports, the pre-roll, late plans, several lanes,
per_run and continuous, the losses, a failing disk and the accounting of a stop drain.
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
                          rate_topic), out_dir)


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


def test_per_run_a_plan_makes_a_self_contained_complete_run_file(tmp_path):
    rig = Rig(tmp_path, run_tail_s=0.05)
    topics = robot(rig)
    diagnostics = rig.add('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
    assert rig.add('/other', STRING) is None          # not a recorded topic
    rig.run_until(T0 + 5 * MS)
    rig.receive(diagnostics, string('not read'))
    t_start, n = T0 + 100 * MS, 200
    rig.receive(topics['plan'], plan(t_start, t_start + (n - 1) * MS))
    rig.stream(topics['js'], grid(t_start - 20 * MS, n + 40))
    rig.run_until(t_start + (n + 100) * MS)
    (path,) = rig.closed
    messages, custom = read_bag(tmp_path / path)
    head = {topic for topic, _, _ in messages[:3]}
    assert head == {'/robot_description', '/primary_controller/model_parameters',
                    '/primary_controller/planned_path'}     # the latched copies first
    assert len({log for _, log, _ in messages[:3]}) == 1   # logged at the plan's acceptance
    stamps = [ns_of(s) for s in stamps_of(messages, '/joint_states')]
    assert stamps == [t for t in grid(t_start - 20 * MS, n + 40) if t <= stamps[-1]]
    assert grid(t_start, n) == [t for t in stamps if t_start <= t <= t_start + (n - 1) * MS]
    assert custom[PREFIX + 'run'] == 'complete' and custom[PREFIX + 'samples_expected'] == '200'
    assert custom[PREFIX + 'messages_lost'] == '0' and 'namespace' not in str(custom)
    assert rig.said('INFO', f'run file {tmp_path / path} complete: 200 of 200 samples recorded')
    assert rig.said('INFO', 'opened run file') and not rig.said('ERROR', '')
    # The same plan again (a latched copy delivered once more) is not a new run.
    rig.receive(topics['plan'], plan(t_start, t_start + (n - 1) * MS))
    rig.run_until(rig.now + 10 * MS)
    assert len(rig.closed) == 1 and rig.recorder.failure is None


def test_the_pre_roll_keeps_the_samples_that_overtook_the_plan(tmp_path):
    for pre_roll_s, complete in ((0.5, True), (0.0, False)):
        out = tmp_path / str(pre_roll_s)
        out.mkdir()
        rig = Rig(out, run_tail_s=0.05, pre_roll_s=pre_roll_s, late_plan_s=0.0)
        topics = robot(rig)
        t_start, n = T0 + 50 * MS, 300
        rig.stream(topics['js'], grid(t_start, n + 100))
        rig.run_until(t_start + 30 * MS)                  # 30 samples before the plan
        rig.receive(topics['plan'], plan(t_start, t_start + (n - 1) * MS))
        rig.run_until(t_start + (n + 100) * MS)
        (path,) = rig.closed
        _, custom = read_bag(out / path)
        assert (custom[PREFIX + 'run'] == 'complete') is complete, custom
        if not complete:
            assert custom[PREFIX + 'samples_missing_at_start'] == '30'
            assert 'the first 30 are missing' in custom[PREFIX + 'run_detail']


def test_a_late_plan_gets_its_run_from_what_was_kept(tmp_path):
    for split, late_plan_s in (('per_run', 10.0), ('continuous', 10.0), ('per_run', 0.0)):
        out = tmp_path / f'{split}{late_plan_s}'
        out.mkdir()
        rig = Rig(out, per_run=split == 'per_run', run_tail_s=0.05, late_plan_s=late_plan_s)
        topics = robot(rig)
        t_start, n = T0 + 50 * MS, 300
        t_end = t_start + (n - 1) * MS
        rig.stream(topics['js'], grid(t_start - 10 * MS, n + 520))
        rig.run_until(t_end + 400 * MS)                   # the plan 0.4 s after t_end
        rig.receive(topics['plan'], plan(t_start, t_end))
        rig.run_until(rig.now + 100 * MS)
        if late_plan_s == 0.0:
            assert rig.said('INFO', f'plan with t_end {t_end} already over; not a new run')
            assert rig.closed == [] and not rig.said('INFO', 'opened run file')
            continue
        (warning,) = rig.said('WARN', 'delivered late')
        assert re.fullmatch(f'plan with t_end {t_end} arrived 0.40[0-9] s after its end '
                            r'\(delivered late\): its run is made from the messages kept since '
                            'its start', warning), warning
        if split == 'continuous':
            rig.recorder.close_all('the recorder was stopped')
            assert rig.said('INFO', f'run of t_start {t_start} in ')
        (path,) = rig.closed
        messages, custom = read_bag(out / path)
        assert rig.said('INFO', f'complete: {n} of {n} samples recorded')
        assert set(grid(t_start, n)) <= {ns_of(s) for s in stamps_of(messages, '/joint_states')}
        if split == 'continuous':
            assert (custom[PREFIX + 'runs'], custom[PREFIX + 'runs_incomplete']) == ('1', '0')


def test_two_lanes_per_run_overlap_in_files_of_their_own(tmp_path):
    rig = Rig(tmp_path, namespaces=('/left', '/right'), run_tail_s=0.05)
    for ns in ('left', 'right'):
        (tmp_path / ns).mkdir()
    left, right = robot(rig, '/left'), robot(rig, '/right')
    diagnostics = rig.add('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
    rig.run_until(T0 + 5 * MS)
    starts = {'/left': T0 + 50 * MS, '/right': T0 + 150 * MS}
    n = 300
    for ns, topics in (('/left', left), ('/right', right)):
        rig.receive(topics['plan'], plan(starts[ns], starts[ns] + (n - 1) * MS))
    rig.receive(diagnostics, string('shared'))
    for ns, topics in (('/left', left), ('/right', right)):   # at once: the runs overlap
        rig.stream(topics['js'], grid(starts[ns], n))
    rig.run_until(T0 + 600 * MS)
    assert len(rig.closed) == 2
    for ns, t_start in starts.items():
        (path,) = [p for p in rig.closed if p.startswith(str(tmp_path / ns.strip('/')))]
        messages, custom = read_bag(tmp_path / path)
        assert {topic for topic, _, _ in messages} <= {
            f'{ns}/joint_states', f'{ns}/robot_description', '/diagnostics',
            f'{ns}/primary_controller/planned_path', f'{ns}/primary_controller/model_parameters'}
        assert custom[PREFIX + 'namespace'] == ns and custom[PREFIX + 'run'] == 'complete'
        assert rig.said('INFO', f'{ns}: run file {path} complete: {n} of {n} samples recorded')


def test_continuous_one_session_file_follows_the_runs_of_every_lane(tmp_path):
    rig = Rig(tmp_path, namespaces=('/left', '/right'), per_run=False, run_tail_s=0.05)
    left, right = robot(rig, '/left'), robot(rig, '/right')
    rig.run_until(T0 + 5 * MS)
    rig.receive(left['plan'], plan(T0 + 50 * MS, T0 + 149 * MS))
    rig.receive(right['plan'], plan(T0 + 60 * MS, T0 + 259 * MS))
    rig.stream(left['js'], grid(T0 + 50 * MS, 100))
    rig.stream(right['js'], grid(T0 + 200 * MS, 60))         # started late
    rig.run_until(T0 + 300 * MS)
    rig.recorder.close_all('the recorder was stopped')
    (path,) = rig.closed
    assert path.startswith(str(tmp_path / 'session_'))
    _, custom = read_bag(tmp_path / path)
    assert (custom[PREFIX + 'runs'], custom[PREFIX + 'runs_incomplete']) == ('2', '1')
    assert custom[PREFIX + 'namespaces'] == '/left, /right'
    assert rig.said('INFO', f'/left: run of t_start {T0 + 50 * MS} in {path} complete: 100 of '
                    '100 samples recorded')
    (warning,) = rig.said('WARN', '/right: run of t_start')
    assert 'incomplete: 60 of 200 samples recorded' in warning
    assert 'the first 140 are missing' in warning


def test_losses_are_counted_logged_once_a_second_and_in_custom_data(tmp_path):
    rig = Rig(tmp_path, run_tail_s=0.05, queue_depth=5)
    topics = robot(rig)
    rig.run_until(T0 + 5 * MS)                # the model parameters (rate_hz) before the plan
    t_start, n = T0 + 50 * MS, 300
    rig.receive(topics['plan'], plan(t_start, t_start + (n - 1) * MS))
    samples = [t for k, t in enumerate(grid(t_start, n)) if not 100 <= k < 110 and k != 200]
    rig.stream(topics['js'], samples, lost=set(grid(t_start, n)) - set(samples))
    rig.run_until(t_start + 150 * MS)
    for skip in (3, 2):                       # two sequence gaps within one second
        rig.receive(topics['desc'], string('<robot/>'), skip=skip)
    rig.rmw_lost_pending[topics['js']] = 4    # what rmw reports when the file closes
    rig.run_until(t_start + (n + 100) * MS)
    (path,) = rig.closed
    messages, custom = read_bag(tmp_path / path)
    assert len(stamps_of(messages, '/joint_states')) == n - 11
    assert custom[PREFIX + 'samples_lost'] == '11' and custom[PREFIX + 'run'] == 'incomplete'
    assert custom[PREFIX + 'samples_skipped'] == '0' and custom[PREFIX + 'stalls'] == '0'
    assert custom[PREFIX + 'run_detail'] == ('incomplete: 289 of 300 samples recorded; 11 '
                                             'samples lost (DDS) in 2 holes (samples 100-109, '
                                             '200)')
    assert custom[PREFIX + 'holes'] == '100-109 lost, 200 lost'
    assert custom[PREFIX + 'messages_lost'] == '16'     # the 11 samples: sequence gaps too
    assert custom[PREFIX + 'messages_lost_by_topic'] == ('/joint_states: 11, '
                                                         '/robot_description: 5')
    assert custom[PREFIX + 'rmw_messages_lost'] == '4'
    (sequence,) = rig.said('ERROR', 'of /robot_description before they were taken')
    assert sequence == ('lost 3 messages of /robot_description before they were taken '
                        '(publication sequence numbers 2-4...; 3 so far; queue_depth 5)')
    (holes,) = rig.said('ERROR', 'samples of /joint_states in the run')   # once a second
    assert holes.startswith('lost 10 samples of /joint_states in the run of ')
    assert rig.said('ERROR', f'run file {path}: 11 samples lost (DDS) in 2 holes (samples '
                    '100-109, 200)')
    assert rig.said('WARN', f'run file {path} incomplete: 289 of 300 samples recorded; 11 '
                    'samples lost (DDS) in 2 holes')
    assert rig.said('ERROR', 'rmw reports 4 messages of /joint_states lost (4 so far)')
    assert rig.said('ERROR', f'{path}: 16 messages lost before they were taken '
                    '(/joint_states: 11, /robot_description: 5); rmw reported 4 lost')


def test_a_failing_disk_stops_the_recording_with_one_line_naming_the_file(tmp_path):
    rig = Rig(tmp_path, run_tail_s=0.05)
    topics = robot(rig)
    rig.receive(topics['plan'], plan(T0 + 20 * MS, T0 + 119 * MS))
    rig.stream(topics['js'], grid(T0 + 20 * MS, 100) + grid(T0 + 320 * MS, 180))
    rig.run_until(T0 + 300 * MS)
    (first,) = rig.closed
    rig.receive(topics['plan'], plan(T0 + 320 * MS, T0 + 419 * MS))
    rig.run_until(T0 + 350 * MS)
    rig.disk_full = True
    rig.run_until(T0 + 400 * MS)
    failure = rig.recorder.failure
    assert failure is not None and failure.reason == 'No space left on device'
    assert failure.path.endswith('_0.mcap') and failure.path != first
    (line,) = rig.said('ERROR', 'cannot write')
    assert line == (f'cannot write {failure.path}: No space left on device; recording stopped '
                    '(earlier files are complete)')
    rig.disk_full = False
    rig.run_until(T0 + 450 * MS)           # nothing more is written
    rig.recorder.close_all('the recorder was stopped')
    assert rig.closed == [first] and len(rig.said('ERROR', '')) == 1
    assert read_bag(tmp_path / first)[1][PREFIX + 'run'] == 'complete'
    assert not (tmp_path / failure.path).with_name('metadata.yaml').exists()
    # An output directory that cannot be written: the session file does not open.
    blocked = tmp_path / 'blocked'
    blocked.write_text('a file, not a directory')
    stuck = Rig(blocked, per_run=False)
    assert stuck.recorder.failure.path.startswith(str(blocked / 'session_'))


def test_backlogs_are_written_in_received_order_across_batches(tmp_path):
    rig = Rig(tmp_path, per_run=False, take_batch=100)
    a, b = rig.add('/joint_states', JOINT_STATE), rig.add('/robot_description', STRING)
    for k in range(600):        # uneven backlogs: a has 400, b 200, interleaved in time
        rig.now = T0 + k * 10_000
        rig.receive(a if k % 3 else b, joint_state(rig.now))
    rig.now += 10 * MS
    steps = 1
    while rig.recorder.step():
        steps += 1
    rig.recorder.close_all('the recorder was stopped')
    messages, _ = read_bag(tmp_path / rig.closed[0])
    assert steps >= 4
    assert [log for _, log, _ in messages] == sorted(log for _, log, _ in messages)
    assert len(messages) == 600 and len({log for _, log, _ in messages}) == 600


def test_the_stop_drain_writes_what_came_before_it_and_counts_what_it_could_not(tmp_path):
    # Caught up: what was received before the stop is written, nothing after it.
    (tmp_path / 'a').mkdir()
    rig = Rig(tmp_path / 'a', per_run=False)
    js = rig.add('/joint_states', JOINT_STATE)
    stop_ns = rig.now + 50 * MS
    for k in range(100):
        rig.receive(js, joint_state(0), T0 + k * MS)
    rig.recorder.drain(stop_ns)
    rig.recorder.close_all('the recorder was stopped')
    messages, custom = read_bag(tmp_path / 'a' / rig.closed[0])
    assert len(messages) == 50 and rig.recorder.drain_cut_short is None
    assert PREFIX + 'messages_not_written_at_stop' not in custom
    # A second signal: nothing more is written; the carried and queued ones are counted.
    (tmp_path / 'b').mkdir()
    rig = Rig(tmp_path / 'b', per_run=False)
    js, desc = rig.add('/joint_states', JOINT_STATE), rig.add('/robot_description', STRING)
    rig.receive(js, joint_state(0), T0 - MS)
    rig.receive(js, joint_state(0), T0 + 5 * MS)      # later than the step's limit: carried
    rig.receive(js, joint_state(0), T0 + 6 * MS)
    rig.receive(desc, string('x'), T0 + 7 * MS)
    rig.receive(desc, string('x'), T0 + 90 * MS)       # after the stop
    rig.now = T0 + 3 * MS              # the step's limit: T0 + 1 ms
    rig.recorder.step()
    rig.recorder.give_up()
    rig.recorder.drain(T0 + 50 * MS)
    assert rig.recorder.drain_cut_short == 3 and not rig.said('ERROR', '')
    rig.recorder.close_all('the recorder was stopped')
    messages, custom = read_bag(tmp_path / 'b' / rig.closed[0])
    assert len(messages) == 1 and custom[PREFIX + 'messages_not_written_at_stop'] == '3'
    # Queues that are not worked off within DRAIN_TIMEOUT_S: counted and logged.
    (tmp_path / 'c').mkdir()
    rig = Rig(tmp_path / 'c', per_run=False, queue_depth=50, take_batch=10)
    js = rig.add('/joint_states', JOINT_STATE)
    rig.queues[js] = Endless(js, T0)     # ever more messages received before the stop
    rig.tick_s = 0.1                     # each look at the clock: 0.1 s later
    rig.recorder.drain(T0 + 10**12)
    assert rig.recorder.drain_cut_short == 51     # a queue_depth + 1 are taken to count them
    (line,) = rig.said('ERROR', 'received before the stop were not written')
    assert line == ('51 messages received before the stop were not written: the queues were '
                    'not worked off within 2 s')
    assert 2.0 <= rig.monotonic < 2.5


class Endless:
    """A queue that always holds one more message (received 1 us after the last)."""

    def __init__(self, topic, t_ns):
        self.topic, self.t_ns, self.sequence = topic, t_ns, 0

    def __bool__(self):
        return True

    def popleft(self):
        self.t_ns += 1000
        self.sequence += 1
        return (self.t_ns, self.topic, joint_state(self.t_ns), self.t_ns, self.sequence)


def plan_messages(messages):
    """Return the (t_start, t_end) of the plan messages of a file, in file order."""
    from primary_controller.recording.cdr import plan_span
    return [(span.t_start, span.t_end) for span in (
        plan_span(data) for name, _, data in messages
        if name == '/primary_controller/planned_path')]


def test_queued_plans_back_to_back_each_get_a_complete_file_of_their_own(tmp_path):
    """
    Three motions queued at once (as plan_trajectory --then sends them), run back to back.

    A, then B from A's end stamp (the seam sample is published once: B's first replaces A's
    last), then C after a 0.2 s dwell. Each plan arrives while the run before it is open; each
    run still gets its file: complete, its own plan only, pre_roll_s before its t_start and
    run_tail_s after its t_end. (They were cut short at the next plan: 'incomplete: ... (a new
    plan arrived)', the first two with no sample at all.) continuous: three complete runs.
    """
    runs = [(T0 + 600 * MS, 300), (T0 + 899 * MS, 301), (T0 + 1399 * MS, 300)]
    spans = [(t, t + (n - 1) * MS) for t, n in runs]
    assert spans[0][1] == spans[1][0] and spans[2][0] - spans[1][1] == 200 * MS
    for split in ('per_run', 'continuous'):
        out = tmp_path / split
        out.mkdir()
        rig = Rig(out, per_run=split == 'per_run')      # the defaults: 0.5 s pre-roll, tail
        topics = robot(rig)
        rig.stream(topics['js'], grid(T0 + 10 * MS, 2500))   # each stamp once, the seam too
        rig.run_until(T0 + 20 * MS)
        for k, span in enumerate(spans):                  # queued one after the other
            rig.receive(topics['plan'], plan(*span))
            rig.run_until(rig.now + MS)
        rig.run_until(T0 + 2600 * MS)
        if split == 'continuous':
            rig.recorder.close_all('the recorder was stopped')
            (path,) = rig.closed
            _, custom = read_bag(out / path)
            assert (custom[PREFIX + 'runs'], custom[PREFIX + 'runs_incomplete']) == ('3', '0')
            for (t_start, _), (_, n) in zip(spans, runs):
                assert rig.said('INFO', f'run of t_start {t_start} in {path} complete: {n} of '
                                f'{n} samples recorded'), rig.lines
            assert not rig.said('WARN', '') and not rig.said('ERROR', '')
            continue
        assert len(rig.closed) == 3, rig.lines
        assert not rig.said('WARN', '') and not rig.said('ERROR', ''), rig.lines
        # The first from pre_roll_s before its plan message (from idle: the stream's first
        # sample), the queued ones from pre_roll_s before their t_start.
        firsts = [T0 + 10 * MS, spans[1][0] - 500 * MS, spans[2][0] - 500 * MS]
        for path, (t_start, t_end), (_, n), first in zip(rig.closed, spans, runs, firsts):
            messages, custom = read_bag(out / path)
            assert custom[PREFIX + 'run'] == 'complete', custom[PREFIX + 'run_detail']
            assert custom[PREFIX + 'samples_recorded'] == str(n)
            assert plan_messages(messages) == [(t_start, t_end)]   # its own plan, once
            stamps = [ns_of(s) for s in stamps_of(messages, '/joint_states')]
            assert stamps == sorted(set(stamps))
            assert stamps[0] == first                                 # the pre-roll
            assert stamps[-1] >= t_end + 500 * MS - 5 * MS      # the tail (the batch lags 2 ms)
            assert path == str(out / f'{bag_name(t_start)}/{bag_name(t_start)}_0.mcap')
            assert rig.said('INFO', f'run file {path} complete: {n} of {n} samples recorded')


def bag_name(t_ns):
    from primary_controller.recording.lanes import bag_name as name
    return name('run', t_ns)


def test_a_queued_plan_delivered_after_its_start_gets_its_pre_roll_from_what_was_kept(tmp_path):
    """B queued at A's end, its plan message 50 ms after B's t_start (lost once, repeated)."""
    rig = Rig(tmp_path)
    topics = robot(rig)
    a, b = (T0 + 100 * MS, T0 + 899 * MS), (T0 + 899 * MS, T0 + 1198 * MS)
    rig.stream(topics['js'], grid(T0 + 10 * MS, 2500))
    rig.run_until(T0 + 20 * MS)
    rig.receive(topics['plan'], plan(*a))
    rig.run_until(b[0] + 50 * MS)
    rig.receive(topics['plan'], plan(*b))
    rig.run_until(T0 + 2500 * MS)
    assert len(rig.closed) == 2 and not rig.said('WARN', ''), rig.lines
    messages, custom = read_bag(tmp_path / rig.closed[1])
    assert custom[PREFIX + 'run'] == 'complete' and custom[PREFIX + 'samples_recorded'] == '300'
    stamps = [ns_of(s) for s in stamps_of(messages, '/joint_states')]
    assert stamps[0] == b[0] - 500 * MS and stamps == sorted(set(stamps))
    assert plan_messages(messages) == [b]
    assert read_bag(tmp_path / rig.closed[0])[1][PREFIX + 'run'] == 'complete'


def test_a_plan_overlapping_the_runs_replaces_them_the_queued_ones_are_dropped(tmp_path):
    """
    A running, B queued after a dwell; then P, overlapping A: the controller was restarted.

    A ends there (incomplete: 'a new plan arrived', as any run a new plan cuts), B is dropped
    with a WARN (it will never run), P gets its complete file.
    """
    rig = Rig(tmp_path)
    topics = robot(rig)
    a, b, p = ((T0 + 100 * MS, T0 + 599 * MS), (T0 + 1099 * MS, T0 + 1398 * MS),
               (T0 + 400 * MS, T0 + 699 * MS))
    rig.stream(topics['js'], grid(T0 + 10 * MS, 1500))
    rig.run_until(T0 + 20 * MS)
    rig.receive(topics['plan'], plan(*a))
    rig.run_until(T0 + 25 * MS)
    rig.receive(topics['plan'], plan(*b))
    rig.run_until(T0 + 300 * MS)
    rig.receive(topics['plan'], plan(*p))
    rig.run_until(T0 + 1500 * MS)
    (dropped,) = rig.said('WARN', 'not recorded')
    assert dropped == (f'plan with t_start {b[0]} not recorded: a plan that overlaps it '
                       f'(t_start {p[0]}) arrived before its run began')
    assert len(rig.closed) == 2, rig.lines
    _, custom = read_bag(tmp_path / rig.closed[0])
    assert custom[PREFIX + 'run'] == 'incomplete'
    assert custom[PREFIX + 'run_detail'].endswith(': a new plan arrived')
    messages, custom = read_bag(tmp_path / rig.closed[1])
    assert custom[PREFIX + 'run'] == 'complete' and plan_messages(messages) == [p]


def test_a_plan_still_queued_when_the_recorder_stops_is_said(tmp_path):
    rig = Rig(tmp_path)
    topics = robot(rig)
    rig.stream(topics['js'], grid(T0 + 10 * MS, 300))
    rig.run_until(T0 + 20 * MS)
    rig.receive(topics['plan'], plan(T0 + 100 * MS, T0 + 299 * MS))
    rig.run_until(T0 + 25 * MS)
    rig.receive(topics['plan'], plan(T0 + 1299 * MS, T0 + 1598 * MS))   # after a 1 s dwell
    rig.run_until(T0 + 400 * MS)
    rig.recorder.close_all('the recorder was stopped')
    assert len(rig.closed) == 1
    assert rig.said('INFO', f'plan with t_start {T0 + 1299 * MS} not recorded: the recorder was '
                    'stopped before its run began')
