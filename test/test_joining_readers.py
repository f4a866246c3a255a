# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Readers that join and leave during a motion cost the stream nothing (issue 26).

Each reader is a DDS participant of its own (an rclpy Context), as a new `ros2 topic echo`,
RViz or recorder process is to the stream's writer: over Fast DDS's shared-memory transport the
first send to a new participant opens its port, which held the stream ~333 ms on this machine
(README "Nodes and processes"); on the loopback UDP profile, the stream process's default, it
does not. The stream's own account is the judge: no stall ERROR and no skip WARN on
/diagnostics during the motion (what the steady listener lacks is printed).
"""
import os
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import Listener, stamp_ns, start_process, wait_past
from sensor_msgs.msg import JointState

from primary_controller.control.loopback import TRANSPORT_VARIABLE

READERS = 20
READER_LIFE_S = 0.3     # a reader stays this long, or until its first sample


def join_and_leave(topic, index):
    """Start a participant with a reliable reader of topic; True when it heard a sample."""
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    try:
        node = rclpy.create_node(f'joiner_{os.getpid()}_{index}', context=context)
        heard = []
        node.create_subscription(JointState, topic, lambda msg: heard.append(1),
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        executor.add_node(node)
        deadline = time.monotonic() + READER_LIFE_S
        while not heard and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        node.destroy_node()
        return bool(heard)
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)


@pytest.mark.timeout(180)
def test_twenty_readers_joining_and_leaving_a_motion_neither_stall_nor_skip_it(harness):
    """20 participants join and leave one after another during a 20 s motion: no stall, no skip."""
    ns = f'joiners{os.getpid()}'
    proc = start_process('controller_node', '--ros-args', '-r', f'__ns:=/{ns}',
                         env={TRANSPORT_VARIABLE: os.environ.get(TRANSPORT_VARIABLE, '')})
    try:
        listener = Listener(harness, ns=f'/{ns}')
        listener.wait_for_stream(timeout=30.0)
        answer = listener.plan((0.5, 0.3), (0.5, 0.5), 20.0)
        assert answer.plan.poses, listener.rejection_reasons()
        t_start = stamp_ns(answer.plan.poses[0].header.stamp)
        t_end = stamp_ns(answer.plan.poses[-1].header.stamp)
        wait_past(t_start, 30.0, 'the motion did not start')
        heard = []
        for index in range(READERS):
            heard.append(join_and_leave(f'/{ns}/primary_controller/joint_states', index))
            assert time.time_ns() < t_end, f'only {index + 1} readers joined within the motion'
        wait_past(t_end + 1_500_000_000, 60.0, 'the motion did not end')
        with listener.lock:
            stream = [s for s in listener.diag if s.name.endswith(': stream')]
        stalls = [s.message for s in stream if s.level == DiagnosticStatus.ERROR]
        skips = [s.message for s in stream if 'skipped' in s.message
                 and s.level == DiagnosticStatus.WARN]
        assert stalls == [] and skips == [], (stalls, skips)
        # What the steady listener lacks is its own loss (a starved reader), not the stream's:
        # said, not judged (README "Middleware").
        stamps = {stamp_ns(m.header.stamp) for m in listener.joint_states()}
        missing = sum(1 for t in range(t_start, t_end + 1, 1_000_000) if t not in stamps)
        print(f'{sum(heard)} of {READERS} joining readers heard a sample in {READER_LIFE_S} s; '
              f'the steady listener lacks {missing} samples of the motion')
    finally:
        proc.send_signal(2)
        proc.communicate(timeout=30)
