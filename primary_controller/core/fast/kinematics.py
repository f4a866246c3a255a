# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Fast kernels of the kinematics: the tip pose, Jacobian, J' q' and J'^T y, one DLS iteration.

Speed only: each kernel traces the formulas of eq. (1)-(6) (`core.kinematics`) in z-aligned link
frames once per model and compiles them (`tracer`); the tests hold every kernel against
`core.kinematics` (tip frame, geometric Jacobian and its derivative) to rounding.
"""
from .chain import (aligned_chain, cached, chain_poses, cross, mat_mat, mat_vec, motion_cross,
                    vec_add, vec_scale, vec_sub)
from .tracer import compile_kernel, trace_inputs, trig_of


def _tip_build(model, q, dq, trig, rotation, jacobian, bias):
    k = aligned_chain(model)
    Rs, os, us = chain_poses(model, q, trig)
    p = vec_add(os[-1], mat_vec(Rs[-1], k['tip_p']))
    out = list(p)
    if rotation:
        out += [x for row in mat_mat(Rs[-1], k['tip_R']) for x in row]
    zero = [0.0, 0.0, 0.0]
    cols = []
    for j in range(model.n):
        if k['prismatic'][j]:
            cols.append(us[j] + zero)
        else:
            cols.append(cross(us[j], vec_sub(p, os[j])) + us[j])
    out += [cols[j][r] for r in range(jacobian) for j in range(model.n)]
    if bias:
        V = (zero, zero)
        A = (zero, zero)
        for j in range(model.n):
            S = (zero, us[j]) if k['prismatic'][j] else (us[j], cross(os[j], us[j]))
            wx, vx = motion_cross(V, S)
            A = (vec_add(A[0], vec_scale(dq[j], wx)), vec_add(A[1], vec_scale(dq[j], vx)))
            V = (vec_add(V[0], vec_scale(dq[j], S[0])), vec_add(V[1], vec_scale(dq[j], S[1])))
        (w, v0), (al, a0) = V, A
        a_tip = vec_add(vec_add(a0, cross(al, p)), cross(w, vec_add(v0, cross(w, p))))
        out += (a_tip + al)[:bias]
    return out


def tip_kernel(model, rotation=False, jacobian=6, bias=0):
    """
    Return the `Kernel` of the tip.

    Rows q (n) [, q' (n) if bias] -> rows of the tip position (3) [, rotation (9, row-major) if
    rotation], the first `jacobian` rows of the geometric Jacobian (jacobian n, row-major, base
    frame: linear rows then angular rows) and the first `bias` rows of J' q' (the tip acceleration
    at q'' = 0).
    """
    def build():
        n = model.n
        tape, rows = trace_inputs(2 * n if bias else n)
        out = _tip_build(model, rows[:n], rows[n:], trig_of(tape, rows), rotation, jacobian,
                         bias)
        return compile_kernel(tape, len(rows), out, 'tip_kernel')
    return cached(model, ('tip', rotation, jacobian, bias), build)


def _jacobian_dot_build(model, q, dq, trig, rows):
    """
    Return the first `rows` rows of dJ/dt of the tip's geometric Jacobian, base frame.

    Row-major, rows x n. Column j is [sb_j u_j x (p - O_j) + s_j u_j; sb_j u_j] with
    u_j' = w_(j-1) x u_j, O_j' the velocity of O_j with link j-1 and p' the tip velocity
    (eq. (4)-(6)).
    """
    k = aligned_chain(model)
    Rs, os, us = chain_poses(model, q, trig)
    p = vec_add(os[-1], mat_vec(Rs[-1], k['tip_p']))
    zero = [0.0, 0.0, 0.0]
    V = (zero, zero)       # spatial velocity (w, v at the base origin) of link j - 1
    cols = []
    for j in range(model.n):
        w, v0 = V
        du = cross(w, us[j])
        if k['prismatic'][j]:
            cols.append(du + zero)
            S = (zero, us[j])
        else:
            do = vec_add(v0, cross(w, os[j]))
            cols.append((du, do))
            S = (us[j], cross(os[j], us[j]))
        V = (vec_add(V[0], vec_scale(dq[j], S[0])), vec_add(V[1], vec_scale(dq[j], S[1])))
    w, v0 = V
    dp = vec_add(v0, cross(w, p))
    out = []
    for j in range(model.n):
        if not k['prismatic'][j]:
            du, do = cols[j]
            cols[j] = vec_add(cross(du, vec_sub(p, os[j])), cross(us[j], vec_sub(dp, do))) + du
    return [cols[j][r] for r in range(rows) for j in range(model.n)] + out


def jacobian_dot_kernel(model, rows=6):
    """
    Return the `Kernel` rows q (n), q' (n), y (rows) -> rows dJ/dt q' (rows), dJ/dt^T y (n).

    For the first `rows` rows of the tip's geometric Jacobian.
    """
    def build():
        n = model.n
        tape, inp = trace_inputs(2 * n + rows)
        q, dq, y = inp[:n], inp[n:2 * n], inp[2 * n:]
        Jd = _jacobian_dot_build(model, q, dq, trig_of(tape, q), rows)
        bias = [sum(Jd[r * n + j] * dq[j] for j in range(n)) for r in range(rows)]
        back = [sum(Jd[r * n + j] * y[r] for r in range(rows)) for j in range(n)]
        return compile_kernel(tape, len(inp), bias + back, 'jacobian_dot_kernel')
    return cached(model, ('jacobian_dot', rows), build)


def ik_layout(model, rotation):
    """
    Return (m, k, offsets) of `ik_kernel`.

    Task rows m, DLS system size k = min(m, n) and the first row of each output block.
    """
    return cached(model, ('ik_layout', rotation), lambda: _layout(model, rotation))


def _layout(model, rotation):
    m, n = model.task_dim, model.n
    k = min(m, n)
    at = {'e': 0, 'R': 3}
    at['J'] = 12 if rotation else 3
    at['gram'] = at['J'] + m * n          # upper triangle of the Gram matrix
    at['jte'] = at['gram'] + k * (k + 1) // 2
    at['err2'] = at['jte'] + (n if n < m else 0)
    at['end'] = at['err2'] + (0 if rotation else 1)
    at['p'] = at['end']
    return m, k, at


def ik_kernel(model, rotation=False):
    """
    Return the `Kernel` of one damped least-squares iteration.

    Rows q (n), x (3) -> rows of e = x - p (3) [, tip rotation (9, row-major) if rotation], the
    task Jacobian J (m n, row-major), the upper triangle (row-major) of G = J^T J (n < m) or J J^T
    (n >= m), unless rotation (the orientation error is not polynomial, it is added outside) J^T e
    (n, for n < m) and |e|^2 (1), and last the tip position p (3). See `ik_layout`.
    """
    def build():
        n = model.n
        m, k, _ = ik_layout(model, rotation)
        tape, rows = trace_inputs(n + 3)
        q, x = rows[:n], rows[n:]
        tip = _tip_build(model, q, None, trig_of(tape, q), rotation, m, 0)
        p, J = tip[:3], tip[12 if rotation else 3:]
        e = [x[a] - p[a] for a in range(3)]
        out = e + tip[3:12 if rotation else 3] + J
        J = [J[r * n:(r + 1) * n] for r in range(m)]
        if n < m:
            cols = [[J[r][a] for r in range(m)] for a in range(n)]
        else:
            cols = J
        for a in range(k):
            for b in range(a, k):
                out.append(sum(u * v for u, v in zip(cols[a], cols[b])))
        if not rotation:
            e = e + [0.0] * (m - 3)
            if n < m:
                out += [sum(u * v for u, v in zip(cols[a], e)) for a in range(n)]
            out.append(sum(v * v for v in e))
        out += p
        return compile_kernel(tape, n + 3, out, 'ik_kernel')
    return cached(model, ('ik', rotation), build)


def rates_kernel(model, stage):
    """
    Return the `Kernel` of the normal equations of q' = J+ x', q'' = J+ (x'' - J' q'), n < m.

    J has full column rank. Stage 1: rows q (n), x' (m) -> the upper triangle (row-major) of J^T J
    and J^T x'; stage 2: rows q (n), q' (n), x'' (m) -> J^T (x'' - J' q').
    """
    def build():
        n, m = model.n, model.task_dim
        tape, rows = trace_inputs(n + m if stage == 1 else 2 * n + m)
        q = rows[:n]
        dq = rows[n:2 * n] if stage == 2 else None
        out = _tip_build(model, q, dq, trig_of(tape, q), False, m, m if stage == 2 else 0)
        cols = [[out[3 + r * n + a] for r in range(m)] for a in range(n)]
        if stage == 1:
            v = rows[n:]
            res = [sum(u * w for u, w in zip(cols[a], cols[b]))
                   for a in range(n) for b in range(a, n)]
        else:
            bias = out[3 + m * n:]
            v = [a - b for a, b in zip(rows[2 * n:], bias)]
            res = []
        res += [sum(u * w for u, w in zip(cols[a], v)) for a in range(n)]
        return compile_kernel(tape, len(rows), res, 'rates_kernel')
    return cached(model, ('rates', stage), build)
