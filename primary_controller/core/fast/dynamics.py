# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Fast kernels of the dynamics: Q and its four terms, and Q alone, as traced Newton-Euler sums.

Speed only, and what the planner runs. `generalized_forces` gives the same numbers as the paper's
route in `core.dynamics` (A q'' + B P + C R + G with A, dA/dq, B of eq. (9), C of eq. (11)) to
rounding, without forming any matrix; `generalized_forces_Q` gives Q alone. Both are tested
against `core.dynamics` (1e-12) and against Pinocchio (1e-9) on the test chains and the real
robot files of the catalogue.
"""
import numpy as np

from ..dynamics import TorqueTerms
from .chain import (aligned_chain, cached, chain_poses, cross, dot, mat_mat, mat_t_vec, mat_vec,
                    motion_cross, vec_add, vec_scale, vec_sub)
from .tracer import compile_kernel, trace_inputs, trig_of


def _state_rows(q, dq, ddq):
    """Return the kernel input rows [q, q', q''] (3 n, N) of (N, n) or (n,) arrays (broadcast)."""
    q, dq, ddq = (np.asarray(v, dtype=float) for v in (q, dq, ddq))
    n = q.shape[-1]
    N = max(v.shape[0] if v.ndim == 2 else 1 for v in (q, dq, ddq))
    rows = np.empty((3 * n, N))
    rows[:n] = q.T if q.ndim == 2 else q[:, None]
    rows[n:2 * n] = dq.T if dq.ndim == 2 else dq[:, None]
    rows[2 * n:] = ddq.T if ddq.ndim == 2 else ddq[:, None]
    return rows


def generalized_forces(model, q, dq, ddq):
    """
    Return the `TorqueTerms` of Q = A q'' + B P + C R + G, eq. (7)-(13), for (N, n) inputs.

    Each term is computed without forming A, B, C (`torque_kernel`); it equals the paper's
    route `core.dynamics.generalized_forces` to rounding.
    """
    rows = _state_rows(q, dq, ddq)
    n, N = model.n, rows.shape[1]
    out = np.empty((5, N, n))
    torque_kernel(model)(rows, [out[k, :, i] for k in range(5) for i in range(n)])
    return TorqueTerms(*out)


def generalized_forces_Q(model, q, dq, ddq):
    """
    Return Q = A q'' + B P + C R + G of eq. (7) alone, (N, n) N m (N).

    The same numbers as `generalized_forces(...).Q` to rounding, ~2.5x cheaper (`rnea_kernel`:
    Newton-Euler in the link frames, without the four terms).
    """
    rows = _state_rows(q, dq, ddq)
    n, N = model.n, rows.shape[1]
    out = np.empty((N, n))
    rnea_kernel(model)(rows, [out[:, i] for i in range(n)])
    return out


# ------------------------------------------------------------- the torque terms as one kernel
#
# All four terms in the frame F of link 0 (its z-aligned frame after joint 0 moved): A, B, C do
# not depend on q_0 there, and gravity enters as g_F = R_F(q_0)^T g. Every term is a sum over
# links of the Jacobian transpose times a link wrench (force f, moment mu about the origin of F):
# Q_i = S_i . sum_{l >= i} (mu_l, f_l), S_i = (u_i, O_i x u_i) for a rotation joint and (0, u_i)
# for a translation joint, with
#   inertial:    the accelerations due to the joint accelerations alone, f = m a_C and
#                mu = C x f + Ic alpha;
#   B P + C R:   the velocity-product accelerations (q'' = 0) and the gyroscopic moment
#                (Newton-Euler with q'' = 0, g = 0);
#   C R:         = sum_j (B P + C R)(q' = q'_j e_j), one joint moving at a time (eq. (11): the
#                squares q'_j^2 only). A rotation about u_j through O_j gives C_l the acceleration
#                u_j x (u_j x (C_l - O_j)) q'_j^2 and the moment u_j x (Ic_l u_j) q'_j^2; summed
#                over j <= l these are prefix sums (O(n), see below);
#   G:           f = -m g.
# B P is the difference of the two velocity terms.


def _link_inertia(R, inertia):
    """Return R I R^T (3x3 nested list) for a link rotation R and a constant inertia I."""
    Y = mat_mat(R, inertia)
    Ic = [[None] * 3 for _ in range(3)]
    for a in range(3):
        for b in range(a, 3):
            Ic[a][b] = Ic[b][a] = Y[a][0] * R[b][0] + Y[a][1] * R[b][1] + Y[a][2] * R[b][2]
    return Ic


def _torque_build(model, q, dq, ddq, trig):
    """Return the rows [Q, A q'', B P, C R, G] (n each) of the traced algorithm."""
    n = model.n
    ac = aligned_chain(model)
    eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    zero = [0.0, 0.0, 0.0]
    Rs, os, us = chain_poses(model, q, trig, first=1)
    Rs, os, us = [eye] + Rs, [zero] + os, [[0.0, 0.0, 1.0]] + us
    # Gravity in F: R_F = R_origin_0 Rz(q_0) (R_origin_0 alone for a translation joint).
    g = mat_t_vec(ac['R'][0], model.gravity.tolist())
    if not ac['prismatic'][0]:
        c0, s0 = trig(0)
        g = [c0 * g[0] + s0 * g[1], c0 * g[1] - s0 * g[0], g[2]]
    wrenches = {'velocity': [], 'centrifugal': [], 'inertial': [], 'gravity': []}
    V = A = Ad = (zero, zero)
    # C R prefix sums over rotation joints j <= l: U = sum q'_j^2 (u_j u_j^T - 1) (symmetric)
    # and Y = sum q'_j^2 (O_j - u_j (u_j . O_j)), so that sum_j q'_j^2 u_j x (u_j x (C - O_j))
    # = U C + Y and, Ic being symmetric, sum_j q'_j^2 u_j x (Ic u_j) = axial(U Ic).
    U = [[0.0] * 3 for _ in range(3)]
    Y = zero
    S = []
    for i in range(n):
        m = float(model.masses[i])
        u, o = us[i], os[i]
        c = vec_add(o, mat_vec(Rs[i], ac['com'][i]))
        Ic = _link_inertia(Rs[i], ac['inertia'][i])
        prismatic = ac['prismatic'][i]
        S.append((zero, u) if prismatic else (u, cross(o, u)))
        sw, sv = S[i]
        # Velocity-product spatial acceleration (alpha, a0) and spatial velocity (w, v0).
        wx, vx = motion_cross(V, S[i])
        A = (vec_add(A[0], vec_scale(dq[i], wx)), vec_add(A[1], vec_scale(dq[i], vx)))
        V = (vec_add(V[0], vec_scale(dq[i], sw)), vec_add(V[1], vec_scale(dq[i], sv)))
        (w, v0), (al, a0) = V, A
        a_c = vec_add(vec_add(a0, cross(al, c)), cross(w, vec_add(v0, cross(w, c))))
        f = vec_scale(m, a_c)
        nm = vec_add(mat_vec(Ic, al), cross(w, mat_vec(Ic, w)))
        wrenches['velocity'].append((vec_add(cross(c, f), nm), f))
        # Joint accelerations alone.
        Ad = (vec_add(Ad[0], vec_scale(ddq[i], sw)), vec_add(Ad[1], vec_scale(ddq[i], sv)))
        f = vec_scale(m, vec_add(Ad[1], cross(Ad[0], c)))
        wrenches['inertial'].append((vec_add(cross(c, f), mat_vec(Ic, Ad[0])), f))
        # One joint at a time (rotation joints only; a translation alone accelerates nothing).
        if not prismatic:
            wj = dq[i] * dq[i]
            wu = vec_scale(wj, u)
            for a in range(3):
                for b in range(a, 3):
                    U[a][b] = U[a][b] + (wu[a] * u[b] - wj if a == b else wu[a] * u[b])
                    U[b][a] = U[a][b]
            Y = vec_add(Y, vec_scale(wj, vec_sub(o, vec_scale(dot(u, o), u))))
        f = vec_scale(m, vec_add(mat_vec(U, c), Y))
        UI = mat_mat(U, Ic)
        nm = [UI[1][2] - UI[2][1], UI[2][0] - UI[0][2], UI[0][1] - UI[1][0]]
        wrenches['centrifugal'].append((vec_add(cross(c, f), nm), f))
        f = vec_scale(-m, g)
        wrenches['gravity'].append((cross(c, f), f))
    terms = {}
    for key, links in wrenches.items():
        tau = [None] * n
        mu, f = zero, zero
        for i in range(n - 1, -1, -1):
            mu, f = vec_add(mu, links[i][0]), vec_add(f, links[i][1])
            tau[i] = dot(S[i][0], mu) + dot(S[i][1], f)
        terms[key] = tau
    inertial = [terms['inertial'][i] + float(model.motor_inertias[i]) * ddq[i]
                for i in range(n)]
    centrifugal, gravity = terms['centrifugal'], terms['gravity']
    coriolis = [terms['velocity'][i] - centrifugal[i] for i in range(n)]
    Q = [inertial[i] + coriolis[i] + centrifugal[i] + gravity[i] for i in range(n)]
    return Q + inertial + coriolis + centrifugal + gravity


def torque_kernel(model):
    """
    Return the `Kernel` rows [q, q', q''] (3 n) -> rows [Q, A q'', B P, C R, G] (5 n).

    Q is the sum of the four terms, in this order.
    """
    return _state_kernel(model, 'torques', _torque_build, 'torque_kernel')


def _state_kernel(model, key, build_outputs, name):
    """Return the cached `Kernel` of build_outputs(model, q, dq, ddq, trig), rows [q, dq, ddq]."""
    def build():
        n = model.n
        tape, rows = trace_inputs(3 * n)
        out = build_outputs(model, rows[:n], rows[n:2 * n], rows[2 * n:], trig_of(tape, rows))
        return compile_kernel(tape, 3 * n, out, name)
    return cached(model, key, build)


# ------------------------------------------------------------- Q alone: Newton-Euler, link frames
#
# The recursive Newton-Euler algorithm in the z-aligned link frames (joint i turns about, or
# slides along, z of its frame): velocities and accelerations go down the chain (gravity as
# the base acceleration -g), each link's wrench about its origin is formed with its constant
# centre of mass and inertia, and the wrenches come back up; Q_i is the z component of the
# moment (force, for a translation joint) at joint i, plus I_mi q''_i. Link frames keep the
# constants (origins, centres of mass, inertia tensors, the fixed part of each rotation) as
# they are, so folding removes more than in the base frame; there is no decomposition here.


def _rnea_build(model, q, dq, ddq, trig):
    """Return the rows of Q (n) by Newton-Euler in the z-aligned link frames."""
    n = model.n
    ac = aligned_chain(model)
    zero = [0.0, 0.0, 0.0]
    w, dw, a = zero, zero, [-float(v) for v in model.gravity]
    frames, wrenches = [], []
    for i in range(n):
        Rc, p = ac['R'][i], ac['p'][i]
        prismatic = ac['prismatic'][i]
        u = [Rc[0][2], Rc[1][2], Rc[2][2]]             # joint axis in the parent frame
        r = vec_add(p, vec_scale(q[i], u)) if prismatic else p
        # Acceleration of this link's origin, in the parent frame.
        a = vec_add(vec_add(a, cross(dw, r)), cross(w, cross(w, r)))
        if prismatic:
            a = vec_add(a, vec_add(vec_scale(2.0 * dq[i], cross(w, u)), vec_scale(ddq[i], u)))
            cs = None
        else:
            cs = trig(i)
        frames.append((Rc, r, cs))
        w, dw, a = (_to_child(v, Rc, cs) for v in (w, dw, a))
        if not prismatic:
            dw = [dw[0] + w[1] * dq[i], dw[1] - w[0] * dq[i], dw[2] + ddq[i]]
            w = [w[0], w[1], w[2] + dq[i]]
        m, c, inertia = float(model.masses[i]), ac['com'][i], ac['inertia'][i]
        f = vec_scale(m, vec_add(vec_add(a, cross(dw, c)), cross(w, cross(w, c))))
        mu = vec_add(vec_add(cross(c, f), mat_vec(inertia, dw)), cross(w, mat_vec(inertia, w)))
        wrenches.append((f, mu))
    Q = [None] * n
    f_up, mu_up = zero, zero
    for i in range(n - 1, -1, -1):
        f, mu = vec_add(wrenches[i][0], f_up), vec_add(wrenches[i][1], mu_up)
        Rc, r, cs = frames[i]
        Q[i] = (f[2] if cs is None else mu[2]) + float(model.motor_inertias[i]) * ddq[i]
        if i:
            f_up = mat_vec(Rc, _from_child(f, cs))
            mu_up = vec_add(mat_vec(Rc, _from_child(mu, cs)), cross(r, f_up))
    return Q


def _to_child(v, Rc, cs):
    """Return v (parent frame) in the child frame: (Rc Rz(q))^T v, Rz omitted for sliders."""
    v = mat_t_vec(Rc, v)
    if cs is None:
        return v
    c, s = cs
    return [c * v[0] + s * v[1], c * v[1] - s * v[0], v[2]]


def _from_child(v, cs):
    """Return Rz(q) v (the child frame's vector in the joint frame), v itself for sliders."""
    if cs is None:
        return v
    c, s = cs
    return [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]


def rnea_kernel(model):
    """Return the `Kernel` rows [q, q', q''] (3 n) -> rows Q (n) of `_rnea_build`."""
    return _state_kernel(model, 'rnea', _rnea_build, 'rnea_kernel')
