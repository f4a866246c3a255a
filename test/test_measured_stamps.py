# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The measured state's header.stamp and shape, through the controller node as a bring-up meets it.

A joint_state_broadcaster-like publisher stamps its JointState 10 s in the past, zero, 100 s in
the future, then sends names and positions of different lengths: each plan is refused in one
line naming why (measured_state_max_age_s, measured_stamp_tolerance_s, the dropped message);
stamped now, the plan is accepted. The rules themselves: test_controller_session.
"""
import re

import numpy as np
import rclpy
from rclpy.parameter import Parameter
from ros_harness import Harness, Listener, wait_for
from sensor_msgs.msg import JointState

from primary_controller.ros.controller_node import PrimaryController
from primary_controller.stamps import split_ns

START, GOAL = (0.5, 0.3), (0.5, 0.5)
Q0 = [0.0, 1.5707963267948966]


class Broadcaster:
    """Publishes Q0 every 20 ms, stamped now + offset_s (None: stamp 0), names as told."""

    def __init__(self, harness, topic):
        self.node = harness.add(rclpy.create_node('stamp_jsb', context=harness.context),
                                events=True)
        self.pub = self.node.create_publisher(JointState, topic, 10)
        self.offset_s, self.names = 0.0, ['joint1', 'joint2']
        self.measured = None     # the controller's MeasuredState
        self.node.create_timer(0.02, self._publish)

    def _publish(self):
        msg = JointState(name=list(self.names), position=Q0)
        if self.offset_s is not None:
            now = self.node.get_clock().now().nanoseconds + int(self.offset_s * 1e9)
            sec, nanosec = split_ns(np.array([now]))
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(sec[0]), int(nanosec[0])
        self.pub.publish(msg)

    def then(self, taken, **changes):
        """Change what is sent; return once the controller took one (taken(measured) true)."""
        for key, value in changes.items():
            setattr(self, key, value)
        wait_for(lambda: taken(self.measured), 10.0, f'the controller took {changes}')


def test_a_measured_stamp_far_from_the_clock_or_a_malformed_message_refuses_the_plan():
    harness = Harness()
    try:
        # 2 s: the broadcaster's timer in this test process may lag on a loaded machine.
        overrides = [Parameter('measured_joint_states_topic', value='/stamps/js'),
                     Parameter('measured_state_max_age_s', value=2.0)]
        node = harness.add(PrimaryController(context=harness.context, namespace='stamps',
                                             parameter_overrides=overrides))
        listener = Listener(harness, '/stamps')
        listener.wait_for_stream()
        jsb = Broadcaster(harness, '/stamps/js')
        jsb.measured = node.measured
        wait_for(lambda: node.measured.q is not None, 10.0, 'no measured state taken')

        def now():
            return node.get_clock().now().nanoseconds

        def refusal():
            before = len(listener.rejection_reasons())
            assert list(listener.plan(START, GOAL, 0.3).plan.poses) == []
            return listener.wait_reason(before)

        jsb.then(lambda m: m.stamp_ns < now() - 9 * 10 ** 9, offset_s=-10.0)
        reason = refusal()
        ago = re.match(r'the measured state on /stamps/js is stamped ([0-9.]+) s ago ', reason)
        assert ago and float(ago.group(1)) >= 10.0, reason     # and its delivery's delay
        assert reason.endswith('older than measured_state_max_age_s 2 s + '
                               'measured_stamp_tolerance_s 0.1 s'), reason
        jsb.then(lambda m: m.stamp_ns == 0, offset_s=None)
        assert refusal() == ('the measured state on /stamps/js has header.stamp 0 (unset): it '
                             'must carry the time it was measured, within '
                             'measured_stamp_tolerance_s 0.1 s of this clock')
        jsb.then(lambda m: m.stamp_ns > now() + 90 * 10 ** 9, offset_s=100.0)
        reason = refusal()
        ahead = re.match(r'the measured state on /stamps/js is stamped ([0-9.]+) s in the '
                         r'future \(header.stamp ', reason)
        assert ahead and 90.0 <= float(ahead.group(1)) <= 100.0, reason   # its delivery
        assert reason.endswith('more than measured_stamp_tolerance_s 0.1 s of clock offset')
        jsb.then(lambda m: m.dropped, offset_s=0.0, names=['joint1', 'joint2', 'gripper'])
        reason = refusal()         # the last message taken is the one from 100 s ahead
        assert reason.endswith('; its last message was dropped: 3 names and 2 positions (each '
                               'name needs its position)'), reason
        jsb.then(lambda m: not m.dropped and abs(m.stamp_ns - now()) < 10 ** 9,
                 names=['joint1', 'joint2'])
        assert len(listener.plan(START, GOAL, 0.3).plan.poses) == 301
    finally:
        harness.close()
