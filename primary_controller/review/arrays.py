# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Recorded ROS messages -> numpy arrays: stamps, poses, joint columns, and the tracking input.

One route for compare_run (messages read from a run file) and sim_demo (messages collected
live): header stamps in integer ns, geometry_msgs poses as positions (m) and rotation matrices,
JointState columns in a chain's joint order, and the planned and plant samples that
`tracking.tracking` takes.
"""
import numpy as np

from ..core.trajectory import quaternion_matrix
from ..ros.messages import stamp_ns


class JointNamesError(ValueError):
    """A JointState lacks one of the chain's joints; the message names both lists."""


def header_stamps(msgs):
    """Return the header stamps (N,) int64 ns of N stamped messages."""
    return np.array([stamp_ns(m.header.stamp) for m in msgs], dtype=np.int64)


def in_window(msgs, t0_ns, t1_ns):
    """Return the stamped messages whose header stamp is within [t0_ns, t1_ns]."""
    return [m for m in msgs if t0_ns <= stamp_ns(m.header.stamp) <= t1_ns]


def positions(poses):
    """Return the position vectors (N, 3) m of N geometry_msgs/Pose."""
    return np.array([[p.position.x, p.position.y, p.position.z] for p in poses]).reshape(-1, 3)


def rotations(poses):
    """Return the rotation matrices (N, 3, 3) of the orientations of N geometry_msgs/Pose."""
    if not len(poses):
        return np.zeros((0, 3, 3))
    return quaternion_matrix([[p.orientation.x, p.orientation.y, p.orientation.z,
                               p.orientation.w] for p in poses]).reshape(-1, 3, 3)


def path_arrays(poses):
    """Return stamps (N,) int64 ns, positions (N, 3) m, rotations (N, 3, 3) of N PoseStamped."""
    plain = [p.pose for p in poses]
    return header_stamps(poses), positions(plain), rotations(plain)


def joint_columns(names, joint_names):
    """Return the index in names of each of joint_names (n,), or None if one is missing."""
    names = list(names)
    if not all(name in names for name in joint_names):
        return None
    return [names.index(name) for name in joint_names]


def tracking_input(plan_t_ns, plan_x, plan_R, plan_q, plan_q_t_ns, plant_joints, plant_tips,
                   joint_names):
    """
    Return the keyword arguments of `tracking.tracking` for a plan and the plant's messages.

    The plan: stamps (K,) ns, positions (K, 3) m, rotations (K, 3, 3) or None (position only),
    q (K', n) in joint_names order at plan_q_t_ns (K',). The plant: its JointState and tip
    PoseStamped messages; those within the plan whose stamps both have (the first of each) are
    the plant's samples (none: empty arrays). Raises JointNamesError when the plant's
    JointState lacks one of joint_names.
    """
    t0, t1 = plan_t_ns[0], plan_t_ns[-1]
    joints, tips = in_window(plant_joints, t0, t1), in_window(plant_tips, t0, t1)
    common, a, b = np.intersect1d(header_stamps(tips), header_stamps(joints),
                                  return_indices=True)
    joints, tips = [joints[i] for i in b], [tips[i].pose for i in a]
    cols = joint_columns(joints[0].name, joint_names) if joints else []
    if cols is None:
        raise JointNamesError(f"names {list(joints[0].name)}, not the chain's joints "
                              f'{list(joint_names)}')
    return dict(plan_t_ns=plan_t_ns, plan_x=plan_x, plan_q=plan_q, plant_t_ns=common,
                plant_q=np.array([np.asarray(m.position)[cols] for m in joints]).reshape(
                    len(joints), len(joint_names)),
                plant_x=positions(tips), joint_names=joint_names, plan_q_t_ns=plan_q_t_ns,
                plan_R=plan_R, plant_R=None if plan_R is None else rotations(tips))
