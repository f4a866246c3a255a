# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
idle_effort measured_gravity through a real controller_node: the idle command follows the arm.

The paper arm with gravity along -y, an effort command topic read back and a fake measured
publisher: the first effort command is G(q_measured); when the measured state moves (the arm
sags, say), the idle command becomes G of the new state (to 1e-9) while ~/joint_states keeps
the hold; when the publisher stops, the command falls back to G of the held q after
measured_state_max_age_s, with one WARN and the controller status at WARN on /diagnostics;
when it comes back, so does G(q_measured). The measured state going stale is said too (one
WARN, a 'measured state' status), and its coming back (INFO).
"""
import os
import threading
import time

import numpy as np
import pytest
from ros_harness import controller_status, effort_reader, Listener, start_process, wait_for
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.time import Time
from sensor_msgs.msg import JointState

from primary_controller.control.controller_config import default_parameters, load_config
from primary_controller.core.planner import holding_torque

GRAVITY = [0.0, -9.81, 0.0]
Q_HELD, Q_SAGGED, Q_BACK = [0.2, 1.2], [0.15, 1.25], [0.1, 1.3]
MAX_AGE_S = 1.0      # a loaded 2-core machine's hiccups stay under it


class MeasuredPublisher:
    """Publishes self.q at 100 Hz, stamped now, while self.on."""

    def __init__(self, node, topic, q):
        self.pub = node.create_publisher(JointState, topic, 10)
        self.node, self.q, self.on, self.running = node, q, True, True
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while self.running:
            if self.on:
                msg = JointState(name=['joint1', 'joint2'], position=self.q)
                msg.header.stamp = Time(
                    nanoseconds=self.node.get_clock().now().nanoseconds).to_msg()
                self.pub.publish(msg)
            time.sleep(0.01)

    def stop(self):
        self.running = False
        self.thread.join()


def gravity_of(q):
    model = load_config(dict(default_parameters(), gravity=GRAVITY).__getitem__).model
    return holding_torque(model, np.array(q))


def commands_reach(efforts, G, since, timeout, what):
    """Wait for an effort command equal to G (1e-9) after index since; return its index."""
    def found():
        for i in range(since, len(efforts)):
            if np.abs(np.array(efforts[i].data) - G).max() <= 1e-9:
                return i
        return None
    wait_for(lambda: found() is not None, timeout, what)
    return found()


@pytest.mark.timeout(120)
def test_the_idle_command_follows_the_measured_state_and_falls_back_when_it_stops(harness):
    ns = f'idle_gravity{os.getpid()}'
    probe, efforts = effort_reader(harness, ns)
    proc = start_process('controller_node', '--ros-args', '-r', f'__ns:=/{ns}',
                         '-p', 'effort_command_topic:=effort_controller/commands',
                         '-p', 'measured_joint_states_topic:=measured',
                         '-p', 'idle_effort:=measured_gravity',
                         '-p', f'measured_state_max_age_s:={MAX_AGE_S}',
                         '-p', f'gravity:={GRAVITY}')
    measured = MeasuredPublisher(probe, f'/{ns}/measured', Q_HELD)
    try:
        listener = Listener(harness, ns=f'/{ns}')
        wait_for(lambda: len(efforts) > 0, 30.0, 'the first effort command')
        G_held = gravity_of(Q_HELD)
        np.testing.assert_allclose(efforts[0].data, G_held, rtol=0, atol=1e-9)
        measured.q = Q_SAGGED
        sagged = commands_reach(efforts, gravity_of(Q_SAGGED), 0, 10.0, 'G(q_sagged)')
        count = listener.count()
        wait_for(lambda: listener.count() > count + 100, 10.0, 'more planned samples')
        held = np.array([m.position for m in listener.joint_states(count)])
        np.testing.assert_array_equal(held, [Q_HELD] * len(held))    # the plan's hold stays
        measured.on = False
        stopped = time.monotonic()
        fallback = commands_reach(efforts, G_held, sagged, 10.0, 'the fallback to G(q_held)')
        assert time.monotonic() - stopped >= MAX_AGE_S - 0.05
        wait_for(lambda: controller_status(listener).get('idle_effort', '').startswith(
            'hold (measured_gravity fallback'), 5.0, 'the fallback on /diagnostics')
        with listener.lock:
            last = [s for s in listener.diag if s.name.endswith(': controller')][-1]
        assert last.level == DiagnosticStatus.WARN, last
        wait_for(lambda: any(s.name.endswith(': measured state') and s.level ==
                             DiagnosticStatus.WARN and 'went stale' in s.message
                             for s in list(listener.diag)), 5.0, 'the stale state on /diagnostics')
        measured.q, measured.on = Q_BACK, True
        commands_reach(efforts, gravity_of(Q_BACK), fallback, 10.0, 'G(q_back)')
    finally:
        measured.stop()
        proc.send_signal(2)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err[-3000:]
    assert err.count('the idle effort command falls back to the hold') == 1, err[-3000:]
    back = [line for line in err.splitlines() if 'the idle effort command is G of the' in line]
    assert len(back) == 1 and back[0].startswith('[INFO]'), err[-3000:]   # once, when back
    stale = [line for line in err.splitlines() if 'went stale' in line]
    assert len(stale) == 1 and stale[0].startswith('[WARN]'), err[-3000:]
    assert 'is fresh again' in err, err[-3000:]
