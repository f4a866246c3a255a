# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Chain arithmetic shared by the fast kernels, and the per-model cache of what they build.

The arithmetic works alike on Python floats, numpy arrays and traced `Symbol`s (3-vectors as
lists, 3x3 matrices as nested lists), so one algorithm is written once and traced. The chain is
taken in z-aligned link frames (`aligned_chain`): each joint turns about, or slides along, z of
its frame, which makes the joint rotations Rz(q) cheap and the constants foldable.

The cache lives here, not in the frozen `ChainModel`: kernels and constants are derived data,
kept per model object (weakly: they go with the model) and built once on first use.
"""
import weakref

import numpy as np

from ..kinematics import rodrigues

_CACHE = weakref.WeakKeyDictionary()


def cached(model, key, build):
    """Return what build() returns for (model, key), building it once per model object."""
    per_model = _CACHE.get(model)
    if per_model is None:
        per_model = _CACHE.setdefault(model, {})
    value = per_model.get(key)
    if value is None:
        value = per_model.setdefault(key, build())
    return value


def mat_vec(M, v):
    """Return M v for M a 3x3 nested list, v a 3-list."""
    return [M[a][0] * v[0] + M[a][1] * v[1] + M[a][2] * v[2] for a in range(3)]


def mat_t_vec(M, v):
    """Return M^T v."""
    return [M[0][a] * v[0] + M[1][a] * v[1] + M[2][a] * v[2] for a in range(3)]


def mat_mat(M, N):
    """Return M N for 3x3 nested lists."""
    return [[M[a][0] * N[0][b] + M[a][1] * N[1][b] + M[a][2] * N[2][b] for b in range(3)]
            for a in range(3)]


def cross(u, v):
    """Return u x v."""
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def dot(u, v):
    """Return u . v."""
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def vec_add(u, v):
    """Return u + v."""
    return [u[0] + v[0], u[1] + v[1], u[2] + v[2]]


def vec_sub(u, v):
    """Return u - v."""
    return [u[0] - v[0], u[1] - v[1], u[2] - v[2]]


def vec_scale(s, v):
    """Return s v."""
    return [s * v[0], s * v[1], s * v[2]]


def mat_rz(M, c, s):
    """Return M Rz(angle) for c = cos(angle), s = sin(angle)."""
    return [[c * M[a][0] + s * M[a][1], c * M[a][1] - s * M[a][0], M[a][2]] for a in range(3)]


def _rotation_to_z(a):
    """Return a rotation Q (3, 3) with Q e_z = a (unit), exact for the coordinate axes."""
    a = np.asarray(a, dtype=float)
    if np.array_equal(a, [0.0, 0.0, 1.0]):
        return np.eye(3)
    if np.array_equal(a, [0.0, 0.0, -1.0]):
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross([0.0, 0.0, 1.0], a)      # the turn's axis times its sine; its cosine is a_z
    sin = np.linalg.norm(v)
    return rodrigues(v / sin, sin, a[2])


def aligned_chain(model):
    """
    Return the chain constants in z-aligned link frames (joint i turns about / slides along z).

    Link frame i is turned by Q_i, with Q_i e_z = u_i. A dict of nested lists of floats with, per
    joint i, 'R' = Q_(i-1)^T R_origin_i Q_i, 'p' = Q_(i-1)^T p_origin_i; per link 'com', 'inertia'
    in the turned frame; 'tip_R', 'tip_p' the tip offset from the last turned link frame.
    """
    return cached(model, 'aligned', lambda: _aligned_chain(model))


def _aligned_chain(model):
    Q = [_rotation_to_z(a) for a in model.axes]
    prev = np.eye(3)
    R, p = [], []
    for i in range(model.n):
        T = model.joint_origins[i]
        R.append((prev.T @ T[:3, :3] @ Q[i]).tolist())
        p.append((prev.T @ T[:3, 3]).tolist())
        prev = Q[i]
    out = {
        'R': R, 'p': p,
        'com': [(Q[i].T @ model.coms[i]).tolist() for i in range(model.n)],
        'inertia': [(Q[i].T @ model.inertias[i] @ Q[i]).tolist() for i in range(model.n)],
        'tip_R': (Q[-1].T @ model.tip_offset[:3, :3]).tolist(),
        'tip_p': (Q[-1].T @ model.tip_offset[:3, 3]).tolist(),
        'prismatic': [bool(s) for s in model.sigma],
    }
    return out


def chain_poses(model, q, trig, first=0):
    """
    Return the z-aligned link rotations, origins and joint axes of links first..n-1.

    R_l (3x3 lists), o_l (3-lists) and u_l = R_(l-1) R_origin_l e_z, in the frame of link first-1
    (the base for first = 0). trig(i) returns (cos q_i, sin q_i); q[i] is used for sliders.
    """
    k = aligned_chain(model)
    eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    R_prev, o_prev = eye, [0.0, 0.0, 0.0]
    Rs, os, us = [], [], []
    for i in range(first, model.n):
        M = mat_mat(R_prev, k['R'][i])
        u = [M[0][2], M[1][2], M[2][2]]
        o = vec_add(o_prev, mat_vec(R_prev, k['p'][i]))
        if k['prismatic'][i]:
            o = vec_add(o, vec_scale(q[i], u))
            R = M
        else:
            c, s = trig(i)
            R = mat_rz(M, c, s)
        Rs.append(R)
        os.append(o)
        us.append(u)
        R_prev, o_prev = R, o
    return Rs, os, us


def motion_cross(V, S):
    """Return the spatial motion cross product V x S of (angular, linear) pairs."""
    (w, v), (sw, sv) = V, S
    return cross(w, sw), vec_add(cross(w, sv), cross(v, sw))
