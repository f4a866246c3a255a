# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The ros2_control outputs and the motor sizing, over DDS.

effort_command_topic (std_msgs/Float64MultiArray in command_joints order, every tick, for
effort_controllers/JointGroupEffortController), joint_trajectory_topic (each plan once, for
joint_trajectory_controller, decimated by joint_trajectory_stride), and the sizing figures
of ~/check_trajectory on /diagnostics.
"""
import math
import threading
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.srv import GetPlan
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from ros_harness import Harness, Listener, STREAM_QOS, stamp_ns, wait_past
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from chains import paper_model
from primary_controller.core.planner import plan_line
from primary_controller.core.sizing import motor_sizing
from primary_controller.ros.controller_node import PrimaryController
from primary_controller.ros.plan_client import build_request

NS = '/outputs'


@pytest.fixture(scope='module')
def outputs():
    harness = Harness()
    harness.add(PrimaryController(
        context=harness.context, namespace=NS,
        parameter_overrides=[
            Parameter('effort_command_topic', value='/effort_controller/commands'),
            Parameter('command_joints', value=['joint2', 'joint1']),
            Parameter('joint_trajectory_topic', value='/jtc/joint_trajectory'),
            Parameter('joint_trajectory_stride', value=10),
            Parameter('joint_trajectory_fields',
                      value=['positions', 'velocities', 'accelerations', 'effort'])]))
    listener = Listener(harness, ns=NS)
    received = {'effort': [], 'trajectory': []}
    lock = threading.Lock()
    node = rclpy.create_node('outputs_listener', context=harness.context)

    def keep(key):
        def on_message(raw):
            with lock:
                received[key].append(raw)
        return on_message
    node.create_subscription(Float64MultiArray, '/effort_controller/commands', keep('effort'),
                             STREAM_QOS, raw=True)
    node.create_subscription(JointTrajectory, '/jtc/joint_trajectory', keep('trajectory'), 10,
                             raw=True)
    harness.add(node, events=True)
    listener.wait_for_stream()
    deadline = time.monotonic() + 10.0
    while not received['effort'] and time.monotonic() < deadline:
        time.sleep(0.05)
    yield listener, received, lock
    harness.close()


def paper_plan():
    return plan_line(paper_model(), np.array([0.0, math.pi / 2]), (0.5, 0.3, 0.0),
                     (0.5, 0.5, 0.0), 1.15)


def test_effort_commands_and_the_trajectory_carry_the_plan(outputs):
    listener, received, lock = outputs
    response = listener.plan((0.5, 0.3), (0.5, 0.5), 1.15)
    assert response.plan.poses
    t_start = stamp_ns(response.plan.poses[0].header.stamp)
    t_end = stamp_ns(response.plan.poses[-1].header.stamp)
    wait_past(t_end + 100_000_000, 10.0, 'the run never ended')
    with lock:
        efforts = np.array([deserialize_message(r, Float64MultiArray).data
                            for r in received['effort']])
        trajectories = [deserialize_message(r, JointTrajectory) for r in received['trajectory']]
    plan = paper_plan()
    Q = plan.terms.Q[:, [1, 0]]          # command_joints order: joint2, joint1
    # The run, one message per tick, in order, bit for bit (its first sample, Q = 0, is where
    # the first non-zero one minus one is: the hold before it is Q = G = 0 too).
    first = int(np.flatnonzero(np.any(efforts != 0.0, axis=1))[0]) - 1
    assert efforts[first:first + len(Q)].tobytes() == Q.tobytes()
    assert np.all(efforts[first + len(Q):] == 0.0)       # the hold after: G = 0
    (trajectory,) = trajectories
    assert stamp_ns(trajectory.header.stamp) == t_start
    assert list(trajectory.joint_names) == ['joint1', 'joint2']
    keep = list(range(0, len(plan.t), 10))
    assert keep[-1] == len(plan.t) - 1 and len(trajectory.points) == len(keep) == 116
    for point, k in zip(trajectory.points, keep):
        assert stamp_ns(point.time_from_start) == k * 1_000_000
        for field, values in (('positions', plan.q), ('velocities', plan.dq),
                              ('accelerations', plan.ddq), ('effort', plan.terms.Q)):
            assert list(getattr(point, field)) == values[k].tolist()
    assert listener.reset().success


def test_check_trajectory_publishes_the_motor_sizing(outputs):
    listener, _, _ = outputs
    client = listener.node.create_client(GetPlan, f'{NS}/primary_controller/check_trajectory')
    listener.call(client, build_request((0.5, 0.3), (0.5, 0.5), 1.15))
    deadline = time.monotonic() + 5.0
    found = []
    while not found and time.monotonic() < deadline:
        with listener.lock:
            found = [s for s in listener.diag if s.level == DiagnosticStatus.OK
                     and s.name.endswith(': check_trajectory')]
        time.sleep(0.05)
    values = {kv.key: float(kv.value) for kv in found[-1].values}
    plan = paper_plan()
    sizing = motor_sizing(plan.t, plan.dq, plan.terms.Q)
    for j, joint in enumerate(('joint1', 'joint2')):
        for figure in ('peak_torque', 'rms_torque', 'peak_speed', 'peak_power',
                       'positive_energy', 'regenerated_energy'):
            expected = getattr(sizing, figure)[j]
            assert math.isclose(values[f'{joint}.{figure}'], expected, rel_tol=1e-5,
                                abs_tol=1e-12), (joint, figure)


def test_command_joints_must_be_chain_joints():
    harness = Harness()
    try:
        with pytest.raises(Exception, match="parameter command_joints=.*'elbow' is not a joint"):
            PrimaryController(context=harness.context, namespace='badjoints',
                              parameter_overrides=[
                                  Parameter('effort_command_topic', value='/x'),
                                  Parameter('command_joints', value=['joint1', 'elbow'])])
    finally:
        harness.close()
