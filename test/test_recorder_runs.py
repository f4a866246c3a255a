# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's run policy without ROS traffic: plan spans read cheaply and right, the grid.

plan_span must give the last pose's stamp of any nav_msgs/Path, whatever its frame ids, without
decoding the poses (a 600 s plan holds 600 001 of them); Run places the stamp topic's samples
on the plan's grid and reports what is missing where (issue 11, items 2 and 8).
"""
import struct
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import String

from chains import paper_model

from primary_controller.recording import cdr, runs
from primary_controller.recording.model_parameters import model_parameters_yaml
from primary_controller.ros.cdr_stream import PathLayout

T0 = 1_797_210_123_000_000_000
PERIOD = 1_000_000


def _time(t_ns):
    return Time(sec=t_ns // 10 ** 9, nanosec=t_ns % 10 ** 9)


def path_bytes(frames, t0=T0, step=PERIOD, header='base_link'):
    """Return a Path serialized by rclpy: one pose per frame id, stamped t0 + k * step."""
    msg = Path()
    msg.header.frame_id = header
    msg.header.stamp = _time(t0)
    for k, frame in enumerate(frames):
        pose = PoseStamped()
        pose.header.frame_id = frame
        pose.header.stamp = _time(t0 + k * step)
        pose.pose.position.x = float(k)
        msg.poses.append(pose)
    return serialize_message(msg)


LAYOUTS = {
    'uniform': ['base_link'] * 20,
    'one shorter': ['base_link'] * 5 + ['b'] + ['base_link'] * 14,
    # One pose 8 bytes longer, the last one 8 shorter: the total size is that of a uniform
    # path, so a size check alone would read the last stamp 8 bytes early.
    'compensating': ['base_link'] * 5 + ['base_link_0123456'] + ['base_link'] * 13 + ['b'],
    'compensating inside': ['base_link'] * 5 + ['b'] + ['base_link'] * 5
    + ['base_link_0123456'] + ['base_link'] * 8,
    'same padded size': ['base_link'] * 5 + ['base'] + ['base_link'] * 14,
    'first differs': ['x'] + ['base_link'] * 19,
    'last differs': ['base_link'] * 19 + ['a_much_longer_frame_name'],
    'empty frame ids': [''] * 6,
    'one pose': ['z'],
    'two poses': ['a', 'bb'],
    'three poses': ['a', 'b', 'c'],
    'none': [],
}


@pytest.mark.parametrize('name', list(LAYOUTS))
def test_plan_span_reads_the_last_stamp_of_any_layout(name):
    frames = LAYOUTS[name]
    data = path_bytes(frames)
    msg = deserialize_message(data, Path)
    span = cdr.plan_span(data)
    last = msg.poses[-1].header.stamp if msg.poses else msg.header.stamp
    assert span.t_start == T0
    assert span.t_end == last.sec * 10 ** 9 + last.nanosec
    assert span.poses == len(frames) and span.frame_id == 'base_link'
    assert span.step_ns == (PERIOD if len(frames) > 1 else 0)
    assert cdr.plan_span(bytearray(data)) == span    # any buffer, not only bytes
    assert cdr.plan_span(data + b'\0\0\0') == span    # trailing padding is ignored


@pytest.mark.parametrize('name', list(LAYOUTS))
def test_plan_first_stamp_is_the_first_poses(name):
    """The plant's sync_on_plan reads it raw: the first pose's stamp, not the header's."""
    data = path_bytes(LAYOUTS[name], header='a_frame')
    msg = deserialize_message(data, Path)
    msg.header.stamp = _time(T0 - 7)     # a header stamp that is not the first pose's
    data = serialize_message(msg)
    first = msg.poses[0].header.stamp if msg.poses else None
    expected = None if first is None else first.sec * 10 ** 9 + first.nanosec
    assert cdr.plan_first_stamp(data) == expected
    if msg.poses:
        with pytest.raises(ValueError):
            cdr.plan_first_stamp(data[:40])


def test_plan_span_rejects_damaged_plans():
    data = path_bytes(['base_link'] * 10)
    with pytest.raises(ValueError):
        cdr.plan_span(data[:-100])                    # cut inside the last pose
    with pytest.raises(ValueError):
        cdr.plan_span(b'\x00\x01\x00\x00' + b'\xff' * 8)   # nanosec >= 1e9
    with pytest.raises(ValueError):
        cdr.plan_span(b'not cdr at all')


def _splice_frame(data, layout, index, frame):
    """Return Path bytes of `layout` with pose `index` (>= 1) given another frame id."""
    start = layout.e1 + (index - 1) * layout.stride
    end = start + layout.stride
    name = frame.encode() + b'\0'
    head = data[start:start + 8] + struct.pack('<I', len(name)) + name
    head += b'\0' * (-(len(head)) % 8)
    return data[:start] + head + data[end - 56:end] + data[end:]


@pytest.mark.parametrize('uniform', [True, False])
def test_plan_span_of_a_600_s_plan_is_cheap(uniform):
    """
    600 001 poses (48 MB): the recorder's take thread must not stall on it.

    A full decode takes ~30 us per pose here (18 s for this plan, longer than the queues last).
    """
    n = 600_001
    stamps = T0 + np.arange(n, dtype=np.int64) * PERIOD
    quat = np.zeros((n, 4))
    quat[:, 3] = 1.0
    layout = PathLayout('base_link')
    data = layout.encode(np.zeros((n, 3)), quat, stamps, T0)
    if not uniform:   # one odd frame id: the poses are walked, reading only their lengths
        data = _splice_frame(data, layout, 7, 'b')
    start = time.perf_counter()
    span = cdr.plan_span(data)
    elapsed = time.perf_counter() - start
    assert (span.t_start, span.t_end, span.poses) == (T0, int(stamps[-1]), n)
    assert elapsed < (0.5 if uniform else 3.0), elapsed


def test_model_rate_and_the_plan_period():
    params = serialize_message(String(data=model_parameters_yaml(paper_model(), 250.0)))
    assert runs.model_rate_hz(params) == 250.0
    # The controller's mapping is read whole (recording.model_parameters): a foreign one is not.
    assert runs.model_rate_hz(serialize_message(String(data='base_link: b\nrate_hz: 9'))) is None
    assert runs.model_rate_hz(serialize_message(String(data='rate_hz: fast'))) is None
    assert runs.model_rate_hz(serialize_message(String(data='- 1'))) is None
    assert runs.model_rate_hz(b'junk') is None
    dense = cdr.plan_span(path_bytes(['f'] * 11, step=4_000_000))
    assert runs.plan_period_ns(dense, 250.0) == 4e6
    assert runs.plan_period_ns(dense) == 4e6                  # one pose per sample
    assert runs.plan_period_ns(dense, 256.0) == 4e6           # t_end off that grid: the plan's
    sparse = cdr.PlanSpan(T0, T0 + 1_499_000_000, 'f', 151, 10_000_000)   # every 10th + last
    assert runs.plan_period_ns(sparse) is None
    assert runs.plan_period_ns(sparse, 1000.0) == 1e6
    third = cdr.PlanSpan(T0, T0 + 1_000_000_000, 'f', 4, 333_333_333)    # stamps rounded
    assert runs.plan_period_ns(third, 3.0) == pytest.approx(1e9 / 3)


def joint_state(stamp):
    """Return the first bytes of a serialized JointState: encapsulation, header stamp."""
    return b'\x00\x01\x00\x00' + struct.pack('<iI', stamp // 10 ** 9, stamp % 10 ** 9)


def test_run_grid_counts_holes_head_and_tail():
    n = 1001
    run = runs.Run((T0,), T0 + (n - 1) * PERIOD, 0, T0, float(PERIOD))
    assert run.expected == n
    ks = [k for k in range(3, 700) if not 100 <= k < 150 and k != 400]
    holes = run.note_samples([joint_state(T0 + k * PERIOD) for k in ks[:200]])
    holes += run.note_samples([joint_state(T0 + k * PERIOD) for k in ks[200:]]
                              + [joint_state(T0 + 5 * PERIOD), joint_state(T0 + 7 * PERIOD + 3)])
    assert [(h.first, h.count, h.skipped) for h in holes] == [(100, 50, False), (400, 1, False)]
    report = run.report('the stream stopped')
    assert (report.recorded, report.head, report.lost, report.tail) == (len(ks), 3, 51, 301)
    assert report.first_lost == [(100, 50), (400, 1)]
    assert (report.duplicated, report.off_grid) == (1, 1)
    assert not report.complete
    assert report.last_stamp == T0 + 699 * PERIOD
    assert report.describe() == (
        'incomplete: 646 of 1001 samples recorded; 51 samples lost (DDS) in 2 holes (samples '
        '100-149, 400); none after sample 699 (t = 0.699 s of 1.000 s): the stream stopped; '
        'the first 3 are missing')
    data = report.custom_data('p.')
    assert data['p.run'] == 'incomplete' and data['p.samples_expected'] == '1001'
    assert (data['p.samples_recorded'], data['p.samples_lost']) == ('646', '51')
    assert (data['p.samples_skipped'], data['p.holes']) == ('0', '100-149 lost, 400 lost')
    assert data['p.samples_missing_at_end'] == '301' and data['p.rate_hz'] == '1000'
    assert all(isinstance(v, str) for v in data.values())
    run.note_samples([joint_state(T0 + k * PERIOD) for k in list(range(3)) + [100, 1000]])
    report = run.report('x')   # 101-149 and 400 still lost, and now 700-999 too
    assert report.lost == 350 and report.tail == report.head == 0   # 0-2 filled the head
    assert report.first_lost == [(101, 49), (400, 1), (700, 300)]
    assert not report.complete       # holes inside: incomplete (before: complete)
    assert report.describe() == ('incomplete: 651 of 1001 samples recorded; 350 samples lost '
                                 '(DDS) in 3 holes (samples 101-149, 400, 700-999)')


def test_run_without_a_period_and_one_that_gets_it_later():
    run = runs.Run((T0,), T0 + 99 * PERIOD, 0, T0)
    run.note_samples([joint_state(T0 + k * PERIOD) for k in range(40)])
    report = run.report('the recorder was stopped')
    assert report.expected is None and report.recorded == 40 and not report.complete
    assert report.describe() == ('incomplete: 40 samples recorded; none after t = 0.039 s of '
                                 '0.099 s: the recorder was stopped')
    assert report.custom_data('p.')['p.samples_expected'] == ''
    late = runs.Run((T0,), T0 + 99 * PERIOD, 0, T0)
    late.set_period(float(PERIOD))
    late.note_samples([joint_state(T0 + k * PERIOD) for k in range(100)])
    assert late.report('').complete and late.expected == 100
    empty = runs.Run((T0,), T0 + 99 * PERIOD, 0, T0, float(PERIOD)).report('the stream stopped')
    assert empty.tail == 100 and not empty.complete
    assert empty.describe() == 'incomplete: no sample of the run recorded (the stream stopped)'


def test_a_plan_delivered_late_starts_its_run_only_if_its_samples_were_kept():
    """
    A plan after its end: a run if what was kept reaches back to t_start, else a latched one.

    Seen in a fresh-clone test run: the plan message reached the recorder 2.9 s after t_start
    (a lost packet, repeated at the writer's 3 s heartbeat), after t_end, and no run was made.
    """
    t_end = T0 + 1150 * PERIOD
    span = cdr.PlanSpan(T0, t_end, 'base_link', 1151, PERIOD)
    now = t_end + 1_800_000_000
    run, note = runs.RunSplitter(0.5).new_run(span, now, float(PERIOD), kept_from=T0 - 1)
    assert run is not None and run.t_start == T0 and run.expected == 1151
    assert note == (f'plan with t_end {t_end} arrived 1.800 s after its end (delivered late): '
                    'its run is made from the messages kept since its start')
    for kept_from in (T0 + 1, None):     # the recorder started during the motion, or kept none
        run, note = runs.RunSplitter(0.5).new_run(span, now, float(PERIOD), kept_from)
        assert run is None and note == f'plan with t_end {t_end} already over; not a new run'
    splitter = runs.RunSplitter(0.5)
    assert splitter.new_run(span, T0 - 1, float(PERIOD))[1] == ''     # ahead: a run, no note
    assert splitter.new_run(span, now, float(PERIOD), T0 - 1) == (None, '')   # its copy: none


def test_pre_roll_keeps_its_window_and_gives_what_came_since():
    kept = runs.PreRoll(0.004, 0.006)
    assert kept.kept_from() is None
    kept.add_many([(T0 + k * PERIOD, k) for k in range(30)])
    assert kept.kept_from() == T0 + 19 * PERIOD          # 10 ms before the newest
    # 4 ms before the plan message (logged at sample 29), or before t_start if it came later.
    assert [k for _, k in kept.take(T0 + 29 * PERIOD, T0 + 29 * PERIOD)] == [25, 26, 27, 28, 29]
    assert kept.kept_from() is None and kept.take(0, 0) == []
    kept.add_many([(T0 + k * PERIOD, k) for k in range(30)])
    assert [k for _, k in kept.take(T0 + 29 * PERIOD, T0 + 26 * PERIOD)] == list(range(22, 30))
    # Items are kept as given (no wrapping): the log time is read where the item holds it.
    third = runs.PreRoll(0.004, log_time=lambda item: item[2])
    items = [('topic', k, T0 + k * PERIOD) for k in range(10)]
    third.add_many(items)
    assert third.kept_from() == T0 + 5 * PERIOD
    taken = third.take(T0 + 9 * PERIOD, T0)
    assert taken == items[5:] and all(a is b for a, b in zip(taken, items[5:]))
    nothing = runs.PreRoll(0.0)
    nothing.add_many([(T0, 1)])
    assert nothing.kept_from() is None


def test_a_hole_whose_samples_came_late_is_a_stall_else_lost():
    """
    The stream skips what is due more than max_late_periods ago after a stall, then catches up.

    Sample 49 received at its stamp, 350 on time too (50-349 lost: DDS); 400-649 skipped, 650
    received 350 ms after 399 (99 ms late: 650-749 came at once, the stream caught up): a stall
    of 349 ms (less the period); then a hole whose samples came 5 ms later than their stamps
    explain (within STALL_PERIODS): lost. No sequence numbers here: the receive times say it.
    """
    n = 1001
    run = runs.Run((T0,), T0 + (n - 1) * PERIOD, 0, T0, float(PERIOD))
    ks = [k for k in range(n) if not 50 <= k < 350 and not 400 <= k < 650
          and not 800 <= k < 820]

    def received(k):
        late = max(749 - k, 0) if 650 <= k < 750 else 5 if k >= 820 else 0
        return T0 + (k + late) * PERIOD + 200_000
    holes = []
    for block in (ks[:100], ks[100:]):
        holes += run.note_samples([joint_state(T0 + k * PERIOD) for k in block],
                                  [received(k) for k in block])
    assert [(h.first, h.count, h.stall_ns) for h in holes] == [
        (50, 300, 0), (400, 250, 349 * PERIOD), (800, 20, 0)]
    report = run.report('')
    assert report.skipped == 250 and report.lost == 570 and not report.complete
    assert report.describe() == (
        'incomplete: 431 of 1001 samples recorded; 250 samples skipped after a stall of 349 ms, '
        '320 samples lost (DDS) in 2 holes (samples 50-349, 400-649, 800-819)')
    data = report.custom_data('p.')
    assert (data['p.samples_lost'], data['p.samples_skipped'], data['p.stalls']) == (
        '320', '250', '1')
    assert data['p.holes'] == '50-349 lost, 400-649 skipped (stall 349 ms), 800-819 lost'
    # Without receive times (a simulated clock): every hole is lost.
    blind = runs.Run((T0,), T0 + (n - 1) * PERIOD, 0, T0, float(PERIOD))
    assert not any(h.skipped for h in blind.note_samples([joint_state(T0 + k * PERIOD)
                                                          for k in ks]))


def test_holes_at_the_start_and_the_end_and_the_sequence_numbers():
    """
    A sample before t_start and one after t_end bound holes too: not 'the first N missing'.

    Seen in a demo run: the stream stalled 332 ms from 95 ms before t_start; the sample before
    the hole was delivered at the end of the stall, with the one after it (2 ms apart, 334 ms
    apart in stamps). Publication sequence numbers without a gap: skipped, whatever the
    timing; a gap as large as the hole: lost.
    """
    n = 1001
    t_end = T0 + (n - 1) * PERIOD

    def run_of(ks, received, sequence=None):
        run = runs.Run((T0,), t_end, 0, T0, float(PERIOD))
        holes = run.note_samples([joint_state(T0 + k * PERIOD) for k in ks],
                                 [received(k) for k in ks], sequence)
        return holes, run.report('the stream stopped')

    ks = [-96, -95] + list(range(239, 950)) + [1005]      # 950-1000 lost before t_end + 5
    holes, report = run_of(ks, lambda k: T0 + (-95 + 333 if k == -95 else k) * PERIOD)
    assert [(h.first, h.count, h.stall_ns) for h in holes] == [(0, 239, 333 * PERIOD),
                                                               (950, 51, 0)]
    assert (report.head, report.tail, report.lost, report.skipped) == (0, 0, 290, 239)
    assert report.describe() == (
        'incomplete: 711 of 1001 samples recorded; 239 samples skipped after a stall of 333 ms, '
        '51 samples lost (DDS) (samples 0-238, 950-1000)')
    # The same holes, the receive times as stamped: the sequence numbers decide.
    sequence = list(range(len(ks)))
    sequence[-1] += 51                                    # 51 published, not received
    holes, _ = run_of(ks, lambda k: T0 + k * PERIOD + 200_000, sequence)
    assert [(h.first, h.count, h.skipped) for h in holes] == [(0, 239, True), (950, 51, False)]
    # Nothing before or after: the recorder came up late, the stream stopped.
    holes, report = run_of(list(range(239, 950)), lambda k: T0 + k * PERIOD)
    assert holes == [] and (report.head, report.tail, report.lost) == (239, 51, 0)


def test_bytes_that_are_not_cdr_are_passed_over():
    """A sample whose stamp cannot be read counts nowhere, with or without a period."""
    for period in (float(PERIOD), None):
        run = runs.Run((T0,), T0 + 9 * PERIOD, 0, T0, period)
        run.note_samples([joint_state(T0), b'junk', joint_state(T0 + PERIOD), b'\x07' * 20],
                         [T0, T0, T0 + PERIOD, T0 + PERIOD], [1, 2, 3, 4])
        assert run.recorded == 2 and run.off_grid == 0
