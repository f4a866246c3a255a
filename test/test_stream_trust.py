# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Trust the stream: what it publishes is what the controller believes; a stall is reported.

The stream process of a real `controller_node` is frozen with SIGSTOP and let go with SIGCONT,
as a stalled VM or an overloaded machine would do to it:

- a request during the freeze is answered, and a refusal is true: the stream never runs it;
- the watchdog says ERROR within 2 s, plans are refused while the freeze lasts, and a WARN
  with the stall count says when it is over;
- after a stall in a motion the late samples are skipped, not replayed, and the skip is said;
  the recorder calls that run incomplete and compare_run fails it (exit 3), never PASS;
- the next plan starts from what the stream holds, whatever the controller believed;
- Ctrl-C during a long check ends the node at once; a second node of the same name is refused.
"""
import math
import os
import re
import signal
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.srv import GetPlan
from ros_harness import (Listener, stamp_ns, start_process, stream_pid, wait_for)

from primary_controller.core.planner import tip_pose
from primary_controller.ros.controller_node import PrimaryController
from primary_controller.ros.plan_client import build_request

START, GOAL = (0.5, 0.3), (0.5, 0.5)
Q_START = [0.0, math.pi / 2]
PERIOD_NS = 1_000_000


class Controller:
    """A controller_node process in a namespace of its own, its listener and its stream pid."""

    def __init__(self, harness, ns, *params):
        args = [x for p in params for x in ('-p', p)]
        self.proc = start_process('controller_node', '--ros-args', '-r', f'__ns:=/{ns}', *args)
        self.listener = Listener(harness, ns=f'/{ns}')
        self.listener.wait_for_stream(timeout=20.0)
        self.stream_pid = stream_pid(self.listener)

    def freeze(self):
        os.kill(self.stream_pid, signal.SIGSTOP)

    def thaw(self):
        os.kill(self.stream_pid, signal.SIGCONT)

    def stream_statuses(self, level):
        with self.listener.lock:
            return [s for s in self.listener.diag
                    if s.name.endswith(': stream') and s.level == level]

    def stop(self):
        """SIGINT; return (exit code, stderr + stdout)."""
        self.thaw()
        self.proc.send_signal(signal.SIGINT)
        out, err = self.proc.communicate(timeout=20)
        return self.proc.returncode, err + out


def positions(messages):
    return np.array([m.position for m in messages])


def test_a_plan_refused_during_a_freeze_never_runs_when_the_stream_resumes(harness):
    """
    The request reaches a frozen stream (the watchdog is made slow, so the controller sends it).

    Answer after the command's deadline and its withdrawal: rejected, and true: after SIGCONT
    the stream holds the start for 2 s (it used to run the plan nobody accepted: 0.56 rad), and
    the next plan starts from there.
    """
    controller = Controller(harness, 'ghost', 'stream_stall_s:=30.0')
    listener = controller.listener
    try:
        before = len(listener.rejection_reasons())
        controller.freeze()
        response = listener.plan(START, GOAL, 1.15)
        reason = listener.wait_reason(before)
        controller.thaw()
        assert list(response.plan.poses) == []
        assert 'did not answer in 2 s; the command was withdrawn' in reason, reason
        first = listener.count()
        time.sleep(2.0)
        held = positions(listener.joint_states(first))
        assert len(held) > 1000
        np.testing.assert_array_equal(held, [Q_START] * len(held))
        response = listener.plan(START, GOAL, 0.3)
        assert len(response.plan.poses) == 301
    finally:
        code, log = controller.stop()
    assert code == 0, log


def test_a_frozen_stream_is_an_error_within_2_s_and_a_warning_when_it_ticks_again(harness):
    controller = Controller(harness, 'stall')
    listener = controller.listener
    try:
        controller.freeze()
        frozen = time.monotonic()
        wait_for(lambda: controller.stream_statuses(DiagnosticStatus.ERROR), 2.0,
                 'no ERROR stream status within 2 s of the freeze')
        (error, *_) = controller.stream_statuses(DiagnosticStatus.ERROR)
        assert error.message.startswith('stream stalled for '), error.message
        before = len(listener.rejection_reasons())
        asked = time.monotonic()
        assert list(listener.plan(START, GOAL, 1.15).plan.poses) == []
        assert time.monotonic() - asked < 1.0              # refused at once, not after 2 s
        assert listener.wait_reason(before).startswith('stream stalled for ')
        time.sleep(max(0.0, frozen + 1.0 - time.monotonic()))
        controller.thaw()
        wait_for(lambda: any('recovered after a stall' in s.message
                             for s in controller.stream_statuses(DiagnosticStatus.WARN)),
                 5.0, 'no WARN stream status after the stall')
        (recovered,) = [s for s in controller.stream_statuses(DiagnosticStatus.WARN)
                        if 'recovered after a stall' in s.message]
        values = {kv.key: kv.value for kv in recovered.values}
        assert values['stalls'] == '1' and float(values['stall_ms']) >= 900.0, values
        assert len(listener.plan(START, GOAL, 0.3).plan.poses) == 301
    finally:
        code, log = controller.stop()
    assert code == 0, log


def test_a_stall_in_a_motion_skips_its_late_samples_and_says_how_many(harness):
    """
    SIGSTOP 0.5 s into a 2 s motion, SIGCONT 0.6 s later: no 600 samples in a burst.

    The stamps jump over a hole (the samples due while frozen), each sample once, the motion
    ends at its planned end and goal; /diagnostics says how many were skipped.
    """
    controller = Controller(harness, 'skip')
    listener = controller.listener
    try:
        first = listener.count()
        response = listener.plan(START, GOAL, 2.0)
        t_start = stamp_ns(response.plan.poses[0].header.stamp)
        t_end = stamp_ns(response.plan.poses[-1].header.stamp)
        # By the clock the stamps are on, not by what the listener got: a loaded listener is
        # behind, and a freeze after the motion's end left no hole in it (a fresh-clone run).
        while time.time_ns() < t_start + 500_000_000:
            time.sleep(0.001)
        controller.freeze()
        time.sleep(0.6)
        controller.thaw()
        wait_for(lambda: any(stamp_ns(m.header.stamp) >= t_end + 50 * PERIOD_NS
                             for m in listener.joint_states(max(first, listener.count() - 5))),
                 10.0, 'the motion did not end')
        run = [m for m in listener.joint_states(first)
               if t_start <= stamp_ns(m.header.stamp) <= t_end]
        stamps = np.array([stamp_ns(m.header.stamp) for m in run])
        steps = np.diff(stamps)
        assert np.all(steps > 0) and np.all(steps % PERIOD_NS == 0)       # once, in order
        assert np.count_nonzero(steps != PERIOD_NS) == 1                  # one hole
        skipped = int(steps.max() // PERIOD_NS) - 1
        assert 450 <= skipped <= 700, skipped
        assert stamps[-1] == t_end
        np.testing.assert_allclose(run[-1].velocity, [0.0, 0.0], atol=1e-12)
        wait_for(lambda: controller.stream_statuses(DiagnosticStatus.WARN), 5.0,
                 'no WARN about the skip')
        # The skip of this motion's hole (a loaded machine may stall the idle hold around it
        # too: another WARN, outside the motion).
        skips = [s for s in controller.stream_statuses(DiagnosticStatus.WARN)
                 if s.message.startswith('skipped ')]
        found = [s for s in skips if t_start <= int(
            {kv.key: kv.value for kv in s.values}['first_skipped_ns']) <= t_end]
        assert len(found) == 1, [s.message for s in skips]
        values = {kv.key: kv.value for kv in found[0].values}
        skip = found[0]
        assert int(values['skipped_samples']) == skipped, (values, skipped)
        assert skip.message.startswith(f'skipped {skipped} samples after a stall of ')
    finally:
        code, log = controller.stop()
    assert code == 0, log


def test_a_run_with_a_stall_longer_than_the_skip_limit_is_incomplete_never_pass(
        harness, tmp_path, capsys):
    """A real recorder beside the frozen stream: the run's report and compare_run say why."""
    from test_recorder_support import Recorder
    from primary_controller.review import compare_run
    recorder = Recorder(tmp_path, ros_args=['-r', '__ns:=/skiprec'])
    controller = None
    try:
        recorder.wait_for_line('recording primary_controller/*', timeout=60.0)
        controller = Controller(harness, 'skiprec')
        recorder.wait_for_line('subscribed to /skiprec/primary_controller/joint_states',
                               timeout=60.0)
        listener = controller.listener
        # 4 s, so that the freeze lands inside the motion though this process's listener lags
        # the stream (a loaded run's listener saw t_start + 0.4 s after the 1.5 s motion ended).
        response = listener.plan(START, GOAL, 4.0)
        t_start = stamp_ns(response.plan.poses[0].header.stamp)
        while not listener.count() or stamp_ns(
                listener.joint_states(listener.count() - 1)[0].header.stamp) < t_start + 4e8:
            time.sleep(0.005)
        controller.freeze()
        time.sleep(0.4)                     # 400 periods: beyond max_late_periods (100)
        controller.thaw()
        (line,) = recorder.wait_for_line(' incomplete: ', timeout=30.0)
        assert ' of 4001 samples recorded; ' in line, line
        # 'after a stall of 403 ms', or 'after 2 stalls (the longest 403 ms)' when the loaded
        # machine (or a reader matching late, README "Benchmarks") stalled the stream too.
        assert re.search(r'samples skipped after (a stall of|\d+ stalls \(the longest) '
                         r'(39\d|4\d\d|[5-9]\d\d|\d{4,}) ms', line), line
    finally:
        if controller is not None:
            code, log = controller.stop()
            assert code == 0, log
        assert recorder.stop() == 0, recorder.output
    (bag,) = [p for p in tmp_path.rglob('*.mcap')]
    capsys.readouterr()
    assert compare_run.main([str(bag)]) == 3
    out = capsys.readouterr().out
    first = out.splitlines()[0]
    assert first.startswith('incomplete run: ') and re.search(
        r'skipped after (a stall of|\d+ stalls \(the longest) ', first), out
    assert 'PASS' not in out


def test_the_next_plan_starts_from_what_the_stream_holds(harness, capfd):
    """
    The controller believes something else than the stream holds (as after a lost answer).

    The stream's word wins, with a WARN: a plan from the stream's pose is accepted, one from
    the controller's belief is refused as not the current pose.
    """
    node = harness.add(PrimaryController(context=harness.context, namespace='belief'))
    listener = Listener(harness, ns='/belief')
    listener.wait_for_stream()
    wrong = np.array([0.3, 1.2])
    believed_pose = tuple(tip_pose(node.model, wrong)[0][:2])
    with node.lock:
        node.held_q = wrong.copy()
    capfd.readouterr()
    before = len(listener.rejection_reasons())
    assert list(listener.plan(believed_pose, GOAL, 0.3).plan.poses) == []
    assert 'is not the current end-effector position (0.5, 0.3, 0) m' in \
        listener.wait_reason(before)
    err = capfd.readouterr().err
    assert ('the stream holds q = (0, 1.5708), the controller believed (0.3, 1.2): planning '
            'from what the stream holds') in err, err
    with node.lock:
        node.held_q = wrong.copy()
    response = listener.plan(START, (0.5, 0.31), 0.3)   # from where the stream is: accepted
    assert len(response.plan.poses) == 301
    np.testing.assert_allclose(response.plan.poses[0].pose.position.y, 0.3, atol=1e-12)


def test_sigint_during_a_long_check_ends_the_node_at_once(harness):
    """A 600 s check (limits raised); SIGINT 3 s into it: the node is gone within 2 s (14.9 s)."""
    proc = start_process('controller_node', '--ros-args', '-r', '__ns:=/longint', '-p',
                         'max_duration:=3600.0', '-p', 'max_plan_memory_mb:=20000.0')
    listener = Listener(harness, ns='/longint')
    try:
        listener.wait_for_stream(timeout=20.0)
        client = listener.node.create_client(GetPlan, '/longint/primary_controller/'
                                             'check_trajectory')
        assert client.wait_for_service(timeout_sec=20.0)
        time.sleep(0.5)
        client.call_async(build_request(START, GOAL, 600.0))
        time.sleep(3.0)
        interrupted = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        took = time.monotonic() - interrupted
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert took <= 2.0, f'the node took {took:.2f} s to end after SIGINT'
    assert 'Traceback' not in err + out


def test_a_second_controller_of_the_same_name_is_refused_with_one_line(harness):
    first = Controller(harness, 'twice')
    try:
        second = start_process('controller_node', '--ros-args', '-r', '__ns:=/twice')
        out, err = second.communicate(timeout=30)
        assert second.returncode == 2, err
        lines = [line for line in err.splitlines() if line.strip()]
        expected = (f'a node named /twice/primary_controller already runs in ROS_DOMAIN_ID '
                    f'{os.environ["ROS_DOMAIN_ID"]} (pid {first.proc.pid}, lifecycle state '
                    'active)')
        assert len(lines) == 1 and expected in lines[0], err
        assert len(first.listener.plan(START, GOAL, 0.3).plan.poses) == 301   # unharmed
    finally:
        code, log = first.stop()
    assert code == 0, log
