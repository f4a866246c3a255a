# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
What compare_run tells of the file it reads (issue 28, item 7), as the user reads it.

On real recordings (a controller_node and a recorder_node process, the compare_run console
script):

- a continuous file holding two runs: compare_run checks run 0 and says that the file holds
  2 runs and which --run-index picks the other (the table and the JSON facts run_index,
  runs_in_file); before, it never said there was a second one;
- a queued motion whose first samples the stream skipped (its process frozen by SIGSTOP from
  before the run's pre-roll to 0.6 s into it), recorded without /diagnostics: the recorder's
  report, and compare_run's first line from it, say the skip after the stall ("N samples
  skipped after a stall of M ms (samples 0-...)"); before: "the first N are missing
  (recorder metadata)".

And on the demo run with its first 300 samples cut and the controller's skip status added:
compare_run explains the missing head from the controller's /diagnostics (before: no word but
"300 sample(s) missing", exit 1).
"""
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from ros_harness import Listener, stamp_ns, start_process, stream_pid
from test_compare_checks import plan_start, sample_index, skip_status
from test_compare_run import copy_mcap
from test_recorder_support import Recorder

from primary_controller.review.run_file import read_messages
from primary_controller.ros.plan_client import next_start_ns

COMPARE_RUN = Path(sys.prefix) / 'bin' / 'compare_run'
START, GOAL = (0.5, 0.3), (0.5, 0.5)
PERIOD_NS = 1_000_000
JOINT_STATES = '/primary_controller/joint_states'


class Controller:
    """A controller_node process in a namespace of its own, its listener and its stream pid."""

    def __init__(self, harness, ns):
        self.proc = start_process('controller_node', '--ros-args', '-r', f'__ns:=/{ns}')
        self.listener = Listener(harness, ns=f'/{ns}')
        self.listener.wait_for_stream(timeout=60.0)
        self.stream_pid = stream_pid(self.listener)

    def signal(self, sig):
        os.kill(self.stream_pid, sig)

    def stop(self):
        """SIGINT; return (exit code, stderr + stdout)."""
        self.signal(signal.SIGCONT)
        self.proc.send_signal(signal.SIGINT)
        out, err = self.proc.communicate(timeout=30)
        return self.proc.returncode, err + out


def span(listener, *request, **kwargs):
    """Return (t_start, t_end) ns of the plan a request gets accepted (fail with the reason)."""
    before = len(listener.rejection_reasons())
    poses = listener.plan(*request, **kwargs).plan.poses
    assert poses, f'refused: {listener.wait_reason(before)}'
    return stamp_ns(poses[0].header.stamp), stamp_ns(poses[-1].header.stamp)


def compare(*args):
    """Run the compare_run console script; return (exit code, stdout lines, stderr)."""
    done = subprocess.run([str(COMPARE_RUN), *map(str, args)], capture_output=True, text=True,
                          timeout=120)
    return done.returncode, done.stdout.splitlines(), done.stderr


def wait_until_ros_time(t_ns):
    """Wait until the system clock (the ROS time of the nodes) reaches t_ns."""
    while time.time_ns() < t_ns:
        time.sleep(min(0.01, max(0.0, (t_ns - time.time_ns()) / 1e9)))


def recorded(harness, tmp_path, ns, *params):
    """Start a recorder_node in ns (params: -p NAME:=VALUE) and a controller; (rec, ctl)."""
    recorder = Recorder(tmp_path, *params, ros_args=['-r', f'__ns:=/{ns}'])
    recorder.wait_for_line('recording primary_controller/*', timeout=60.0)
    controller = Controller(harness, ns)
    for topic in ('joint_states', 'planned_path', 'model_parameters', 'robot_description'):
        recorder.wait_for_line(f'subscribed to /{ns}/primary_controller/{topic}', timeout=60.0)
    return recorder, controller


def test_a_continuous_file_with_two_runs_says_so_and_names_run_index(harness, tmp_path):
    recorder, controller = recorded(harness, tmp_path, 'tworuns', 'split:=continuous',
                                    'run_tail_s:=0.2')
    try:
        listener = controller.listener
        a = span(listener, START, GOAL, 0.5)
        b = span(listener, GOAL, START, 0.5, start_ns=next_start_ns(a[1], 0.3, 1000.0))
        recorder.wait_for_line(f'run of t_start {b[0]} in ', timeout=60.0)
    finally:
        code, log = controller.stop()
        assert recorder.stop() == 0, recorder.output
    assert code == 0, log
    (session,) = tmp_path.rglob('session_*.mcap')
    for index, t_start in enumerate((a[0], b[0])):
        report = tmp_path / f'r{index}.json'
        code, out, err = compare(session, '--run-index', index, '--json', report)
        assert code in (0, 3), out + [err]    # 3: the loaded machine stalled the stream
        said = (f'run {index} of the 2 runs in the file (its plans in order): --run-index 0 to '
                '1 picks one')
        assert said in out, out
        facts = json.loads(report.read_text())['facts']
        assert (facts['run_index'], facts['runs_in_file']) == (index, 2)
        assert facts['samples_expected'] == 501
        if code == 0:
            assert out[-1].startswith('PASS'), out


ATTEMPTS = 5
TOPIC = '/headskip/primary_controller/joint_states'
DWELL_S = 4.0            # B's start after A's end: B answered late still leaves time to freeze
HEAD = re.compile(r'incomplete: \d+ of 1501 samples recorded; .*\(samples 0-(\d+)')
ONE_SKIP = re.compile(r'incomplete: \d+ of 1501 samples recorded; (\d+) samples skipped after '
                      r'a stall of (\d+) ms \(samples 0-(\d+)\)$')


def test_a_run_whose_first_samples_the_stream_skipped_says_the_stall(harness, tmp_path):
    """
    A (0.3 s), B queued 4 s after A's end (1.5 s); the stream frozen from A's end + 0.2 s.

    B's run opens 0.5 s before its t_start (its pre-roll) while the stream is silent; SIGCONT
    0.6 s into B: the stream skips what was due, and B's file holds no sample before that.
    The recorder saw the stream's last sample before the freeze (kept for late plans) and the
    first after it, with no publication in between: a skip after a ~4.4 s stall. Up to 5
    attempts: a B that the loaded machine stalled once more, or lost samples of, is recorded
    again (compare_run's first line is then the data's holes, not the recorder's report), and
    so is one whose plan was answered too late to freeze the stream before B's pre-roll, or
    whose file holds a sample stamped before t_start (due before the freeze, published at
    SIGCONT: issue 28, item 3), which bounds the hole as any other.
    """
    recorder, controller = recorded(harness, tmp_path, 'headskip',
                                    'topics:=[primary_controller/*]')
    found, said = None, []
    try:
        for _ in range(ATTEMPTS):
            found = _frozen_before_a_queued_run(controller, recorder, said)
            if found:
                break
    finally:
        code, log = controller.stop()
        assert recorder.stop() == 0, recorder.output
    assert code == 0, log
    assert found, said
    line, match = found
    skipped, stall_ms, last = (int(match.group(k)) for k in (1, 2, 3))
    assert last == skipped - 1 and 400 <= skipped <= 1500, line
    assert stall_ms >= 1300, line          # frozen from before B - 0.7 s to B + 0.6 s
    path = re.search(r'run file (\S+\.mcap) incomplete', line).group(1)
    detail = line.split(' incomplete: ', 1)[1]
    code, out, err = compare(path)
    assert code == 3, out + [err]
    assert out[0] == f'incomplete run: {detail} (recorder metadata)', out


def _frozen_before_a_queued_run(controller, recorder, said):
    """
    Run A then B queued after a dwell, the stream frozen from A's end + 0.2 s to B + 0.6 s.

    Return (B's report line, its ONE_SKIP match), or None when the attempt does not show it
    (said: why, one entry per attempt): B refused as in the past or answered too late to
    freeze the stream before its pre-roll (a loaded machine answered ~3 s late), or B's run
    with more holes than its head.
    """
    listener = controller.listener
    a = span(listener, START, GOAL, 0.3)
    before = len(listener.rejection_reasons())
    poses = listener.plan(GOAL, START, 1.5, start_ns=next_start_ns(a[1], DWELL_S, 1000.0))
    if not poses.plan.poses:
        said.append(f'B refused: {listener.wait_reason(before)}')
        wait_until_ros_time(a[1] + 100_000_000)
        return None
    b = stamp_ns(poses.plan.poses[0].header.stamp), stamp_ns(poses.plan.poses[-1].header.stamp)
    wait_until_ros_time(a[1] + 200_000_000)
    if time.time_ns() > b[0] - 700_000_000:
        said.append('B answered too late to freeze the stream before its pre-roll')
        wait_until_ros_time(b[1] + 100_000_000)
        return None
    controller.signal(signal.SIGSTOP)
    wait_until_ros_time(b[0] + 600_000_000)
    controller.signal(signal.SIGCONT)
    n = sum(x.startswith('B run:') for x in said) + 1      # B's report lines so far, this one
    line = recorder.wait_for_line(' of 1501 samples recorded', timeout=60.0, count=n)[n - 1]
    said.append(f'B run: {line}')
    path = re.search(r'run file (\S+\.mcap) (in)?complete', line).group(1)
    stamps = [stamp_ns(m.header.stamp) for _, m in read_messages(path, [TOPIC])[TOPIC]]
    if min(stamps, default=b[0]) < b[0]:
        # A sample due before the freeze, published at SIGCONT (issue 28, item 3): the file
        # has a sample before the hole, which bounds it as any hole; not this test's case.
        said.append('B file holds a sample stamped before t_start, written after the freeze')
        return None
    assert HEAD.search(line) and 'are missing' not in line, line   # was: the first N missing
    match = ONE_SKIP.search(line)
    return (line, match) if match else None


def head_cut_copy(src, dst, count, stall_ms):
    """
    Copy the demo run without its samples before sample `count` (the pre-roll's too).

    The controller's skip status of them is in the copy (a stall of stall_ms, first skipped
    50 ms before t_start); the sample after the hole keeps its receive time. Returns the
    status message.
    """
    said = []

    def rows_of(messages):
        t0 = plan_start(messages)
        for schema, channel, message in messages:
            if channel.topic == JOINT_STATES and sample_index(message, t0) < count:
                continue
            if channel.topic == '/diagnostics' and not said:
                data, text = skip_status(t0 - 50 * PERIOD_NS, t0 + (count - 1) * PERIOD_NS,
                                         count + 50, stall_ms)
                said.append(text)
                yield schema, channel, message.log_time, data, message.publish_time, 0
            yield schema, channel, message.log_time, message.data, message.publish_time, \
                message.sequence

    copy_mcap(src, dst, rows_of)
    return said[0]


def test_a_skipped_head_is_explained_by_the_controllers_skip_status(demo_run_dir, tmp_path):
    cut = tmp_path / 'head.mcap'
    said = head_cut_copy(demo_run_dir[1], cut, 300, 349)
    report = tmp_path / 'r.json'
    code, out, err = compare(cut, '--json', report)
    assert code == 3, out + [err]                                        # was 1
    assert out[0] == ('incomplete run: 300 samples skipped after a stall of 349 ms (samples '
                      f"0-299) (from the data; the controller's /diagnostics: {said})"), out
    assert out[-1].startswith('FAIL: 300 sample(s) missing, first: sample 0'), out
    holes = json.loads(report.read_text())['facts']['holes']
    assert holes == [{'first_sample': 0, 'samples': 300, 'kind': 'skipped', 'stall_ms': 349.0,
                      'diagnostics': said}]
