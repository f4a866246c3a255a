# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""review.arrays: messages -> arrays, and the one tracking input of compare_run and sim_demo."""
import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState

from primary_controller.core.kinematics import rotation_about_axis
from primary_controller.core.trajectory import matrix_quaternion
from primary_controller.review.arrays import (header_stamps, in_window, joint_columns,
                                              JointNamesError, path_arrays, positions,
                                              rotations, tracking_input)
from primary_controller.review.tracking import tracking, tracking_failure
from primary_controller.ros.messages import time_msg

T0 = 1_700_000_000_000_000_000
MS = 1_000_000


def _stamp(msg, ns):
    msg.header.stamp = time_msg(ns)
    return msg


def _joint_state(ns, names, q):
    return _stamp(JointState(name=list(names), position=[float(v) for v in q]), ns)


def _pose(ns, x, R=np.eye(3)):
    msg = _stamp(PoseStamped(), ns)
    p = msg.pose
    p.position.x, p.position.y, p.position.z = (float(v) for v in x)
    (p.orientation.x, p.orientation.y, p.orientation.z,
     p.orientation.w) = (float(v) for v in matrix_quaternion(R[None])[0])
    return msg


def test_stamps_windows_and_poses():
    R = rotation_about_axis(np.array([0.0, 0.0, 1.0]), np.array([0.1, 0.2, 0.3]))
    x = np.array([[0.5, 0.3, 0.0], [0.5, 0.4, 0.1], [0.5, 0.5, -0.2]])
    poses = [_pose(T0 + k * MS, x[k], R[k]) for k in range(3)]
    t_ns, xs, Rs = path_arrays(poses)
    assert t_ns.dtype == np.int64 and t_ns.tolist() == [T0, T0 + MS, T0 + 2 * MS]
    np.testing.assert_array_equal(xs, x)
    np.testing.assert_allclose(Rs, R, atol=1e-15)
    assert [stamp for stamp in header_stamps(in_window(poses, T0 + 1, T0 + 2 * MS))] == [
        T0 + MS, T0 + 2 * MS]
    assert positions([]).shape == (0, 3) and rotations([]).shape == (0, 3, 3)
    assert joint_columns(['b', 'a', 'c'], ('a', 'b')) == [1, 0]
    assert joint_columns(['b', 'c'], ('a', 'b')) is None


def test_tracking_input_matches_stamps_reorders_joints_and_keeps_the_first_of_each():
    """Plant samples: within the plan, at stamps both plant topics have, the first of each."""
    plan_t = T0 + np.arange(5) * MS
    plan_x = np.zeros((5, 3)) + [0.5, 0.3, 0.0]
    plan_q = np.arange(10, dtype=float).reshape(5, 2)
    joints = [_joint_state(T0 - MS, ('j2', 'j1'), (9, 9))]              # before the plan
    joints += [_joint_state(t, ('j2', 'j1'), (k + 0.5, k)) for k, t in enumerate(plan_t)]
    joints.append(_joint_state(plan_t[2], ('j2', 'j1'), (99, 99)))      # a second sample at t_2
    tips = [_pose(t, plan_x[0] + [0.0, 1e-6 * k, 0.0]) for k, t in enumerate(plan_t)
            if k != 3]                                                   # no tip at t_3
    arrays = tracking_input(plan_t, plan_x, None, plan_q, plan_t, joints, tips, ('j1', 'j2'))
    assert arrays['plant_t_ns'].tolist() == [plan_t[k] for k in (0, 1, 2, 4)]
    np.testing.assert_array_equal(arrays['plant_q'], [[0, 0.5], [1, 1.5], [2, 2.5], [4, 4.5]])
    assert arrays['plan_R'] is None and arrays['plant_R'] is None
    report = tracking(**arrays)
    assert report.matched_samples == 4 and report.missing_samples == 1
    assert report.joint_names == ('j1', 'j2')
    assert report.max_tip_error == pytest.approx(4e-6)      # the tip at t_4
    with pytest.raises(JointNamesError, match=r"names \['j2', 'j1'\], not the chain's joints "
                                              r"\['j1', 'j3'\]"):
        tracking_input(plan_t, plan_x, None, plan_q, plan_t, joints, tips, ('j1', 'j3'))
    none = tracking_input(plan_t, plan_x, np.broadcast_to(np.eye(3), (5, 3, 3)), plan_q,
                          plan_t, joints[:1], tips, ('j1', 'j2'))
    assert none['plant_t_ns'].size == 0 and none['plant_q'].shape == (0, 2)
    assert none['plant_R'].shape == (0, 3, 3)


def test_tracking_failure_is_the_verdict_reason():
    plan_t = T0 + np.arange(3) * MS
    x = np.array([[0.5, 0.3, 0.0], [0.5, 0.4, 0.0], [0.5, 0.5, 0.0]])
    off = x + [2e-5, 0.0, 0.0]
    report = tracking(plan_t, x, None, plan_t[:2], None, off[:2])
    assert tracking_failure(tracking(plan_t, x, None, plan_t, None, off), 0.05e-3) is None
    assert tracking_failure(report, 0.05e-3) == (
        'plant tip deviation 0.020000 mm at t = 0.0000 s > 0.05 mm, or 1 planned samples not '
        'simulated')
