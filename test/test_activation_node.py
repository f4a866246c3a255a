# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A real controller_node with a measured topic commands nothing before it holds a measured state.

The paper arm with gravity along -y (so that the holding torque is not zero), an effort
command topic read back and a fake measured publisher: no effort command while no measured
state came (the planned ~/joint_states flow, plans are refused 'inactive'); the first effort
command is G(q_measured) to 1e-9 and the stream holds exactly q_measured; a node stopped
before any measured state sends no last command either.
"""
import os
import threading
import time

import numpy as np
import pytest
from ros_harness import effort_reader, Listener, start_process, wait_for
from rclpy.time import Time
from sensor_msgs.msg import JointState

from primary_controller.control.controller_config import default_parameters, load_config
from primary_controller.core.planner import holding_torque

GRAVITY = [0.0, -9.81, 0.0]
Q_MEASURED = [0.2, 1.2]


def controller(ns):
    return start_process('controller_node', '--ros-args', '-r', f'__ns:=/{ns}',
                         '-p', 'effort_command_topic:=effort_controller/commands',
                         '-p', 'measured_joint_states_topic:=measured',
                         '-p', f'gravity:={GRAVITY}')


class MeasuredPublisher:
    """Publishes Q_MEASURED at 100 Hz, stamped now, until stopped."""

    def __init__(self, node, topic, age_s=0.0):
        self.pub = node.create_publisher(JointState, topic, 10)
        self.node, self.running, self.age_ns = node, True, int(age_s * 1e9)
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while self.running:
            msg = JointState(name=['joint1', 'joint2'], position=Q_MEASURED)
            msg.header.stamp = Time(nanoseconds=self.node.get_clock().now().nanoseconds
                                    - self.age_ns).to_msg()
            self.pub.publish(msg)
            time.sleep(0.01)

    def stop(self):
        self.running = False
        self.thread.join()


@pytest.mark.timeout(120)
def test_no_effort_command_before_the_measured_state_and_the_first_is_its_gravity(harness):
    ns = f'activate{os.getpid()}'
    probe, efforts = effort_reader(harness, ns)
    proc = controller(ns)
    measured = None
    try:
        listener = Listener(harness, ns=f'/{ns}')
        listener.wait_for_stream(n=1000, timeout=30.0)      # a second of planned samples
        assert efforts == []
        answer = listener.plan((0.5, 0.3), (0.5, 0.5), 1.0)
        assert list(answer.plan.poses) == []
        assert listener.rejection_reasons()[-1].startswith('inactive: no measured state on '
                                                           f'/{ns}/measured held yet')
        measured = MeasuredPublisher(probe, f'/{ns}/measured')
        wait_for(lambda: len(efforts) > 0, 20.0, 'the first effort command')
        values = dict(default_parameters(), gravity=GRAVITY)
        model = load_config(values.__getitem__).model
        G = holding_torque(model, np.array(Q_MEASURED))
        assert np.abs(G).max() > 1.0
        np.testing.assert_allclose(efforts[0].data, G, rtol=0, atol=1e-9)
        count = listener.count()
        wait_for(lambda: listener.count() > count + 200, 10.0, 'the stream after activation')
        held = np.array([m.position for m in listener.joint_states(count + 100)])
        np.testing.assert_array_equal(held, [Q_MEASURED] * len(held))
    finally:
        if measured is not None:
            measured.stop()
        proc.send_signal(2)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err[-3000:]
    assert 'active: holding the state measured on' in err, err[-3000:]


@pytest.mark.timeout(120)
def test_a_node_stopped_before_any_measured_state_sends_no_effort_command_at_all(harness):
    ns = f'never_active{os.getpid()}'
    _, efforts = effort_reader(harness, ns)
    proc = controller(ns)
    try:
        listener = Listener(harness, ns=f'/{ns}')
        listener.wait_for_stream(n=500, timeout=30.0)
    finally:
        proc.send_signal(2)
        out, err = proc.communicate(timeout=30)
    time.sleep(0.5)
    assert proc.returncode == 0, err[-3000:]
    assert efforts == [] and 'the effort commands were off' in err, err[-3000:]


@pytest.mark.timeout(120)
def test_stale_measured_states_keep_it_inactive_and_its_services_answering(harness):
    """Autostart polls for a fresh state without blocking the node: a plan is refused at once."""
    ns = f'stale{os.getpid()}'
    probe, efforts = effort_reader(harness, ns)
    proc = controller(ns)
    measured = MeasuredPublisher(probe, f'/{ns}/measured', age_s=10.0)
    try:
        listener = Listener(harness, ns=f'/{ns}')
        listener.wait_for_stream(n=500, timeout=30.0)
        time.sleep(1.0)                       # many polls of the stale state
        asked = time.monotonic()
        assert list(listener.plan((0.5, 0.3), (0.5, 0.5), 1.0).plan.poses) == []
        assert time.monotonic() - asked < 5.0            # not behind a 5 s activation wait
        assert listener.rejection_reasons()[-1].startswith('inactive: no measured state')
        assert efforts == []
    finally:
        measured.stop()
        proc.send_signal(2)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0 and 'activate refused' not in err, err[-3000:]
