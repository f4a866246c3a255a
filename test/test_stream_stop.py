# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Ctrl-C with the stream process frozen: the configured stop command still reaches the effort topic.

A real `controller_node` (PUMA 560, effort_command_topic set) runs a motion; its stream process
is frozen with SIGSTOP, then the controller gets SIGINT. The controller does not wait for an
answer that cannot come: it resumes the stream (SIGCONT), which drops the rows that came due
meanwhile and publishes the configured stop command as its last message, and says in one line
that the stream was not answering. The exit time is measured against a generous guard only
(the old wait of 3 s before a kill, which left a mid-motion torque on the topic, fails it).
"""
import os
import signal
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from ros_harness import (gone, Listener, stamp_ns, start_logged, stream_pid, wait_for)
from std_msgs.msg import Float64MultiArray

from primary_controller.control.controller_config import config_from_file
from primary_controller.core.planner import holding_torque, tip_pose
from primary_controller.paths import config_file
from primary_controller.ros.messages import RawTopics
from primary_controller.ros.plan_client import build_request
from test_stream_process import LINK_QOS, settled

# Guards, not figures (`make bench`): the old stop waited 3 s for the frozen stream, then
# killed it; the controller's own teardown after the stream is gone varies with the load.
STREAM_GUARD_S = 2.0     # SIGINT -> the stream process has exited
EXIT_GUARD_S = 5.0       # SIGINT -> the controller has exited


def frozen_stop(harness, tmp_path, ns, stop_command, wait_stall=True):
    """
    Run the scenario; return (exit code, took, log text, effort RawTopics, listener, model).

    took: s from SIGINT to the stream process's end, and to the controller's exit.
    wait_stall: SIGINT once the stall is said; else at once after the SIGSTOP.
    """
    import rclpy
    effort_topic = f'/{ns}/effort_controller/commands'
    proc, log = start_logged(tmp_path, 'controller', 'controller_node', '--ros-args', '-r',
                             f'__ns:=/{ns}', '--params-file', str(config_file('puma560.yaml')),
                             '-p', f'effort_command_topic:={effort_topic}',
                             '-p', f'effort_stop_command:={stop_command}')
    try:
        node = rclpy.create_node(f'effort_listener_{stop_command}', context=harness.context)
        harness.add(node, events=True)
        effort = RawTopics(node, (('effort', Float64MultiArray, effort_topic),), LINK_QOS)
        listener = Listener(harness, ns=f'/{ns}')
        listener.wait_for_stream(timeout=30.0)
        wait_for(lambda: effort.count('effort') > 20, 20.0, 'no effort commands')
        pid = stream_pid(listener)
        model = config_from_file(config_file('puma560.yaml')).model
        q0 = np.array(listener.joint_states(listener.count() - 1)[0].position)
        x0 = tip_pose(model, q0)[0]
        response = listener.call(listener.plan_client,      # a loaded machine answers late
                                 build_request(x0, x0 + [0.05, 0.0, -0.05], 3.0), timeout=60.0)
        t_start = stamp_ns(response.plan.poses[0].header.stamp)
        wait_for(lambda: stamp_ns(listener.joint_states(listener.count() - 1)[0].header.stamp)
                 > t_start + 500_000_000, 20.0, 'no motion')
        os.kill(pid, signal.SIGSTOP)
        with listener.lock:
            before = len(listener.diag)
        if wait_stall:
            wait_for(lambda: any(s.level == DiagnosticStatus.ERROR and 'stalled' in s.message
                                 for s in listener.diag[before:]), 20.0, 'no stall said')
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        while not gone(pid) and proc.poll() is None:
            time.sleep(0.005)
        stream_end = time.monotonic() - t0
        code = proc.wait(timeout=30)
        took = stream_end, time.monotonic() - t0
        settled(effort, 'effort')
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        log.close()
    return code, took, (tmp_path / 'controller.log').read_text(), effort, listener, model


@pytest.mark.parametrize('stop_command', ['hold', 'zero'])
def test_sigint_with_the_stream_frozen_ends_with_the_stop_command(harness, tmp_path, stop_command):
    """
    The effort topic's last message is the stop command: zeros, or G(q) of the last sample.

    'hold': the holding torque of the last joint_states sample out (not the mid-motion Q of
    the message before it); one WARN says the stream was not answering; the stream process
    ends and the controller exits (0) within their guards.
    """
    ns = f'frozen_{stop_command}'
    code, took, text, effort, listener, model = frozen_stop(harness, tmp_path, ns, stop_command)
    assert code == 0, text
    before, last = (np.array(m.data) for m in effort.messages('effort',
                                                              effort.count('effort') - 2))
    if stop_command == 'zero':
        np.testing.assert_array_equal(last, np.zeros(6))
    else:
        q = np.array(listener.joint_states(listener.count() - 1)[0].position)
        np.testing.assert_allclose(last, holding_torque(model, q), rtol=0, atol=1e-9)
    assert not np.allclose(before, last, atol=1e-3)        # the message before: mid-motion Q
    said = [line for line in text.splitlines() if 'was not answering' in line]
    assert len(said) == 1 and said[0].startswith('[WARN]'), text
    assert took[0] < STREAM_GUARD_S and took[1] < EXIT_GUARD_S, (took, text)


def test_sigint_at_once_after_a_freeze_mid_motion_ends_within_the_guards(harness, tmp_path):
    """
    SIGINT before the watchdog saw the freeze: the stop-first path tries the frozen stream.

    It waits only EXIT_STOP_REPLY_S for it (the ~/stop's 2 s would have held the exit ~3.5 s),
    then the frozen stream is resumed and ends with the stop command as ever.
    """
    code, took, text, _, _, _ = frozen_stop(harness, tmp_path, 'frozen_at_once', 'zero',
                                            wait_stall=False)
    assert code == 0, text
    assert took[0] < STREAM_GUARD_S and took[1] < EXIT_GUARD_S, (took, text)
