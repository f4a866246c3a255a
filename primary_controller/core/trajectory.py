# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The straight-line end-effector motion of eq. (14) with the quintic law g(t) of eq. (15).

Pure numpy, vectorised over samples. Positions in m, times in s. Orientation (used for chains
with 6+ joints) turns about one fixed axis by the same law, so omega = theta g'(t) w_axis.
"""
from dataclasses import dataclass

import numpy as np

from .kinematics import rotation_about_axis


def quintic_law(t, t_f):
    """Return g(t), g'(t), g''(t) of eq. (15), g = 10 s^3 - 15 s^4 + 6 s^5 with s = t / t_f."""
    s = np.clip(np.asarray(t, dtype=float) / t_f, 0.0, 1.0)
    g = s ** 3 * (10.0 + s * (-15.0 + 6.0 * s))
    dg = 30.0 * s ** 2 * (1.0 - s) ** 2 / t_f
    ddg = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / t_f ** 2
    return g, dg, ddg


def sample_count(t_f, rate_hz):
    """Return the number of samples K + 1 of t_f s at rate_hz Hz, K = round(t_f rate_hz)."""
    return int(round(t_f * rate_hz)) + 1


def sample_times(t_f, rate_hz):
    """Return the sample times k / rate_hz, k = 0..K with K = round(t_f rate_hz): (K + 1,) s."""
    return np.arange(sample_count(t_f, rate_hz)) / rate_hz


@dataclass(frozen=True)
class CartesianPath:
    """
    Sampled task-space motion: x, dx, ddx (N, 3) in m, m/s, m/s^2; R (N, 3, 3), w, dw (N, 3).

    A straight line of eq. (14) is x = x_i + g d, R = R_i exp(g [phi]): g (N,) is the law of
    eq. (15) at the samples and `displacement` (6,) the whole motion [d (m); R_i phi (rad),
    base frame], so that the task velocity is g'(t) displacement.
    """

    t: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    ddx: np.ndarray
    R: np.ndarray
    w: np.ndarray
    dw: np.ndarray
    g: np.ndarray = None
    displacement: np.ndarray = None


def rotation_log(R):
    """Return the rotation vector theta * axis of R, (3, 3) -> (3,) or (N, 3, 3) -> (N, 3)."""
    R = np.asarray(R, dtype=float)
    single = R.ndim == 2
    R = R.reshape(-1, 3, 3)
    c = np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(c)
    v = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], 1)
    s = np.sin(theta)
    small = theta < 1e-6
    scale = np.where(small, 0.5 + theta ** 2 / 12.0, theta / (2.0 * np.where(small, 1.0, s)))
    out = scale[:, None] * v
    near_pi = np.pi - theta < 1e-4
    for k in np.flatnonzero(near_pi):
        # Near pi the antisymmetric part vanishes: take the axis from the symmetric part,
        # (R + R^T) / 2 = cos(theta) 1 + (1 - cos(theta)) a a^T (exact for every theta).
        B = ((R[k] + R[k].T) / 2.0 - c[k] * np.eye(3)) / (1.0 - c[k])
        d = np.sqrt(np.clip(np.diag(B), 0.0, None))
        i = int(np.argmax(d))
        axis = B[i] / d[i]
        axis /= np.linalg.norm(axis)
        if axis @ v[k] < 0:
            axis = -axis
        out[k] = theta[k] * axis
    return out[0] if single else out


def rotation_exp(rotvec):
    """Return R = exp([rotvec]x) for rotvec (N, 3) -> (N, 3, 3): a turn by |rotvec| about it."""
    rotvec = np.atleast_2d(np.asarray(rotvec, dtype=float))
    theta = np.linalg.norm(rotvec, axis=1)
    safe = np.where(theta > 1e-12, theta, 1.0)
    return rotation_about_axis(rotvec / safe[:, None], theta)


def straight_line(x_i, x_f, t_f, rate_hz, R_i=None, R_f=None):
    """Return the `CartesianPath` O_0O_s(t) = O_0O_si + g(t)(O_0O_sf - O_0O_si), eq. (14)-(15)."""
    t = sample_times(t_f, rate_hz)
    t_f = t[-1]
    g, dg, ddg = quintic_law(t, t_f)
    x_i = np.asarray(x_i, dtype=float)
    d = np.asarray(x_f, dtype=float) - x_i
    x = x_i + g[:, None] * d
    # The last sample is the goal exactly.
    x[-1] = x_f
    R_i = np.eye(3) if R_i is None else np.asarray(R_i, dtype=float)
    R_f = R_i if R_f is None else np.asarray(R_f, dtype=float)
    phi = rotation_log(R_i.T @ R_f)           # in the start frame
    if np.any(phi):
        R = R_i @ rotation_exp(g[:, None] * phi)
    else:       # no turn: exp(0) = I exactly, so R_i itself at every sample (bit for bit)
        R = np.repeat(R_i[None], len(t), axis=0)
    axis_world = R_i @ phi
    return CartesianPath(t, x, dg[:, None] * d, ddg[:, None] * d, R,
                         dg[:, None] * axis_world, ddg[:, None] * axis_world, g,
                         np.concatenate([d, axis_world]))


def quaternion_matrix(quat):
    """Return rotation matrices (N, 3, 3) of quaternions (N, 4) x, y, z, w (ROS), normalised."""
    quat = np.atleast_2d(np.asarray(quat, dtype=float))
    x, y, z, w = (quat / np.linalg.norm(quat, axis=1, keepdims=True)).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_quaternion(R):
    """
    Return quaternions (N, 4) x, y, z, w (ROS order, w >= 0) of rotation matrices (N, 3, 3).

    Shepperd's method: the products 4 q_i q_j are sums and differences of R's entries (the
    diagonal ones from the trace); the row of the largest q_i^2 divided by 4 q_i gives the
    quaternion, so that no component is lost near a half turn.
    """
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    trace = np.trace(R, axis1=1, axis2=2)
    sym = R + np.swapaxes(R, 1, 2)           # 4 x y = sym[0, 1], ...
    skew_part = R - np.swapaxes(R, 1, 2)     # 4 x w = skew_part[2, 1], ...
    P = np.empty((len(R), 4, 4))             # P[i, j] = 4 q_i q_j, q = (x, y, z, w)
    for i in range(3):
        P[:, i, i] = 1.0 + 2.0 * R[:, i, i] - trace
        for j in range(i + 1, 3):
            P[:, i, j] = P[:, j, i] = sym[:, i, j]
    P[:, 3, 3] = 1.0 + trace
    for i, (a, b) in enumerate(((2, 1), (0, 2), (1, 0))):
        P[:, i, 3] = P[:, 3, i] = skew_part[:, a, b]
    rows = np.arange(len(R))
    largest = np.argmax(np.diagonal(P, axis1=1, axis2=2), axis=1)
    out = P[rows, largest] / (2.0 * np.sqrt(P[rows, largest, largest]))[:, None]
    out[out[:, 3] < 0] *= -1.0
    return out
