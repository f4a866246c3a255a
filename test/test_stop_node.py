# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
~/stop through a real controller_node: a running motion to rest, the queued one never runs.

Read back on ~/joint_states: the motion's samples up to the cut, then a deceleration whose
velocities reach 0 within stop_time, without a position or velocity jump, every torque step
within max_effort_rate (the plans' and the stop's: a bound under the stop's is said); the
motion queued behind it never starts; a plan from the rest state is accepted; idle, a stop is
"already at rest"; a stop with the stream frozen is refused in time and never runs later;
Ctrl-C mid-motion stops first and announces the stop on ~/stops.
"""
import os
import re
import signal
import time

import numpy as np
import pytest
from ros_harness import Listener, stamp_ns, start_process, stream_pid, wait_past
from std_msgs.msg import String
from std_srvs.srv import Trigger

from primary_controller.core.planner import tip_pose
from primary_controller.control.controller_config import config_from_file
from primary_controller.recording.stops import read_stop
from primary_controller.ros.controller_topics import STOPS_QOS

START, GOAL = (0.5, 0.3), (0.5, 0.5)
PERIOD_NS = 1_000_000
STOP_TIME_S = 0.4
EFFORT_RATE = (10.0, 1.0)   # max_effort_rate, N m/s: the lines need 0.28 and 2.2, stops ~4.8


@pytest.mark.timeout(120)
def test_a_stop_mid_motion_comes_to_rest_and_the_queued_motion_never_runs(harness):
    ns = f'stopper{os.getpid()}'
    proc = start_process('controller_node', '--ros-args', '-r', f'__ns:=/{ns}',
                         '-p', f'stop_time:={STOP_TIME_S}',
                         '-p', f'max_effort_rate:={list(EFFORT_RATE)}')
    try:
        listener = Listener(harness, ns=f'/{ns}')
        stop = listener.node.create_client(Trigger, f'/{ns}/primary_controller/stop')
        listener.wait_for_stream(timeout=30.0)
        idle = listener.call(stop, Trigger.Request())
        assert idle.success and idle.message == 'already at rest', idle.message
        first = listener.plan(START, GOAL, 4.0)
        assert first.plan.poses, listener.rejection_reasons()
        t_start = stamp_ns(first.plan.poses[0].header.stamp)
        t_end = stamp_ns(first.plan.poses[-1].header.stamp)
        queued = listener.plan(GOAL, START, 2.0, start_ns=t_end)
        assert queued.plan.poses, listener.rejection_reasons()
        wait_past(t_start + 1_500_000_000, 30.0, 'the motion did not run 1.5 s')
        answer = listener.call(stop, Trigger.Request())
        assert answer.success and '1 queued motion withdrawn' in answer.message, answer.message
        assert 'max_effort_rate' not in answer.message, answer.message
        found = re.search(r'stopping from (\d+)\.(\d{9}) s: at rest at (\d+)\.(\d{9}) s',
                          answer.message)
        cut_ns, rest_ns = (int(found[1]) * 10**9 + int(found[2]),
                           int(found[3]) * 10**9 + int(found[4]))
        assert 0 < rest_ns - cut_ns <= STOP_TIME_S * 1e9
        wait_past(t_end + 1_500_000_000, 30.0, 'the time of both motions did not pass')
        messages = listener.joint_states()
        stamps = np.array([stamp_ns(m.header.stamp) for m in messages])
        q = np.array([m.position for m in messages])
        dq = np.array([m.velocity for m in messages])
        during = (stamps >= t_start) & (stamps <= t_end + 1_000_000_000)
        assert np.all(np.diff(stamps[during]) == PERIOD_NS)     # no hole, no repeat
        moving = np.nonzero(np.abs(dq[during]).max(axis=1) > 0)[0]
        last_moving = stamps[during][moving[-1]]
        assert cut_ns < last_moving < rest_ns, (cut_ns, last_moving, rest_ns)   # at rest then
        rest = q[during][-1]
        np.testing.assert_array_equal(dq[during][-1], 0.0)
        assert np.abs(np.diff(q[during], axis=0)).max() < 2e-3        # no position jump
        assert np.abs(np.diff(dq[during], axis=0)).max() < 0.05        # no velocity jump
        Q = np.array([m.effort for m in messages])[during]
        steps = np.abs(np.diff(Q, axis=0)).max(axis=0) * 1e9 / PERIOD_NS
        assert np.all(steps <= EFFORT_RATE), steps       # N m/s: the stop's too (~4.8, 0.47)
        np.testing.assert_allclose(q[during][stamps[during] > last_moving], [rest] * int(
            np.sum(stamps[during] > last_moving)), rtol=0, atol=0)   # held, the queue gone
        model = config_from_file().model
        x_rest = tip_pose(model, rest)[0]
        assert 0.3 < x_rest[1] < 0.5           # stopped on the way, not at the goal
        after = listener.plan(tuple(x_rest[:2]), START, 2.0)
        assert after.plan.poses, listener.rejection_reasons()
    finally:
        proc.send_signal(2)
        out, err = proc.communicate(timeout=30)
    assert 'stop: stopping from ' in err, err[-3000:]


def interrupted_mid_motion(listener, proc, again_after_s=None):
    """SIGINT 1 s into a 4 s line (again again_after_s later): (t_start, stderr, s to exit)."""
    answer = listener.plan(START, GOAL, 4.0)
    assert answer.plan.poses, listener.rejection_reasons()
    t_start = stamp_ns(answer.plan.poses[0].header.stamp)
    wait_past(t_start + 1_000_000_000, 30.0, 'the motion did not run 1 s')
    proc.send_signal(2)
    if again_after_s is not None:
        time.sleep(again_after_s)
        proc.send_signal(2)
    asked = time.monotonic()
    _, err = proc.communicate(timeout=30)
    took = time.monotonic() - asked
    assert proc.returncode == 0 and 'Traceback' not in err, err[-3000:]
    assert 'stopping mid-motion: stopping from ' in err, err[-3000:]
    return t_start, err, took


@pytest.mark.timeout(120)
def test_ctrl_c_mid_motion_stops_it_first_then_ends_the_stream_at_rest(harness):
    """SIGINT 1 s into a 4 s motion: the stop's deceleration is streamed, then exit 0."""
    ns = f'sigint_stop{os.getpid()}'
    proc = start_process('controller_node', '--ros-args', '-r', f'__ns:=/{ns}',
                         '-p', f'stop_time:={STOP_TIME_S}')
    try:
        listener = Listener(harness, ns=f'/{ns}')
        stops = []
        listener.node.create_subscription(String, f'/{ns}/primary_controller/stops',
                                          stops.append, STOPS_QOS)
        listener.wait_for_stream(timeout=30.0)
        t_start, err, took = interrupted_mid_motion(listener, proc)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert took < 2.0 + STOP_TIME_S, took
    time.sleep(0.3)                        # the listener's last samples
    messages = [m for m in listener.joint_states() if stamp_ns(m.header.stamp) >= t_start]
    dq = np.array([m.velocity for m in messages])
    stamps = np.array([stamp_ns(m.header.stamp) for m in messages])
    assert np.all(np.diff(stamps) == PERIOD_NS)
    np.testing.assert_array_equal(dq[-1], 0.0)              # the stream ended at rest
    assert np.abs(np.diff(dq, axis=0)).max() < 0.05          # decelerated, no jump
    found = re.search(r'stopping mid-motion: stopping from \d+\.\d{9} s: at rest at '
                      r'(\d+)\.(\d{9}) s', err)
    rest_ns = int(found[1]) * 10**9 + int(found[2])
    assert stamps[-1] >= rest_ns            # the stream ended after the rest, not mid-stop
    # Announced on ~/stops with the context still up (rclpy's handler shut it down first).
    assert 'not announced on ~/stops' not in err, err[-3000:]
    (record,) = [read_stop(m.data) for m in stops]
    assert record.t_start_ns == t_start and record.rest_ns == rest_ns, record


@pytest.mark.timeout(120)
def test_a_stop_while_the_stream_is_frozen_is_refused_in_time_and_never_runs_later(harness):
    """
    SIGSTOP of the stream 1 s into a 4 s motion, then ~/stop: refused within the deadline.

    The answer comes within 2 s (the stop's deadline 0.5 s, the link's grace, the withdrawal)
    and says the stream did not take it; after SIGCONT the stop does not happen late:
    the motion goes on (late samples skipped) to its goal and its own end.
    """
    ns = f'frozen_stop{os.getpid()}'
    proc = start_process('controller_node', '--ros-args', '-r', f'__ns:=/{ns}',
                         '-p', f'stop_time:={STOP_TIME_S}')
    pid = None
    try:
        listener = Listener(harness, ns=f'/{ns}')
        stop = listener.node.create_client(Trigger, f'/{ns}/primary_controller/stop')
        listener.wait_for_stream(timeout=30.0)
        assert listener.call(stop, Trigger.Request()).success     # its first call's pause here
        pid = stream_pid(listener)
        answer = listener.plan(START, GOAL, 4.0)
        assert answer.plan.poses, listener.rejection_reasons()
        t_start = stamp_ns(answer.plan.poses[0].header.stamp)
        t_end = stamp_ns(answer.plan.poses[-1].header.stamp)
        wait_past(t_start + 1_000_000_000, 30.0, 'the motion did not run 1 s')
        os.kill(pid, signal.SIGSTOP)
        asked = time.monotonic()
        refused = listener.call(stop, Trigger.Request())
        took = time.monotonic() - asked
        os.kill(pid, signal.SIGCONT)
        print(f'answered in {took:.2f} s: {refused.message}')
        assert not refused.success and refused.message.startswith('stop refused: '), refused
        assert took < 2.0, (took, refused.message)
        wait_past(t_end + 1_000_000_000, 30.0, 'the motion did not end')
        messages = [m for m in listener.joint_states() if stamp_ns(m.header.stamp) >= t_start]
        stamps = np.array([stamp_ns(m.header.stamp) for m in messages])
        dq = np.array([m.velocity for m in messages])
        moving = stamps[np.abs(dq).max(axis=1) > 0]
        assert moving[-1] > t_end - 50 * PERIOD_NS, (moving[-1], t_end)   # to its own end
        x_rest = tip_pose(config_from_file().model, np.array(messages[-1].position))[0]
        np.testing.assert_allclose(x_rest[:2], GOAL, rtol=0, atol=1e-6)   # at the goal
    finally:
        if pid is not None:
            os.kill(pid, signal.SIGCONT)
        proc.send_signal(2)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err[-3000:]


@pytest.mark.timeout(120)
def test_a_second_ctrl_c_ends_the_wait_for_rest_at_once(harness):
    """stop_time 3 s: the first SIGINT starts the stop, a second one 0.3 s later ends it all."""
    ns = f'twice_int{os.getpid()}'
    proc = start_process('controller_node', '--ros-args', '-r', f'__ns:=/{ns}',
                         '-p', 'stop_time:=3.0')
    try:
        listener = Listener(harness, ns=f'/{ns}')
        listener.wait_for_stream(timeout=30.0)
        _, _, took = interrupted_mid_motion(listener, proc, again_after_s=0.3)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert took < 2.0, took               # not the 3 s stop's rest
