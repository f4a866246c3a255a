# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Forward kinematics, link velocities and Jacobians of a serial chain, eq. (1)-(6).

Pure numpy. Every function takes the frozen `ChainModel` and arrays whose leading axis is the
sample axis: `q` has shape (N, n) (rad for rotation joints, m for translation joints). Frames
follow URDF: the frame of link i is the frame of joint i (its child), placed by the joint origin
in the frame of link i-1 and moved by the joint variable along/about the joint axis u_i.

This is the reference; the hot paths (the inverse geometry, the planner) run `fast.kinematics`,
the same formulas traced once per model, tested against these functions.
"""
import math

import numpy as np


def skew(v):
    """Return the cross-product matrix [v]x of v, shape (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def rotation_about_axis(u, angle):
    """Return R(u, angle), Rodrigues' formula; u (3,) or (N, 3) unit, angle (N,) rad: (N, 3, 3)."""
    angle = np.asarray(angle, dtype=float)
    return rodrigues(u, np.sin(angle), np.cos(angle))


def rodrigues(u, sin_angle, cos_angle):
    """
    Return R = 1 + sin [u]x + (1 - cos) [u]x^2, the turn about the unit axis u (Rodrigues).

    u (..., 3); sin_angle, cos_angle (...) of the angle -> (..., 3, 3). Given as sine and cosine
    so that a turn known by them (a quarter turn: 1, 0) is exact.
    """
    K = skew(u)
    s = np.asarray(sin_angle, dtype=float)[..., None, None]
    c = np.asarray(cos_angle, dtype=float)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def rpy_matrix(rpy):
    """Return the URDF rotation Rz(yaw) Ry(pitch) Rx(roll) of rpy = (roll, pitch, yaw), (3, 3)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def matrix_rpy(R):
    """Return URDF (roll, pitch, yaw) rad of a rotation R (3, 3) = Rz(yaw) Ry(pitch) Rx(roll)."""
    R = np.asarray(R, dtype=float)
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:      # pitch = +-pi/2: roll and yaw share an axis
        return 0.0, pitch, math.atan2(-R[0, 1], R[1, 1])
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def homogeneous(R, p):
    """Return the homogeneous matrix [[R, p], [0, 1]] of eq. (1); R (..., 3, 3), p (..., 3)."""
    R = np.asarray(R, dtype=float)
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def joint_transforms(model, q):
    """Return the relative transforms i-1 T_i(q_i) of eq. (1), q (N, n) -> (N, n, 4, 4)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    N, n = q.shape
    T = np.empty((N, n, 4, 4))
    for i in range(n):
        motion = np.zeros((N, 4, 4))
        motion[:, 3, 3] = 1.0
        if model.sigma[i]:
            motion[:, :3, :3] = np.eye(3)
            motion[:, :3, 3] = q[:, i, None] * model.axes[i]
        else:
            motion[:, :3, :3] = rotation_about_axis(model.axes[i], q[:, i])
        T[:, i] = model.joint_origins[i] @ motion
    return T


def link_frames(model, q):
    """Return the absolute frames 0 T_i = 0T_1 ... i-1T_i of eq. (3), q (N, n) -> (N, n, 4, 4)."""
    rel = joint_transforms(model, q)
    T = np.empty_like(rel)
    T[:, 0] = rel[:, 0]
    for i in range(1, model.n):
        T[:, i] = T[:, i - 1] @ rel[:, i]
    return T


def tip_frame(model, q):
    """Return the end-effector (tip link) frame 0 T_tip, q (N, n) -> (N, 4, 4)."""
    return link_frames(model, q)[:, -1] @ model.tip_offset


def forward_kinematics(model, q):
    """Return the tip position 0 O_0 O_s of eq. (2), q (N, n) -> (N, 3) in m."""
    return tip_frame(model, q)[:, :3, 3]


def joint_axes_and_origins(model, frames):
    """Return joint axes u_i and origins O_i in the base frame, each (N, n, 3), from 0 T_i."""
    # The joint axis is fixed in both the parent's origin frame and the child frame. The link
    # origin lies on the axis of a rotation joint; for a translation joint only u_i is used.
    z = np.einsum('nlab,lb->nla', frames[..., :3, :3], model.axes)
    return z, frames[..., :3, 3]


def point_jacobian_columns(model, z, o, points, links):
    """
    Return the columns of the linear Jacobians of points fixed to links, eq. (5)-(6).

    z, o: joint axes and origins (N, n, 3); points (N, L, 3), point l fixed to link links[l].
    Returns (N, L, n, 3): column j is (1 - sigma_j) u_j x (p_l - O_j) + sigma_j u_j where joint
    j moves link links[l], else 0.
    """
    lever = points[:, :, None, :] - o[:, None, :, :]
    cols = (1.0 - model.sigma)[:, None] * np.cross(z[:, None], lever)
    cols = cols + model.sigma[:, None] * z[:, None]
    return cols * model.ancestor_mask[links][:, :, None]


def angular_jacobian_columns(model, z):
    """Return the columns of the links' angular Jacobians, eq. (4), (6): (N, n, n, 3)."""
    return ((1.0 - model.sigma)[:, None] * z)[:, None] * model.ancestor_mask[:, :, None]


def geometric_jacobian(model, q):
    """Return the tip's geometric Jacobian [J_v; J_omega] in the base frame, (N, 6, n)."""
    frames = link_frames(model, np.atleast_2d(q))
    z, o = joint_axes_and_origins(model, frames)
    tip = (frames[:, -1] @ model.tip_offset)[:, :3, 3]
    return _tip_jacobian(model, z, o, tip)


def _tip_jacobian(model, z, o, tip):
    """Return [J_v; J_omega] (N, 6, n) of the tip point from axes, origins and tip position."""
    sb = (1.0 - model.sigma)[:, None]
    Jv = sb * np.cross(z, tip[:, None] - o) + model.sigma[:, None] * z
    return np.concatenate([np.swapaxes(Jv, 1, 2), np.swapaxes(sb * z, 1, 2)], axis=1)


def geometric_jacobian_dot(model, q, dq):
    """
    Return dJ/dt of the tip's geometric Jacobian, (N, 6, n), from q, dq (N, n).

    Column j of J is [sb_j u_j x (p - O_j) + s_j u_j ; sb_j u_j] (sb = 1 - sigma); with the
    link angular velocities w_j (eq. (4)) and velocities of O_j and p (eq. (5)):
    du_j/dt = w_{j-1} x u_j, and d(p - O_j)/dt = v_p - v_Oj.
    """
    q = np.atleast_2d(q)
    dq = np.atleast_2d(dq)
    frames = link_frames(model, q)
    z, o = joint_axes_and_origins(model, frames)
    tip = (frames[:, -1] @ model.tip_offset)[:, :3, 3]
    sb = 1.0 - model.sigma
    # Angular velocity of link i: sum_{j<=i} sb_j u_j dq_j; the parent's one rotates u_i.
    w_link = np.cumsum(sb[None, :, None] * z * dq[:, :, None], axis=1)
    w_parent = np.concatenate([np.zeros_like(w_link[:, :1]), w_link[:, :-1]], axis=1)
    dz = np.cross(w_parent, z)
    # Velocity of a point x fixed to link i: sum_{j<=i} (sb_j u_j x (x - O_j) + s_j u_j) dq_j.
    v_tip = np.einsum('nak,nk->na', _tip_jacobian(model, z, o, tip)[:, :3], dq)
    v_o = joint_origin_velocities(model, z, o, dq)
    dJv = sb[None, :, None] * (np.cross(dz, tip[:, None] - o) + np.cross(z, v_tip[:, None] - v_o))
    dJv = dJv + model.sigma[None, :, None] * dz
    dJw = sb[None, :, None] * dz
    return np.concatenate([np.swapaxes(dJv, 1, 2), np.swapaxes(dJw, 1, 2)], axis=1)


def joint_origin_velocities(model, z, o, dq):
    """Return velocities of the joint origins O_i (fixed to link i-1), eq. (5): (N, n, 3)."""
    sb = 1.0 - model.sigma
    lever = o[:, :, None, :] - o[:, None, :, :]                            # O_i - O_j
    cols = sb[:, None] * np.cross(z[:, None], lever) + model.sigma[:, None] * z[:, None]
    cols = cols * model.strict_ancestor_mask[:, :, None]                   # j < i only
    return np.einsum('nija,nj->nia', cols, dq)


def link_velocities(model, q, dq):
    """
    Return link angular velocities w_i and origin velocities v_Oi, eq. (4)-(6), (N, n, 3) each.

    The recursion of eq. (4)-(5) is written in base-frame components: w_i = w_{i-1} +
    (1 - sigma_i) dq_i u_i and v_Oi = v_O(i-1) + w_{i-1} x (O_i - O_{i-1}) + sigma_i dq_i u_i.
    """
    q = np.atleast_2d(q)
    dq = np.atleast_2d(dq)
    frames = link_frames(model, q)
    R = frames[..., :3, :3]
    u = np.einsum('nlab,lb->nla', R, model.axes)
    origin = frames[..., :3, 3]
    N, n = q.shape
    w = np.zeros((N, n, 3))
    v = np.zeros((N, n, 3))
    w_prev = np.zeros((N, 3))
    v_prev = np.zeros((N, 3))
    o_prev = np.zeros((N, 3))
    for i in range(n):
        w[:, i] = w_prev + (1.0 - model.sigma[i]) * dq[:, i, None] * u[:, i]
        v[:, i] = (v_prev + np.cross(w_prev, origin[:, i] - o_prev)
                   + model.sigma[i] * dq[:, i, None] * u[:, i])
        w_prev, v_prev, o_prev = w[:, i], v[:, i], origin[:, i]
    return w, v
