# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The paper's 2-DOF planar arm in closed form, eq. (14)-(24): a reference apart from the engine.

Pure numpy, vectorised over samples. The planar 2R inverse geometric model is solved in closed
form (both elbow branches), q' and q'' through the 2x2 Jacobian, and the torques
Q = [M_1m, M_2m] from A (eq. (20)-(22)), B (eq. (23)), C (eq. (24)), with G = 0 (horizontal plane).
"""
from dataclasses import dataclass

import numpy as np

from .errors import Unreachable
from .trajectory import quintic_law, sample_times


@dataclass(frozen=True)
class PaperArm:
    """Data of the paper's manipulator (fig. 2): m, kg, kg m^2."""

    l1: float = 0.5
    l2: float = 0.3
    x_C1: float = 0.25
    x_C2: float = 0.15
    m1: float = 2.8
    m2: float = 1.15
    m_s: float = 0.5
    I_z1: float = 0.06
    I_z2: float = 0.01
    I_zs: float = 0.623e-4
    I_m1: float = 1.8e-2
    I_m2: float = 4.7605e-2


PAPER = PaperArm()
PAPER_START = (0.5, 0.3)     # O_si, m
PAPER_GOAL = (0.5, 0.5)      # O_sf, m
PAPER_DURATION = 1.15        # t_f, s
PAPER_INITIAL_Q = (0.0, np.pi / 2.0)   # puts O_s at O_si, elbow branch +1


def inverse_geometry_2r(x, y, l1, l2, elbow=1):
    """
    Return (q1, q2) of the planar 2R arm reaching (x, y); elbow = +1 (q2 >= 0) or -1.

    Closed form: cos q2 = (x^2 + y^2 - l1^2 - l2^2) / (2 l1 l2),
    q1 = atan2(y, x) - atan2(l2 sin q2, l1 + l2 cos q2). Arrays (N,) -> two (N,) arrays, rad.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    c2 = (x ** 2 + y ** 2 - l1 ** 2 - l2 ** 2) / (2.0 * l1 * l2)
    bad = ~(np.abs(c2) <= 1.0)
    if np.any(bad):
        k = int(np.flatnonzero(np.atleast_1d(bad))[0])
        xs, ys = np.atleast_1d(x)[k], np.atleast_1d(y)[k]
        raise Unreachable(f'target ({xs:.6g}, {ys:.6g}) m is at distance {np.hypot(xs, ys):.6g} m '
                          f'from the base, outside the workspace [{abs(l1 - l2):.6g}, '
                          f'{l1 + l2:.6g}] m')
    q2 = elbow * np.arccos(c2)
    q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return q1, q2


def forward_geometry_2r(q1, q2, l1, l2):
    """Return (x, y) of O_s for the planar 2R arm, m."""
    return (l1 * np.cos(q1) + l2 * np.cos(q1 + q2), l1 * np.sin(q1) + l2 * np.sin(q1 + q2))


def joint_motion_2r(xy, dxy, ddxy, l1, l2, elbow=1):
    """Return q, q', q'' (N, 2) from O_s, its velocity and acceleration (N, 2) in closed form."""
    q1, q2 = inverse_geometry_2r(xy[:, 0], xy[:, 1], l1, l2, elbow)
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q1 + q2), np.cos(q1 + q2)
    J = np.empty((len(q1), 2, 2))
    J[:, 0, 0] = -l1 * s1 - l2 * s12
    J[:, 0, 1] = -l2 * s12
    J[:, 1, 0] = l1 * c1 + l2 * c12
    J[:, 1, 1] = l2 * c12
    dq = np.linalg.solve(J, dxy[..., None])[..., 0]
    w1, w12 = dq[:, 0], dq[:, 0] + dq[:, 1]
    # J' q' = -[l1 c1 w1^2 + l2 c12 w12^2, l1 s1 w1^2 + l2 s12 w12^2]
    Jdq = -np.stack([l1 * c1 * w1 ** 2 + l2 * c12 * w12 ** 2,
                     l1 * s1 * w1 ** 2 + l2 * s12 * w12 ** 2], axis=1)
    ddq = np.linalg.solve(J, (ddxy - Jdq)[..., None])[..., 0]
    return np.stack([q1, q2], axis=1), dq, ddq


def inertia_matrix(q, arm=PAPER):
    """Return A(q) of eq. (20)-(22), (N, 2, 2) kg m^2."""
    c2 = np.cos(np.atleast_2d(q)[:, 1])
    a = arm
    A11 = (a.I_z1 + a.I_z2 + a.I_zs + a.I_m1 + a.m1 * a.x_C1 ** 2 + a.m2 * a.x_C2 ** 2
           + a.m2 * a.l1 ** 2 + 2 * a.m2 * a.l1 * a.x_C2 * c2 + a.m_s * a.l1 ** 2
           + a.m_s * a.l2 ** 2 + 2 * a.m_s * a.l1 * a.l2 * c2)
    A12 = (a.I_z2 + a.I_zs + a.m2 * a.x_C2 ** 2 + a.m2 * a.l1 * a.x_C2 * c2
           + a.m_s * a.l2 ** 2 + a.m_s * a.l1 * a.l2 * c2)
    A22 = (a.I_z2 + a.I_zs + a.I_m2 + a.m2 * a.x_C2 ** 2 + a.m_s * a.l2 ** 2) + 0.0 * c2
    return np.stack([np.stack([A11, A12], -1), np.stack([A12, A22], -1)], -2)


def coriolis_matrix_B(q, arm=PAPER):
    """Return B(q) of eq. (23), (N, 2, 1): B_1,12 and B_2,12 = 0."""
    s2 = np.sin(np.atleast_2d(q)[:, 1])
    B112 = -2 * arm.m2 * arm.l1 * arm.x_C2 * s2 - 2 * arm.m_s * arm.l1 * arm.l2 * s2
    return np.stack([B112, 0.0 * s2], -1)[..., None]


def centrifugal_matrix_C(q, arm=PAPER):
    """Return C(q) of eq. (24), (N, 2, 2)."""
    s2 = np.sin(np.atleast_2d(q)[:, 1])
    k = arm.m2 * arm.l1 * arm.x_C2 * s2 + arm.m_s * arm.l1 * arm.l2 * s2
    zero = 0.0 * s2
    return np.stack([np.stack([zero, -k], -1), np.stack([k, zero], -1)], -2)


def motor_torques(q, dq, ddq, arm=PAPER):
    """Return Q = [M_1m, M_2m] = A q'' + B P + C R (G = 0), eq. (7)-(8), (20)-(24): (N, 2) N m."""
    q, dq, ddq = (np.atleast_2d(v) for v in (q, dq, ddq))
    P = (dq[:, 0] * dq[:, 1])[:, None]
    R = dq ** 2
    return (np.einsum('nij,nj->ni', inertia_matrix(q, arm), ddq)
            + np.einsum('nij,nj->ni', coriolis_matrix_B(q, arm), P)
            + np.einsum('nij,nj->ni', centrifugal_matrix_C(q, arm), R))


def paper_case(rate_hz=1000.0, start=PAPER_START, goal=PAPER_GOAL, t_f=PAPER_DURATION,
               elbow=1, arm=PAPER):
    """Return t, q, dq, ddq, Q of the paper's motion, eq. (14)-(15), in closed form."""
    t = sample_times(t_f, rate_hz)
    g, dg, ddg = quintic_law(t, t[-1])
    d = np.subtract(goal, start, dtype=float)
    xy = np.asarray(start, dtype=float) + g[:, None] * d
    q, dq, ddq = joint_motion_2r(xy, dg[:, None] * d, ddg[:, None] * d, arm.l1, arm.l2, elbow)
    return t, q, dq, ddq, motor_torques(q, dq, ddq, arm)
